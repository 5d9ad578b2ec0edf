"""``run_demo --hosts N``: the demo's mission with each robot's nodes on its own namespace host,
and every namespace, link and sshd it made removed afterwards, on success and on Ctrl-C alike."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import List

import pytest

from nimblenav.hosts import can_make_namespaces
from nimblenav.hosts.cluster import tag_for_pid

pytestmark = pytest.mark.skipif(can_make_namespaces() is not None, reason=str(can_make_namespaces()))
ROOT = Path(__file__).resolve().parents[2]
DEMO = [sys.executable, str(ROOT / "scripts" / "run_demo"), "--nav", "lite", "--goals-per-robot", "1"]


def namespaces_of(pid: int) -> List[str]:
    """The namespaces a run with this pid made that still exist."""
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True, check=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.startswith(f"nnh-{tag_for_pid(pid)}-")]


def sshd_of(folder: Path) -> List[str]:
    """sshd processes still running with a config under ``folder``."""
    out = subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True, check=True).stdout
    return [line for line in out.splitlines() if "sshd" in line and str(folder) in line]


def test_demo_on_hosts_succeeds_and_cleans_up(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    proc = subprocess.Popen([*DEMO, "--hosts", "2", "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    stdout, _ = proc.communicate(timeout=600)
    log = stdout[-6000:]
    assert proc.returncode == 0, log
    summary = json.loads((out / "summary.json").read_text())
    assert summary["succeeded"], log
    assert "each robot on its own host" in summary["stack"]
    hosts = summary["hosts"]
    for name, robot in hosts["robots"].items():
        for node in ("move_base_node", "fake_localization", "robot_state_publisher"):
            found = hosts["nodes"][f"/{name}/{node}"]
            assert found["host"] == robot["host"] and found["pid"], (name, node, found)
    assert hosts["nodes"]["/map_server"]["host"] == "base"
    assert not namespaces_of(proc.pid), "namespaces left behind"
    assert not sshd_of(out), "sshd left running"
    print(f"demo --hosts 2: {summary['mission']['goals_succeeded']}/{summary['mission']['goals_total']} goals, "
          f"nodes on {sorted({v['host'] for v in hosts['nodes'].values()})}")


def test_demo_on_hosts_interrupted_cleans_up(tmp_path: Path) -> None:
    out = tmp_path / "demo"
    log_path = tmp_path / "demo.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen([*DEMO, "--hosts", "2", "--out", str(out)], stdout=log, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and "7/8 mission" not in log_path.read_text():
        assert proc.poll() is None, log_path.read_text()[-4000:]
        time.sleep(0.5)
    assert namespaces_of(proc.pid), "the hosts were not up during the mission"
    proc.send_signal(signal.SIGINT)  # Ctrl-C
    code = proc.wait(120)
    text = log_path.read_text()
    assert code == 130, text[-4000:]
    assert "hosts: removed" in text
    assert not namespaces_of(proc.pid), "namespaces left behind after Ctrl-C"
    assert not sshd_of(out), "sshd left running after Ctrl-C"
    assert not os.path.exists(out / "hosts" / "cluster.json")


def test_demo_on_hosts_failing_start_cleans_up(tmp_path: Path) -> None:
    """A stack that cannot come up in time (1 s) fails with exit 2, and the hosts go all the same."""
    out = tmp_path / "demo"
    proc = subprocess.Popen([*DEMO, "--hosts", "2", "--startup-timeout", "1", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    stdout, _ = proc.communicate(timeout=300)
    assert proc.returncode == 2, stdout[-4000:]
    assert "hosts: removed" in stdout
    assert not namespaces_of(proc.pid), "namespaces left behind after a failed start"
    assert not sshd_of(out), "sshd left running after a failed start"
