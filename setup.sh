#!/usr/bin/env bash
# One setup path for every NimbleNav command: system packages, a virtual environment with
# pinned requirements, and a catkin workspace in .ws/ with this repository linked into src/.
# Idempotent: a second run only checks stamps and re-runs catkin_make (seconds).
# Usage: ./setup.sh [--upstream]   (then: source env.sh)
#   --upstream (or NIMBLENAV_UPSTREAM=1): on Debian 12 also build the real navigation stack, Stage
#   and stage_ros (setup-upstream.sh; sources from NIMBLENAV_UPSTREAM_SRC or their repositories).
#   Once built, every later ./setup.sh overlays that build, and nav:=auto picks it.
set -euo pipefail
for arg in "$@"; do
  case "$arg" in
    --upstream) NIMBLENAV_UPSTREAM=1 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) printf '[nimblenav setup] ERROR: unknown option %s (try --help)\n' "$arg" >&2; exit 2 ;;
  esac
done

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${NIMBLENAV_VENV:-$ROOT/.venv}"
WS="${NIMBLENAV_WS:-$ROOT/.ws}"
log() { printf '[nimblenav setup] %s\n' "$*"; }
die() { printf '[nimblenav setup] ERROR: %s\n' "$*" >&2; exit 1; }

# --- platform -------------------------------------------------------------------------
. /etc/os-release
if [ -f /opt/ros/noetic/setup.bash ]; then
  PLATFORM=noetic-focal
elif [ "${ID:-}" = debian ] && [ "${VERSION_ID:-}" = 12 ]; then
  PLATFORM=debian12
elif [ "${ID:-}" = ubuntu ] && [ "${VERSION_ID:-}" = 20.04 ]; then
  die "Ubuntu 20.04 without /opt/ros/noetic: install ROS Noetic first (apt package ros-noetic-ros-base, see wiki.ros.org/noetic/Installation/Ubuntu), then re-run."
else
  die "unsupported platform ${PRETTY_NAME:-unknown}: NimbleNav supports Debian 12 (Debian's ROS 1) and Ubuntu 20.04 + ROS Noetic."
fi
log "platform: $PLATFORM"

COMMON_APT="python3-venv python3-pip cmake g++ make xvfb xdotool graphviz iproute2 openssh-server python3-paramiko"
if [ "$PLATFORM" = debian12 ]; then
  # Debian's own ROS 1 (ros_comm 1.15.15, ROS under /usr). No navigation stack exists here.
  APT="$COMMON_APT catkin python3-catkin-pkg python3-empy python3-rospy python3-roslaunch
       python3-rostest librostest-dev python3-rosmaster python3-rosunit python3-rosgraph
       python3-rostopic python3-rosnode python3-rosparam python3-rosservice python3-actionlib
       python3-tf2-ros python3-tf python3-tf2-geometry-msgs python3-nav-msgs libnav-msgs-dev
       python3-move-base-msgs ros-move-base-msgs libmove-base-msgs-dev python3-map-msgs
       ros-map-msgs python3-geometry-msgs python3-sensor-msgs python3-std-msgs python3-std-srvs
       python3-visualization-msgs ros-visualization-msgs ros-robot-state-publisher rosbash rviz"
else
  # Noetic's navigation stack, used by nav:=ros; NimbleNav's stand-ins cover anything missing.
  APT="$COMMON_APT ros-noetic-ros-base ros-noetic-rostest ros-noetic-actionlib ros-noetic-tf2-ros
       ros-noetic-tf ros-noetic-nav-msgs ros-noetic-move-base-msgs ros-noetic-map-msgs
       ros-noetic-std-srvs ros-noetic-robot-state-publisher ros-noetic-xacro ros-noetic-rviz"
  OPTIONAL_APT="ros-noetic-move-base ros-noetic-map-server ros-noetic-fake-localization
       ros-noetic-navfn ros-noetic-base-local-planner ros-noetic-dwa-local-planner
       ros-noetic-stage-ros"
fi

SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
missing_pkgs() { for p in $*; do dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || printf '%s ' "$p"; done; }
MISSING="$(missing_pkgs $APT)"
if [ -n "$MISSING" ]; then
  log "installing system packages: $MISSING"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends $MISSING \
    || die "apt-get could not install: $MISSING"
fi
if [ -n "${OPTIONAL_APT:-}" ]; then
  for p in $(missing_pkgs $OPTIONAL_APT); do
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -q --no-install-recommends "$p" >/dev/null 2>&1 \
      && log "installed $p" || log "not available: $p (NimbleNav's stand-in will be used)"
  done
fi

# --- virtual environment ---------------------------------------------------------------
# ROS's Python modules are visible only to the system interpreter, hence --system-site-packages
# from /usr/bin/python3, whatever `python3` is on PATH.
REQ="$ROOT/requirements/$PLATFORM.txt"
if [ ! -x "$VENV/bin/python" ]; then
  log "creating virtual environment $VENV"
  /usr/bin/python3 -m venv --system-site-packages "$VENV"
fi
STAMP="$VENV/.nimblenav-requirements.sha256"
WANT="$(sha256sum "$REQ" | cut -d' ' -f1)"
if [ "$(cat "$STAMP" 2>/dev/null)" != "$WANT" ]; then
  log "installing pinned requirements from ${REQ#$ROOT/}"
  # (the grep drops pip's notes about this machine's unused local package folders)
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$REQ" \
    2> >(grep -v "is ignored: it is neither a file nor a directory" >&2)
  echo "$WANT" > "$STAMP"
fi

# --- catkin workspace --------------------------------------------------------------------
# The package folder in src/ links each top-level entry of the repository, not the repository
# itself: a link to the whole tree would put .ws inside the package, and rosrun (find -L over the
# package) would then see every executable several times through the loop.
PKG="$WS/src/nimblenav"
[ -L "$PKG" ] && rm -f "$PKG"
mkdir -p "$PKG"
for entry in "$PKG"/* "$PKG"/.[!.]*; do
  [ -L "$entry" ] && [ ! -e "$ROOT/$(basename "$entry")" ] && rm -f "$entry"
done
for entry in "$ROOT"/* "$ROOT"/.[!.]*; do
  name="$(basename "$entry")"
  case "$name" in .ws|.venv|.venv38|.git|out|'.[!.]*'|'*') continue ;; esac
  [ -e "$entry" ] && ln -sfn "$entry" "$PKG/$name"
done
[ "$PLATFORM" = noetic-focal ] && set +u && . /opt/ros/noetic/setup.bash && set -u

# --- the real stack on Debian 12 (Noetic's comes from apt above) ------------------------------
UPSTREAM_LINK="$WS/upstream.bash"  # env.sh sources it: the overlay of the upstream build
rm -f "$UPSTREAM_LINK"
if [ "$PLATFORM" = debian12 ]; then
  . "$ROOT/upstream.env"
  if [ "${NIMBLENAV_UPSTREAM:-0}" = 1 ]; then
    "$ROOT/setup-upstream.sh" >/dev/null || die "the upstream build failed (see above)"
  fi
  UPSTREAM_DIR="$(nimblenav_upstream_dir)"
  UPSTREAM_SETUP="$UPSTREAM_DIR/setup.bash"
  if [ -f "$UPSTREAM_DIR/.complete" ]; then
    log "overlaying the upstream navigation stack and stage_ros: $UPSTREAM_SETUP"
    mkdir -p "$WS"
    printf '. "%s"\n' "$UPSTREAM_SETUP" > "$UPSTREAM_LINK"
    set +u; . "$UPSTREAM_SETUP"; set -u
  else
    log "no upstream build: nav:=auto uses NimbleNav's stand-ins (./setup.sh --upstream builds the real stack)"
  fi
elif [ "${NIMBLENAV_UPSTREAM:-0}" = 1 ]; then
  log "--upstream: on Noetic the apt packages are the real stack (installed above where available)"
fi

log "building catkin workspace $WS"
export PATH="$VENV/bin:$PATH"
# --force-cmake: the rostest list depends on which real packages are overlaid (CMakeLists.txt)
( cd "$WS" && catkin_make --force-cmake -DPYTHON_EXECUTABLE="$VENV/bin/python" -DCATKIN_ENABLE_TESTING=ON \
    > "$WS/catkin_make.log" 2>&1 ) || { tail -n 40 "$WS/catkin_make.log" >&2; die "catkin_make failed (full log: $WS/catkin_make.log)"; }
# Compile the planner's and controller's numba kernels once into this machine's cache
# ($ROS_HOME/numba_cache): seconds when the cache is current, tens of seconds after a change.
log "compiling the numba kernels (nimblenav.compiled)"
( cd "$ROOT" && "$VENV/bin/python" -m nimblenav.compiled ) || die "compiling the numba kernels failed (NIMBLENAV_NUMBA=0 runs without them)"
log "ready: source $ROOT/env.sh"
