"""Fault: the ROS master dies mid-mission and is restarted; the dispatcher resumes from its state file.

ROS 1 cannot carry a graph over a master restart (nodes never register again with a new master),
so what must survive is the mission: the dispatcher notices the master is gone (~master_lost_s),
exits with code 3 leaving its state file and summary, and once the master, the move_base servers
and the dispatcher are started again with the same mission and state file, the goals already
reached are not sent again and the mission ends with exit code 0.

A third test covers a move_base that falls silent (as behind a cut network) and rejoins.

The move_base servers are the fake one below (run as a script of this file): each goal it gets
is appended to a log, so the test counts what each run really received, and it succeeds after
``GOAL_S`` seconds.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

import pytest
import yaml

try:
    import actionlib  # noqa: F401
    import rospy  # noqa: F401
    from move_base_msgs.msg import MoveBaseAction  # noqa: F401
except ImportError as exc:  # pragma: no cover - a machine without ROS
    pytest.skip(f"ROS 1 Python packages are not importable ({exc}): source env.sh on a machine with ROS",
                allow_module_level=True)

from nimblenav.demo.processes import node_executable  # noqa: E402
from nimblenav.faults import report_fault

AGENTS = ("turtle_0", "turtle_1")
PER_AGENT = 5
GOAL_S = 1.5
MASTER_LOST_S = 2.0
MISSION: Dict[str, Any] = {
    "name": "master_restart", "goal_timeout_s": 20.0,
    "waypoints": {agent: [{"id": f"{agent}_{i}", "x": float(i), "y": 5.0 * k} for i in range(PER_AGENT)]
                  for k, agent in enumerate(AGENTS)},
}
N_GOALS = PER_AGENT * len(AGENTS)


def fake_move_base(log_path: str, goal_s: float, first_goal_s: float) -> None:
    """A move_base action server that logs every goal ("x y" per line) and succeeds it after
    ``goal_s`` (its first goal after ``first_goal_s``); a cancelled goal is logged "cancel x y"."""
    import actionlib
    import rospy
    from move_base_msgs.msg import MoveBaseAction

    rospy.init_node("move_base_node")
    count = [0]

    def note(line: str) -> None:
        with open(log_path, "a", encoding="utf-8") as handle:  # a test log, read by the test
            handle.write(line + "\n")

    def execute(goal: Any) -> None:
        p = goal.target_pose.pose.position
        note(f"{p.x:.3f} {p.y:.3f}")
        count[0] += 1
        end = time.monotonic() + (first_goal_s if count[0] == 1 else goal_s)
        while time.monotonic() < end and not rospy.is_shutdown():
            if server.is_preempt_requested():
                note(f"cancel {p.x:.3f} {p.y:.3f}")
                server.set_preempted(text="canceled")
                return
            time.sleep(0.02)
        server.set_succeeded(text="Goal reached.")

    server = actionlib.SimpleActionServer("move_base", MoveBaseAction, execute, auto_start=False)
    server.start()
    rospy.spin()


def received(paths: List[Path]) -> List[Tuple[float, float]]:
    """Every goal the fake servers logged, as (x, y)."""
    out = []
    for path in paths:
        if path.exists():
            for line in path.read_text().split("\n"):
                if line.strip() and not line.startswith("cancel"):
                    x, y = line.split()
                    out.append((float(x), float(y)))
    return out


def read_json(path: Path) -> Optional[Dict[str, Any]]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None  # not written yet (it is replaced atomically, so never half-written)


class Run:
    """One start of the fake servers and the dispatcher on the test's master."""

    def __init__(self, master: Any, tmp: Path, tag: str, mission_path: Path, state_path: Path) -> None:
        self.master = master
        self.goal_logs = [tmp / f"goals_{tag}_{agent}.txt" for agent in AGENTS]
        self.servers = [master.spawn(f"fake_move_base_{tag}_{agent}",
                                     [sys.executable, os.path.abspath(__file__), "--fake-move-base", str(log),
                                      str(GOAL_S), str(GOAL_S), f"__ns:=/{agent}", "__name:=move_base_node"])
                        for agent, log in zip(AGENTS, self.goal_logs)]
        self.summary_path = tmp / f"summary_{tag}.json"
        self.dispatcher = master.spawn(f"goal_dispatcher_{tag}", [
            node_executable("goal_dispatcher"), "__name:=goal_dispatcher", f"_mission:={mission_path}",
            f"_state_file:={state_path}", f"_summary_file:={self.summary_path}", "_check_map:=false",
            "_make_plan_service:=''", f"_agents:={','.join(AGENTS)}", "_server_wait_s:=20.0",
            f"_master_lost_s:={MASTER_LOST_S}", "_rate_hz:=20.0"])

    def log(self) -> str:
        return Path(self.dispatcher.log_path).read_text(errors="replace")

    def wait(self, timeout_s: float) -> int:
        try:
            return self.dispatcher.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            pytest.fail(f"the dispatcher did not exit within {timeout_s:g} s; its log:\n{self.log()[-4000:]}")

    def stop_servers(self) -> None:
        for server in self.servers:
            server.stop(5.0)


def test_master_restart_resumes_without_resending_reached_goals(ros_master: Any, tmp_path: Path,
                                                                capsys: pytest.CaptureFixture) -> None:
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(MISSION))
    state_path = tmp_path / "state" / "progress.json"

    # Run 1: the master is killed once some goals are reached.
    first = Run(ros_master, tmp_path, "1", mission_path, state_path)
    deadline = time.monotonic() + 40.0
    while True:
        state = read_json(state_path)
        reached = [g for g, s in (state or {}).get("goals", {}).items() if s["state"] == "SUCCEEDED"]
        if len(reached) >= 2:
            break
        assert first.dispatcher.proc.poll() is None, f"the dispatcher ended early:\n{first.log()[-4000:]}"
        assert time.monotonic() < deadline, f"no goal reached within 40 s:\n{first.log()[-4000:]}"
        time.sleep(0.1)
    killed_at = time.monotonic()
    ros_master.kill()
    code = first.wait(MASTER_LOST_S + 15.0)
    exited_after = time.monotonic() - killed_at
    log1 = first.log()
    assert code == 3, f"exit code {code}, expected 3 (master lost):\n{log1[-4000:]}"
    assert f"ROS master at {ros_master.uri} unreachable" in log1 and str(state_path) in log1, log1[-4000:]
    assert exited_after < MASTER_LOST_S + 5.0, f"took {exited_after:.1f} s to notice the master was gone"
    state = read_json(state_path)
    assert state is not None and state["mission"] == "master_restart", state
    kept = sorted(g for g, s in state["goals"].items() if s["state"] == "SUCCEEDED")
    assert 2 <= len(kept) < N_GOALS, f"the kill must land mid-mission: {kept}"
    summary1 = read_json(first.summary_path)
    assert summary1 is not None and not summary1["succeeded"] and "master" in summary1["stopped_reason"]
    assert {g["goal"] for g in summary1["goals"] if g["result"] == "SUCCEEDED"} == set(kept)
    first.stop_servers()
    sent_first = received(first.goal_logs)

    # Run 2: a new master on the same port, new servers, the same mission and state file.
    ros_master.start()
    second = Run(ros_master, tmp_path, "2", mission_path, state_path)
    code = second.wait(45.0)
    log2 = second.log()
    assert code == 0, f"the resumed mission failed (exit {code}):\n{log2[-4000:]}"
    assert (f"resuming mission master_restart from {state_path}: {len(kept)} of {N_GOALS} goals already reached"
            in log2), log2[-4000:]
    second.stop_servers()
    goals = {g["id"]: (g["x"], g["y"]) for wps in MISSION["waypoints"].values() for g in wps}
    sent_second = received(second.goal_logs)
    resent = [xy for xy in sent_second if xy in {goals[g] for g in kept}]
    assert resent == [], f"goals reached before the restart were sent again: {resent}"
    assert sorted(sent_second) == sorted(xy for g, xy in goals.items() if g not in kept), \
        "each goal not reached before the restart is sent once"
    summary2 = read_json(second.summary_path)
    assert summary2 is not None and summary2["succeeded"] and summary2["goals_succeeded"] == N_GOALS
    assert sorted(g["goal"] for g in summary2["goals"] if g["resumed"]) == kept
    final = read_json(state_path)
    assert final["done"] and all(s["state"] == "SUCCEEDED" for s in final["goals"].values())
    assert len(sent_first) >= len(kept)
    with capsys.disabled():
        report_fault(f"fault master_restart: dispatcher exited after {exited_after:.1f} s (code 3), resumed with "
                     f"{len(kept)}/{N_GOALS} goals kept, {len(resent)} re-sent")


def test_state_file_of_another_mission_or_corrupt_is_refused(ros_master: Any, tmp_path: Path) -> None:
    state_path = tmp_path / "progress.json"
    other = dict(MISSION, name="other", waypoints={"turtle_0": [{"id": "x", "x": 9.0, "y": 9.0}]})
    for content, words in ((None, "was written for mission 'other'"), ("{corrupt", "is corrupt")):
        if content is None:  # a valid state file of another mission: write it with the progress module
            from nimblenav.mission import MissionScheduler, parse_mission, progress_of, write_progress

            write_progress(progress_of(MissionScheduler(parse_mission(other, list(AGENTS)))), str(state_path))
        else:
            state_path.write_text(content)
        before = state_path.read_text()
        mission_path = tmp_path / "mission.yaml"
        mission_path.write_text(yaml.safe_dump(MISSION))
        child = ros_master.spawn("goal_dispatcher_refused", [
            node_executable("goal_dispatcher"), "__name:=goal_dispatcher", f"_mission:={mission_path}",
            f"_state_file:={state_path}", "_check_map:=false", f"_agents:={','.join(AGENTS)}"])
        code = child.proc.wait(30.0)
        log = Path(child.log_path).read_text(errors="replace")
        assert code == 2, log
        assert words in log and str(state_path) in log, log
        assert state_path.read_text() == before, "a refused state file was overwritten"


def test_silent_move_base_is_dropped_then_rejoins_and_its_old_goal_is_cancelled(ros_master: Any,
                                                                                 tmp_path: Path,
                                                                                 capsys: pytest.CaptureFixture) -> None:
    """A robot whose network is cut keeps its TCP connections but falls silent: here its move_base
    is stopped (SIGSTOP) mid-goal, which looks the same to the dispatcher. It must be dropped after
    ~server_silent_s, rejoin ~server_back_s after it speaks again (SIGCONT), cancel the goal that
    move_base still runs from before, and take goals again."""
    mission = {"name": "silent", "goal_timeout_s": 60.0,
               "waypoints": {"turtle_0": [{"id": "w0", "x": 1.0, "y": 0.0}, {"id": "w1", "x": 2.0, "y": 0.0}],
                             "turtle_1": [{"id": f"v{i}", "x": float(i), "y": 5.0} for i in range(8)]}}
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(mission))
    logs = {agent: tmp_path / f"goals_{agent}.txt" for agent in AGENTS}
    first_goal_s = {"turtle_0": 30.0, "turtle_1": 1.0}  # turtle_0's first goal outlasts its silence
    servers = {agent: ros_master.spawn(f"fake_move_base_{agent}", [
        sys.executable, os.path.abspath(__file__), "--fake-move-base", str(logs[agent]), "1.0",
        str(first_goal_s[agent]), f"__ns:=/{agent}", "__name:=move_base_node"]) for agent in AGENTS}
    summary_path = tmp_path / "summary.json"
    dispatcher = ros_master.spawn("goal_dispatcher", [
        node_executable("goal_dispatcher"), "__name:=goal_dispatcher", f"_mission:={mission_path}",
        f"_summary_file:={summary_path}", "_check_map:=false", "_make_plan_service:=''",
        f"_agents:={','.join(AGENTS)}", "_server_silent_s:=2.0", "_server_back_s:=1.0", "_rate_hz:=20.0"])
    stopped = servers["turtle_0"].proc.pid
    deadline = time.monotonic() + 30.0
    while not received([logs["turtle_0"]]):
        assert dispatcher.proc.poll() is None and time.monotonic() < deadline, "turtle_0 never got a goal"
        time.sleep(0.1)
    os.kill(stopped, signal.SIGSTOP)
    try:
        time.sleep(4.0)  # silent for 4 s: dropped after 2
    finally:
        os.kill(stopped, signal.SIGCONT)
    resumed_at = time.monotonic()
    try:
        code = dispatcher.proc.wait(40.0)
    except subprocess.TimeoutExpired:
        pytest.fail("the dispatcher did not end the mission")
    log = Path(dispatcher.log_path).read_text(errors="replace")
    assert code == 0, log[-4000:]
    assert "turtle_0: move_base server /turtle_0/move_base silent for" in log, log[-4000:]
    assert "turtle_0: move_base server /turtle_0/move_base is back after" in log, log[-4000:]
    summary = read_json(summary_path)
    assert summary is not None and summary["succeeded"] and summary["dropped_agents"] == []
    records = {g["goal"]: g for g in summary["goals"]}
    assert records["w0"]["history"][0]["agent"] == "turtle_0"
    assert records["w0"]["history"][0]["outcome"] == "AGENT_LOST"
    lines = logs["turtle_0"].read_text().split("\n")
    assert "cancel 1.000 0.000" in lines, f"the goal turtle_0 ran before its silence was not cancelled: {lines}"
    taken = [g for g, r in records.items() if r["history"][-1]["agent"] == "turtle_0"
             and r["history"][-1]["outcome"] == "SUCCEEDED"]
    assert taken, f"turtle_0 reached no goal after it rejoined: {records}"
    with capsys.disabled():
        report_fault(f"fault move_base_silent: dropped after 2 s of silence, rejoined after SIGCONT, old goal "
                     f"cancelled, then reached {', '.join(sorted(taken))}; mission finished "
                     f"{time.monotonic() - resumed_at:.1f} s after it spoke again")


def sim_clock() -> None:
    """A simulator's /clock alone: sim time at real time, 50 Hz."""
    import rospy
    from rosgraph_msgs.msg import Clock

    rospy.init_node("simulator")
    pub = rospy.Publisher("/clock", Clock, queue_size=1)
    start = time.monotonic()
    while not rospy.core.is_shutdown_requested():
        pub.publish(Clock(clock=rospy.Time.from_sec(time.monotonic() - start + 1.0)))
        time.sleep(0.02)


def test_master_lost_with_its_simulator_under_sim_time_still_exits(ros_master: Any, tmp_path: Path) -> None:
    """roslaunch stopped on the base station takes the master and the simulator (/clock) at once:
    a dispatcher on sim time must still notice, save its progress and exit (code 3), not hang."""
    import xmlrpc.client

    xmlrpc.client.ServerProxy(ros_master.uri).setParam("/integration_test", "/use_sim_time", True)
    clock = ros_master.spawn("sim_clock", [sys.executable, os.path.abspath(__file__), "--sim-clock"])
    mission_path = tmp_path / "mission.yaml"
    mission_path.write_text(yaml.safe_dump(MISSION))
    state_path = tmp_path / "progress.json"
    run = Run(ros_master, tmp_path, "sim", mission_path, state_path)
    deadline = time.monotonic() + 40.0
    while not any(s["state"] == "SUCCEEDED" for s in ((read_json(state_path) or {}).get("goals") or {}).values()):
        assert run.dispatcher.proc.poll() is None, f"the dispatcher ended early:\n{run.log()[-4000:]}"
        assert time.monotonic() < deadline, f"no goal reached within 40 s:\n{run.log()[-4000:]}"
        time.sleep(0.1)
    clock.stop(5.0)  # the clock stops first, as the simulator dies with the launch
    ros_master.kill()
    code = run.wait(MASTER_LOST_S + 20.0)
    assert code == 3, f"exit code {code}, expected 3 (master lost):\n{run.log()[-4000:]}"
    state = read_json(state_path)
    assert state is not None and any(s["state"] == "SUCCEEDED" for s in state["goals"].values())
    run.stop_servers()


if __name__ == "__main__" and len(sys.argv) >= 5 and sys.argv[1] == "--fake-move-base":
    fake_move_base(sys.argv[2], float(sys.argv[3]), float(sys.argv[4]))
elif __name__ == "__main__" and len(sys.argv) >= 2 and sys.argv[1] == "--sim-clock":
    sim_clock()
