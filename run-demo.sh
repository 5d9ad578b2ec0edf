#!/usr/bin/env bash
# NimbleNav's main job, set-up included: ./run-demo.sh [options of nimblenav.demo]
# Headless: generated overhead scene -> controlled pipeline -> map files -> map server ->
# two namespaced TurtleBots localised and driven to their goals by the dispatcher.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
"$ROOT/setup.sh"
set +u; . "$ROOT/env.sh"; set -u
exec rosrun nimblenav run_demo "$@"
