"""Fixtures for tests that run ROS graphs of their own: a private ROS master that a test may kill and
start again on the same port, and children (nodes, scripts) started against it, all stopped on exit.

Children are :class:`nimblenav.demo.processes.Child`: each in a session of its own with its output
in a log file under the test's tmp_path, so a test that fails names the log to read, and a node
that outlives its parent is still found and ended. Nothing outside the test's own processes is
touched, and a roscore already running (11311, or rostest's) is never seen.
"""
from __future__ import annotations

import atexit
import contextlib
import http.client
import os
import shutil
import signal
import subprocess
import xmlrpc.client
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Sequence

import pytest

from nimblenav.demo.processes import Child, wait_until
from nimblenav.net import free_port, xmlrpc_call


class RosMaster:
    """A ``rosmaster --core`` on a free local port, and the children started with its environment.

    ``env`` points ROS_MASTER_URI at it (and ROS_HOME, ROS_LOG_DIR at the test's directory);
    :meth:`kill` ends the master as a crash would (SIGKILL), :meth:`start` brings one up again on
    the same port, :meth:`spawn` starts a child, :meth:`stop_all` ends everything.
    """

    def __init__(self, workdir: Path) -> None:
        self.port = free_port()
        self.uri = f"http://127.0.0.1:{self.port}/"
        self.logs = workdir / "logs"
        self.logs.mkdir(parents=True, exist_ok=True)
        env = dict(os.environ, ROS_MASTER_URI=self.uri, ROS_IP="127.0.0.1",
                   ROS_HOME=str(workdir / "ros_home"), ROS_LOG_DIR=str(workdir / "ros_log"))
        env.pop("ROS_HOSTNAME", None)  # it would win over ROS_IP
        self.env: Dict[str, str] = env
        self.master: Optional[Child] = None
        self.children: List[Child] = []
        self._starts = 0

    def answers(self, timeout_s: float = 1.0) -> bool:
        """Does a master answer getPid on our port now?"""
        try:
            code, _, _ = xmlrpc_call(self.uri, "getPid", "/integration_test", timeout_s=timeout_s)
        except (OSError, xmlrpc.client.Error, http.client.HTTPException):
            return False
        return code == 1

    def start(self, timeout_s: float = 30.0) -> None:
        """Start the master (again, on the same port) and wait until it answers."""
        if self.master is not None and self.master.proc.poll() is None:
            raise RuntimeError("the master is already running")
        self._starts += 1
        self.master = Child("rosmaster", ["rosmaster", "--core", "-p", str(self.port), "-w", "3"],
                            str(self.logs / f"rosmaster_{self._starts}.log"), self.env)
        if not wait_until(self.answers, timeout_s, self.master.dead, period=0.2):
            raise RuntimeError(f"rosmaster on port {self.port} did not answer within {timeout_s:g} s")

    def kill(self) -> None:
        """End the master at once, as a crash or a power cut of the ground station would."""
        if self.master is not None and self.master.proc.poll() is None:
            self.master.proc.send_signal(signal.SIGKILL)
            self.master.proc.wait(10.0)

    def spawn(self, name: str, cmd: Sequence[str]) -> Child:
        """Start ``cmd`` against this master; its log is ``logs/<name>.log`` (numbered if reused)."""
        log = self.logs / f"{name}.log"
        n = 1
        while log.exists():
            n += 1
            log = self.logs / f"{name}_{n}.log"
        child = Child(name, list(cmd), str(log), self.env)
        self.children.append(child)
        return child

    def stop_all(self) -> None:
        """Stop every child (newest first), then the master; safe to call more than once."""
        while self.children:
            child = self.children.pop()
            # one that cannot be stopped must not keep the rest running
            with contextlib.suppress(OSError, subprocess.SubprocessError):
                child.stop(5.0)
        if self.master is not None:
            master, self.master = self.master, None
            master.stop(5.0)


@pytest.fixture
def ros_master(tmp_path: Path) -> Iterator[RosMaster]:
    """A private, running ROS master (see :class:`RosMaster`); it and its children end with the test."""
    if shutil.which("rosmaster") is None:
        pytest.skip("rosmaster is not on PATH (source env.sh: ROS is not installed or not set up)")
    master = RosMaster(tmp_path)
    atexit.register(master.stop_all)  # backstop: an interrupted session still ends its children
    try:
        master.start()
        yield master
    finally:
        master.stop_all()
        atexit.unregister(master.stop_all)
