#!/usr/bin/env bash
# NimbleNav's whole test suite, set-up included: ./run-tests.sh
# ruff + vermin (Python 3.8 compatibility) + mypy (the ROS-free modules), pytest unit tests (and the
# ROS-free ones again under Python 3.8 where an interpreter is found: check-py38.sh), then every rostest suite through
# catkin_make run_tests / catkin_test_results. Exits non-zero on any failure or on zero tests.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
# The real stack is tested too where its sources lie beside the checkout (CI's ../shared/upstream)
# or NIMBLENAV_UPSTREAM=1 asks for it; a build already cached is overlaid either way (setup.sh).
if [ -z "${NIMBLENAV_UPSTREAM_SRC:-}" ] && [ -f "$ROOT/../shared/upstream/SHA256SUMS" ]; then
  export NIMBLENAV_UPSTREAM=1 NIMBLENAV_UPSTREAM_SRC="$(cd "$ROOT/../shared/upstream" && pwd)"
fi
"$ROOT/setup.sh"
set +u; . "$ROOT/env.sh"; set -u
cd "$ROOT"
step() { printf '\n=== %s ===\n' "$*"; }

step "ruff"
ruff check .

step "vermin (Python 3.8 compatibility)"
vermin -q -t=3.8- --no-tips --violations --eval-annotations --exclude-regex '^\.(ws|venv|venv38)/' \
  nimblenav scripts test bench

step "mypy (ROS-free modules)"
mypy  # files and settings: [tool.mypy] in pyproject.toml

step "pytest"
rc=0
mkdir -p "$ROOT/.ws"
# every fault test appends its figures here (nimblenav.faults.report_fault); printed at the end
export NIMBLENAV_FAULT_LOG="$ROOT/.ws/faults.log"
rm -f "$NIMBLENAV_FAULT_LOG"
python -m pytest test/unit -ra 2>&1 | tee "$ROOT/.ws/pytest.log" || rc=$?
if [ "$rc" -ne 0 ]; then
  [ "$rc" -eq 5 ] && echo "pytest collected no tests: that is a failure here"
  exit 1
fi

step "pytest integration (ROS masters of their own, network-namespace hosts, faults: test/integration)"
# (each test starts what it needs, on free ports and in namespaces it makes, and removes it)
python -m pytest test/integration -ra -p no:cacheprovider 2>&1 | tee "$ROOT/.ws/pytest_integration.log" || rc=$?
if [ "$rc" -ne 0 ]; then
  [ "$rc" -eq 5 ] && echo "pytest collected no integration tests: that is a failure here"
  exit 1
fi

step "pytest on the numpy path (NIMBLENAV_NUMBA=0: the planner, controller and costmap without numba)"
# (the tests that compare the two paths ran above, compiled: -k leaves them out here)
NIMBLENAV_NUMBA=0 NIMBLENAV_FAULT_LOG="" python -m pytest test/unit/nav -q -p no:cacheprovider -k "not compiled"

step "pytest under Python 3.8 (ROS-free modules)"
NIMBLENAV_FAULT_LOG="" "$ROOT/check-py38.sh"

step "rostest (catkin_make run_tests)"
WS="${NIMBLENAV_WS:-$ROOT/.ws}"
rm -rf "$WS/build/test_results"
( cd "$WS" && catkin_make run_tests -j1 > "$WS/run_tests.log" 2>&1 ) || true
grep -E '^\[ROSTEST\]|\]\[(passed|FAILURE|ERROR)\]|RESULT:|did not generate' "$WS/run_tests.log" || true
summary="$(catkin_test_results "$WS/build/test_results" 2>&1)" && results_rc=0 || results_rc=$?
echo "$summary" | tail -n 25
total="$(echo "$summary" | sed -n 's/^Summary: \([0-9]*\) tests.*/\1/p')"
if [ "$results_rc" -ne 0 ] || [ -z "$total" ] || [ "$total" -eq 0 ]; then
  # what failed and why (each failure's message: a demo's failure carries the tail of its log),
  # so a CI log that shows only this output still tells the cause
  python - "$WS/build/test_results" <<'PY' || true
import glob, os, sys, xml.etree.ElementTree as ET
for path in sorted(glob.glob(os.path.join(sys.argv[1], "*", "*.xml"))):
    try:
        cases = ET.parse(path).getroot().iter("testcase")
    except ET.ParseError as exc:
        print(f"--- {os.path.basename(path)}: unreadable ({exc})")
        continue
    for case in cases:
        for bad in list(case.findall("failure")) + list(case.findall("error")):
            text = (bad.get("message") or "") + "\n" + (bad.text or "")
            print(f"--- {os.path.basename(path)} {case.get('name')}: {bad.tag}\n{text.strip()[-6000:]}")
PY
  echo "rostest suites failed or ran no test (log: $WS/run_tests.log)"
  exit 1
fi
# Which stack each rostest result ran on (add_rostest ARGS name the real-stack runs <suite>__nav_ros__sim_stage.xml)
python - "$WS/build/test_results" <<'PY'
import glob, os, sys, xml.etree.ElementTree as ET
groups = {}
for path in glob.glob(os.path.join(sys.argv[1], "*", "rostest-*.xml")):
    name = os.path.basename(path)
    stack = "NimbleNav's nodes (default args: nav:=lite sim:=lite)"
    if "__nav_" in name or "__sim_" in name:
        args = name[:-4].split("__")[1:]
        stack = " ".join(":=".join(a.rsplit("_", 1)) for a in args)  # values have no "_"
    root = ET.parse(path).getroot()
    suites = [root] if root.tag == "testsuite" else root.findall("testsuite")
    g = groups.setdefault(stack, [0, 0, 0])
    g[0] += 1
    g[1] += sum(int(s.get("tests", 0)) for s in suites)
    g[2] += sum(int(s.get("failures", 0)) + int(s.get("errors", 0)) for s in suites)
for stack, (files, tests, bad) in sorted(groups.items()):
    print(f"rostest on {stack}: {files} suites ({tests} test nodes), {bad} failed")
PY
step "fault figures (README, Reliability)"
sort "$NIMBLENAV_FAULT_LOG" 2>/dev/null || echo "(no fault test reported figures)"
unit="$(sed -n 's/^=* \([0-9]*\) passed.*/\1/p' "$ROOT/.ws/pytest.log" | tail -n 1)"
integration="$(sed -n 's/^=* \([0-9]*\) passed.*/\1/p' "$ROOT/.ws/pytest_integration.log" | tail -n 1)"
printf '\nAll NimbleNav tests passed: %s unit tests and %s integration tests (pytest), %s rostest results.\n' \
  "${unit:-0}" "${integration:-0}" "$total"
echo "tests: $(( ${unit:-0} + ${integration:-0} + total )) passed, 0 failed"
