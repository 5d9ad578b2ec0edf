#!/usr/bin/env bash
# Builds the paper's real stack on Debian 12, where apt has no navigation stack and no Stage:
# Stage 4.3.0 (libstage), stage_ros 1.8.0 (stageros) and the navigation packages NimbleNav uses
# (move_base, navfn, base_local_planner, costmap_2d, nav_core, rotate_recovery,
# clear_costmap_recovery, voxel_grid, map_server, fake_localization), unmodified, at the commits
# Noetic's apt packages are built from.
#
#   ./setup-upstream.sh                  (setup.sh --upstream, or NIMBLENAV_UPSTREAM=1, calls it)
#
# Sources: NIMBLENAV_UPSTREAM_SRC names a folder holding the three archives below (checked
# against the checksums pinned here); without it the same commits are fetched from their public
# repositories (needs the network). The build lives outside the repository, in a cache keyed by
# the commits and this recipe's version, so a second run (and CI on the same machine) only
# checks a stamp. Prints the cache folder's setup.bash on its last line.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
log() { printf '[nimblenav upstream] %s\n' "$*" >&2; }
die() { printf '[nimblenav upstream] ERROR: %s\n' "$*" >&2; exit 1; }

. "$ROOT/upstream.env"
CACHE="$(nimblenav_upstream_dir)"
if [ -n "${NIMBLENAV_UPSTREAM_SRC:-}" ]; then
  [ -d "$NIMBLENAV_UPSTREAM_SRC" ] || die "NIMBLENAV_UPSTREAM_SRC=$NIMBLENAV_UPSTREAM_SRC is not a folder"
  NIMBLENAV_UPSTREAM_SRC="$(cd "$NIMBLENAV_UPSTREAM_SRC" && pwd)"
fi

if [ -f "$CACHE/.complete" ]; then
  log "already built: $CACHE"
  echo "$CACHE/setup.bash"
  exit 0
fi

. /etc/os-release
[ "${ID:-}" = debian ] && [ "${VERSION_ID:-}" = 12 ] \
  || die "the upstream build is for Debian 12; on Ubuntu 20.04 + Noetic install the apt packages (./setup.sh does)"

# --- build dependencies (apt) ---------------------------------------------------------------
# The -dev packages of the ROS 1 libraries these packages link, plus Stage's FLTK/GL; without
# `fluid`, FLTK's CMake config fails ("imported target fluid references /usr/bin/fluid").
APT="cmake g++ make git libroscpp-dev librosconsole-dev libactionlib-dev libtf2-ros-dev
     libtf2-geometry-msgs-dev libtf2-sensor-msgs-dev libtf-dev libangles-dev pluginlib-dev
     libclass-loader-dev libdynamic-reconfigure-config-init-mutex-dev python3-dynamic-reconfigure
     liblaser-geometry-dev libmap-msgs-dev libmove-base-msgs-dev libnav-msgs-dev
     libsensor-msgs-dev libvisualization-msgs-dev libstd-srvs-dev libmessage-filters-dev
     libroslib-dev ros-cmake-modules libyaml-cpp-dev libsdl1.2-dev libsdl-image1.2-dev
     libbullet-dev libeigen3-dev libboost-thread-dev libboost-filesystem-dev
     libfltk1.3-dev fluid libltdl-dev libpng-dev libjpeg-dev libglu1-mesa-dev freeglut3-dev
     xvfb"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
MISSING=""
for p in $APT; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || MISSING="$MISSING $p"
done
if [ -n "$MISSING" ]; then
  log "installing build dependencies:$MISSING"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends $MISSING >/dev/null \
    || die "apt-get could not install:$MISSING"
fi

# --- sources ----------------------------------------------------------------------------------
# Everything is built in place in the cache folder (Stage installs into it with absolute paths);
# the stamp .complete, written last, is what says the cache is complete.
rm -rf "$CACHE"
mkdir -p "$CACHE/src" "$CACHE/ws/src" "$CACHE/ws_stage/src"
unpack() {  # name repo commit sha256 dest
  local name="$1" repo="$2" commit="$3" sum="$4" dest="$5"
  if [ -n "${NIMBLENAV_UPSTREAM_SRC:-}" ]; then
    local archive="$NIMBLENAV_UPSTREAM_SRC/$name-$commit.tar.gz"
    [ -f "$archive" ] || die "$archive not found: NIMBLENAV_UPSTREAM_SRC must hold $name-$commit.tar.gz"
    echo "$sum  $archive" | sha256sum -c --quiet - >/dev/null 2>&1 \
      || die "$archive does not match its pinned sha256 $sum: re-copy it, or unset NIMBLENAV_UPSTREAM_SRC"
    mkdir -p "$dest"
    tar -xzf "$archive" -C "$dest" --strip-components=1
  else
    log "fetching $repo at $commit (no NIMBLENAV_UPSTREAM_SRC given)"
    git init -q "$dest"
    git -C "$dest" fetch -q --depth 1 "$repo" "$commit" \
      || die "could not fetch $repo $commit: offline? set NIMBLENAV_UPSTREAM_SRC to a folder with the archives"
    git -C "$dest" checkout -q FETCH_HEAD
  fi
}
unpack Stage "$STAGE_REPO" "$STAGE_COMMIT" "$STAGE_SHA256" "$CACHE/src/Stage"
unpack stage_ros "$STAGE_ROS_REPO" "$STAGE_ROS_COMMIT" "$STAGE_ROS_SHA256" "$CACHE/ws_stage/src/stage_ros"
unpack navigation "$NAVIGATION_REPO" "$NAVIGATION_COMMIT" "$NAVIGATION_SHA256" "$CACHE/src/navigation"
for p in $NAVIGATION_PACKAGES; do
  [ -d "$CACHE/src/navigation/$p" ] || die "navigation has no package $p"
  ln -s "../../src/navigation/$p" "$CACHE/ws/src/$p"
done

# --- build ------------------------------------------------------------------------------------
# /usr/bin first: a pyenv or venv python3 on PATH breaks catkin's Python.
export PATH="/usr/bin:/bin:/usr/sbin:/sbin"
JOBS="-j$(nproc)"
run() {  # logfile command...: the last lines of the log on failure
  local logf="$1"; shift
  "$@" >"$logf" 2>&1 || { tail -n 30 "$logf" >&2; die "failed: $* (log: $logf)"; }
}
log "building Stage $STAGE_COMMIT (about a minute on 2 cores)"
mkdir -p "$CACHE/build/Stage"
( cd "$CACHE/build/Stage"
  run "$CACHE/stage-cmake.log" cmake "$CACHE/src/Stage" -DCMAKE_BUILD_TYPE=Release \
    -DBUILD_PLAYER_PLUGIN=OFF -DCPACK_CFG=OFF -DCMAKE_INSTALL_PREFIX="$CACHE/stage" \
    -DCMAKE_INSTALL_RPATH="$CACHE/stage/lib"
  run "$CACHE/stage-make.log" make "$JOBS"
  run "$CACHE/stage-install.log" make install )
rm -rf "$CACHE/build"

log "building the navigation packages (about 3 minutes on 2 cores)"
( cd "$CACHE/ws"
  run "$CACHE/navigation-build.log" catkin_make -DCMAKE_BUILD_TYPE=Release \
    -DCATKIN_ENABLE_TESTING=OFF "$JOBS" )

log "building stage_ros $STAGE_ROS_COMMIT"
# stageros.cpp uses boost::bind's global _1 without including <boost/bind.hpp>, which Debian's
# Boost 1.74 no longer pulls in: force-include that header (no source edit).
( set +u; . "$CACHE/ws/devel/setup.bash"; set -u
  cd "$CACHE/ws_stage"
  run "$CACHE/stage_ros-build.log" catkin_make -DCMAKE_BUILD_TYPE=Release \
    -DCATKIN_ENABLE_TESTING=OFF -DCMAKE_PREFIX_PATH="$CACHE/stage;$CACHE/ws/devel" \
    -DCMAKE_CXX_FLAGS="-include boost/bind.hpp" "$JOBS" )

cat > "$CACHE/setup.bash" <<EOF
# The upstream navigation stack, Stage and stage_ros built by setup-upstream.sh (commits:
# navigation $NAVIGATION_COMMIT, Stage $STAGE_COMMIT, stage_ros $STAGE_ROS_COMMIT).
. "$CACHE/ws_stage/devel/setup.bash"
export LD_LIBRARY_PATH="$CACHE/stage/lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}"
EOF
touch "$CACHE/.complete"
log "built: $CACHE"
echo "$CACHE/setup.bash"
