"""The demo's child processes: its own ROS master and roslaunch, the goal dispatcher, stopped cleanly.

Each child runs in a session of its own with its output in a log file, so a node that outlives
roslaunch is still found and ended, and nothing outside the demo is touched.
"""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import subprocess
import time
from typing import Callable, Dict, List, Optional, Sequence

from nimblenav.demo.options import DemoOptions
from nimblenav.net import free_port

__all__ = ["Child", "Launch", "StackError", "free_port", "node_executable", "run_dispatcher", "tail", "wait_until"]

LOG = logging.getLogger("nimblenav.demo")


class StackError(RuntimeError):
    """The ROS stack did not come up or died; the message says what was missing."""

def wait_until(condition: Callable[[], bool], timeout: float, alive: Callable[[], Optional[str]],
               period: float = 0.1) -> bool:
    """Poll ``condition`` on the wall clock (sim time may not run yet) until true or ``timeout``.

    ``alive`` returns a reason when waiting is pointless (roslaunch died); it raises then.
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        reason = alive()
        if reason:
            raise StackError(reason)
        time.sleep(period)
    return bool(condition())

class Child:
    """One command in a session of its own, its output in a log file, stopped with escalation."""

    def __init__(self, name: str, cmd: Sequence[str], log_path: str, env: Dict[str, str]) -> None:
        self.name = name
        self.log_path = log_path
        self._log = open(log_path, "ab")  # noqa: SIM115 (kept open for the child's lifetime)
        self.proc = subprocess.Popen(list(cmd), stdout=self._log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, env=env, start_new_session=True)

    def dead(self) -> Optional[str]:
        """Why the command is gone (with its log's last lines), or None while it runs."""
        code = self.proc.poll()
        if code is None:
            return None
        return f"{self.name} exited with code {code}; its log ({self.log_path}) ends:\n{tail(self.log_path)}"

    def stop(self, grace_s: float = 20.0) -> None:
        """SIGINT (roslaunch stops its nodes), then TERM, then KILL what is left of the session.

        The group is the child's own session (``start_new_session``): its pid is the group id,
        so a node that outlived roslaunch is still found and ended, and nothing else is touched.
        """
        pgid = self.proc.pid
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(grace_s)
            except subprocess.TimeoutExpired:
                LOG.warning("%s did not stop within %.0f s of SIGINT", self.name, grace_s)
        for sig in (signal.SIGTERM, signal.SIGKILL):
            if not _group_alive(pgid):
                break
            LOG.warning("sending %s to what is left of %s's process group %d", sig.name, self.name, pgid)
            _signal_group(pgid, sig)
            deadline = time.monotonic() + 5.0
            while _group_alive(pgid) and time.monotonic() < deadline:
                self.proc.poll()  # reap the child itself, or the group never looks empty
                time.sleep(0.1)
        self.proc.wait()
        self._log.close()

class Launch:
    """The demo's own ROS master on ``port``, then ``roslaunch`` of the demo's launch file on it.

    The master is started first, and waited for as long as the start-up allows: roslaunch gives
    a master it starts itself only 10 s, which a busy machine can exceed.
    """

    def __init__(self, launch_file: str, port: int, logs: str, env: Dict[str, str],
                 args: Sequence[str] = (), prefix: Sequence[str] = ()) -> None:
        """``args``: roslaunch's ``name:=value`` args; ``prefix``: where both run (``ip netns exec NS``)."""
        self.launch_file = launch_file
        self.args, self.prefix = list(args), list(prefix)
        self.logs = logs
        self.env = env
        self.master = Child("rosmaster", [*self.prefix, "rosmaster", "--core", "-p", str(port), "-w", "3"],
                            os.path.join(logs, "rosmaster.log"), env)
        self.roslaunch: Optional[Child] = None
        self.log_path = os.path.join(logs, "roslaunch.log")

    def start_roslaunch(self) -> None:
        """roslaunch the demo's file (the master is up): it adds rosout and every node."""
        self.roslaunch = Child("roslaunch", [*self.prefix, "roslaunch", self.launch_file, *self.args],
                               self.log_path, self.env)

    def dead(self) -> Optional[str]:
        """Why the stack is gone, or None while the master (and roslaunch, once started) run."""
        return self.master.dead() or (self.roslaunch.dead() if self.roslaunch is not None else None)

    def stop(self) -> None:
        """roslaunch first (it stops its nodes), then the master."""
        if self.roslaunch is not None:
            self.roslaunch.stop()
        self.master.stop(10.0)

def _signal_group(pgid: int, sig: signal.Signals) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pgid, sig)

def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True

def tail(path: str, lines: int = 15) -> str:
    """The last ``lines`` lines of a text file ('' if it cannot be read)."""
    try:
        with open(path, "rb") as handle:
            data = handle.read()[-20000:]
    except OSError:
        return ""
    return "\n".join(data.decode("utf-8", "replace").splitlines()[-lines:])

def node_executable(name: str, pkg: str = "nimblenav") -> str:
    """The executable roslaunch would run for ``<node pkg=pkg type=name>``.

    Not ``rosrun``: it asks which copy to run when it finds more than one (and in this
    repository's layout, the workspace inside the package, it always does).
    """
    import roslib.packages

    found = roslib.packages.find_node(pkg, name)
    if not found:
        raise StackError(f"cannot find the {pkg} node {name}: is the catkin workspace built and sourced?")
    return found[0]

def run_dispatcher(opts: DemoOptions, mission_yaml: str, summary_path: str, log_path: str,
                   env: Dict[str, str], alive: Callable[[], Optional[str]],
                   children: List[Child], on_tick: Callable[[], None] = lambda: None) -> Optional[int]:
    """Run ``goal_dispatcher`` one-shot to the mission's end; its exit code (None if it hung).

    It is appended to ``children`` at once, so that an interrupt stops it too (SIGINT: it
    cancels its goals and writes its summary). ``on_tick`` is called every 0.2 s while it runs.
    """
    cmd = [node_executable("goal_dispatcher"), "__name:=goal_dispatcher", f"_mission:={mission_yaml}",
           f"_summary_file:={summary_path}", f"_mission_timeout_s:={opts.timeout:g}",
           f"_server_wait_s:={opts.startup_timeout:g}", "_one_shot:=true"]
    child = Child("goal_dispatcher", cmd, log_path, env)
    children.append(child)
    # The dispatcher enforces the mission limit itself (sim time); this wall-clock limit is the backstop.
    limit = time.monotonic() + opts.timeout + opts.startup_timeout + 30.0
    while child.proc.poll() is None and time.monotonic() < limit:
        if alive():
            LOG.error("the stack died during the mission")
            break
        on_tick()
        time.sleep(0.2)
    if child.proc.poll() is None:
        LOG.error("stopping goal_dispatcher (SIGINT: it cancels its goals and writes its summary)")
    hung = not _stops_within(child, 15.0)
    child.stop(15.0)
    return None if hung else child.proc.returncode

def _stops_within(child: Child, seconds: float) -> bool:
    """SIGINT ``child`` if it still runs; True if it then ends by itself within ``seconds``."""
    if child.proc.poll() is not None:
        return True
    child.proc.send_signal(signal.SIGINT)
    try:
        child.proc.wait(seconds)
    except subprocess.TimeoutExpired:
        return False
    return True
