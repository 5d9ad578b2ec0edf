"""Shared by the dispatcher's rostest nodes: run goal_dispatcher one-shot and read what it did.

The dispatcher runs as a child process on rostest's master (ROS_MASTER_URI is inherited), so a
test sees its exit code, its log and its summary file, just as a user running it one-shot would.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from typing import Any, Dict, Optional, Tuple

import rospy
import yaml

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts", "goal_dispatcher")


def start_dispatcher(mission: Any, params: Dict[str, Any],
                     name: str = "goal_dispatcher") -> Tuple[subprocess.Popen, str]:
    """Start the dispatcher on ``mission`` with ``params``; returns the process and its summary path.

    ``mission`` (a dict or YAML text) is written to a file passed as ~mission; with None the
    parameters must carry it (~mission_yaml).
    """
    tmp = tempfile.mkdtemp(prefix="dispatcher_test_")
    mission_path = ""  # None: the mission comes from the parameters (~mission_yaml)
    if mission is not None:
        mission_path = os.path.join(tmp, "mission.yaml")
        with open(mission_path, "w", encoding="utf-8") as handle:
            if isinstance(mission, str):
                handle.write(mission)
            else:
                yaml.safe_dump(mission, handle)
    summary_path = os.path.join(tmp, "summary.json")
    for key, value in dict(params, mission=mission_path, summary_file=summary_path).items():
        rospy.set_param(f"/{name}/{key}", value)
    proc = subprocess.Popen([sys.executable, SCRIPT, f"__name:={name}"], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    return proc, summary_path


def read_summary(path: str) -> Optional[Dict[str, Any]]:
    """The JSON summary at ``path``, or None if the dispatcher wrote none."""
    if not os.path.exists(path):
        return None
    with open(path, encoding="utf-8") as handle:
        return json.load(handle)


def run_dispatcher(mission: Any, params: Dict[str, Any], timeout_s: float = 60.0,
                   name: str = "goal_dispatcher") -> Tuple[int, str, Optional[Dict[str, Any]]]:
    """Run the dispatcher on ``mission`` (a dict, written to a temp YAML file) with ``params``.

    Returns (exit code, combined stdout+stderr, parsed JSON summary or None).
    """
    proc, summary_path = start_dispatcher(mission, params, name)
    try:
        log, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        log, _ = proc.communicate()
        log += f"\n[test] dispatcher killed after {timeout_s:g} s"
    if os.environ.get("DISPATCHER_TEST_LOG"):  # debugging aid: show the dispatcher's log
        sys.stderr.write(log)
    return proc.returncode, log, read_summary(summary_path)


def goals_by_id(summary: Dict[str, Any]) -> Dict[str, Dict[str, Any]]:
    return {g["goal"]: g for g in summary["goals"]}
