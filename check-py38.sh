#!/usr/bin/env bash
# Runs NimbleNav's ROS-free unit tests under Python 3.8 (Noetic's interpreter): ./check-py38.sh
# Called by run-tests.sh. Uses python3.8 from PATH or pyenv; with none, says so and exits 0
# (vermin still checks 3.8 compatibility statically). The venv .venv38 gets the pins of
# requirements/noetic-focal.txt, so this also proves those pins install and work together,
# except torch (PyPI has only its multi-GB CUDA build for 3.8) and the tools that need no check.
# Left out, because they need Debian's ROS 1 (built for 3.11) or torch: test/unit/ros,
# test/unit/segmentation/unet and the environment checks of test/unit/test_environment.py.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${NIMBLENAV_VENV38:-$ROOT/.venv38}"
log() { printf '[check-py38] %s\n' "$*"; }

# pyenv's interpreter itself first (its shim on PATH fails unless 3.8 is selected), then PATH;
# a candidate counts only if it runs and is 3.8
PYENV_ROOT="$(pyenv root 2>/dev/null || echo "$HOME/.pyenv")"
PY38=""
for cand in $(ls -d "$PYENV_ROOT"/versions/3.8*/bin/python3.8 2>/dev/null | sort -rV) "$(command -v python3.8 || true)"; do
  if [ -n "$cand" ] && "$cand" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 8))' 2>/dev/null; then
    PY38="$cand"
    break
  fi
done
if [ -z "$PY38" ]; then
  log "no Python 3.8 interpreter on this machine: skipped (vermin checked 3.8 statically)"
  exit 0
fi
if [ "$(/usr/bin/python3 -c 'import sys; print(sys.version_info[:2] == (3, 8))')" = "True" ]; then
  log "the system Python is 3.8 (Noetic): the main test run already covers it"
  exit 0
fi

REQ="$VENV/requirements.txt"
mkdir -p "$VENV"
grep -v -E '^(torch|xacro|ruff|vermin|mypy|types-[A-Za-z0-9_.-]+)==' "$ROOT/requirements/noetic-focal.txt" > "$REQ.new"
if [ ! -x "$VENV/bin/python" ]; then
  log "creating $VENV from $PY38"
  "$PY38" -m venv "$VENV"
fi
if ! cmp -s "$REQ.new" "$REQ"; then
  log "installing the Python 3.8 pins of requirements/noetic-focal.txt (torch and tools excepted)"
  "$VENV/bin/python" -m pip install -q --disable-pip-version-check -r "$REQ.new" \
    2> >(grep -v "is ignored: it is neither a file nor a directory" >&2)
  mv "$REQ.new" "$REQ"
else
  rm -f "$REQ.new"
fi

log "$("$VENV/bin/python" --version): ROS-free unit tests (numba's kernels compiled for 3.8)"
cd "$ROOT"
exec "$VENV/bin/python" -m pytest test/unit -q -p no:cacheprovider \
  --ignore=test/unit/ros --ignore=test/unit/segmentation/unet \
  --deselect test/unit/test_environment.py::test_ros_and_ml_libraries_import_together \
  --deselect test/unit/test_environment.py::test_interpreter_is_the_venv_made_from_the_system_python \
  --deselect test/unit/test_environment.py::test_pinned_numpy_serialises_numpy_msg
