"""``multi_turtle.launch`` across hosts: the base station and one namespace host per robot.

The base station (its own namespace) runs the master and ``multi_turtle.launch`` with a robots
file that names a machine per robot; roslaunch starts each robot's nodes over ssh on that
robot's host through ``launch/env_loader.sh``, as on real robots. What this process asks of the
master goes through the base's network (it enters it for each XML-RPC call). Used by the
multi-host tests and ``bench/mission.py --hosts``.
"""
from __future__ import annotations

import json
import os
import subprocess
from typing import Any, Dict, List, Optional, Sequence

import yaml

from nimblenav.demo.processes import Child, Launch, StackError, node_executable, tail, wait_until
from nimblenav.hosts.cluster import HostCluster
from nimblenav.net import xmlrpc_call

__all__ = ["BASE_NODES", "MASTER_PORT", "ROBOT_NODES", "HostFleet", "wait_exit"]

ROBOT_NODES = ("move_base_node", "fake_localization", "robot_state_publisher")
BASE_NODES = ("/map_server", "/simulator")
MASTER_PORT = 11311  # the base station's own network: no other master can be there


class HostFleet:
    """Robots at ``poses`` (``turtle_0`` ...) on hosts of their own under ``folder``; the cluster,
    its master and roslaunch. :meth:`close` undoes everything."""

    def __init__(self, folder: str, poses: Sequence[Sequence[float]], nav: str = "lite", sim: str = "lite",
                 map_yaml: str = "") -> None:
        import rospkg

        self.folder = folder
        self.pkg = rospkg.RosPack().get_path("nimblenav")
        self.robots = [f"turtle_{i}" for i in range(len(poses))]
        self.poses = [list(p) for p in poses]
        self.nav, self.sim, self.map_yaml = nav, sim, map_yaml
        self.logs = os.path.join(folder, "logs")
        os.makedirs(self.logs, exist_ok=True)
        self.cluster = HostCluster(len(poses), os.path.join(folder, "hosts"))
        self.launch: Optional[Launch] = None
        self.env: Dict[str, str] = {}

    def robots_file(self) -> str:
        """The robots YAML: each robot with the ``machine:`` of its host."""
        doc = {"robots": [{"name": name, "pose": pose, "machine": self.cluster.machine(i)}
                          for i, (name, pose) in enumerate(zip(self.robots, self.poses))]}
        path = os.path.join(self.folder, "robots.yaml")
        with open(path, "w", encoding="utf-8") as handle:
            yaml.safe_dump(doc, handle)
        return path

    def start(self, timeout_s: float = 120.0) -> None:
        """Hosts, master, roslaunch; returns once every robot's nodes and the base's are registered."""
        self.cluster.up()
        self.env = self.cluster.base_env(master_port=MASTER_PORT)
        self.env["ROS_LOG_DIR"] = self.logs
        launch_file = os.path.join(self.pkg, "launch", "multi_turtle.launch")
        args = [f"robots:={self.robots_file()}", f"nav:={self.nav}", f"sim:={self.sim}", "rviz:=false",
                f"out_dir:={os.path.join(self.folder, 'fleet')}"]
        if self.map_yaml:
            args.append(f"map:={self.map_yaml}")
        self.launch = Launch(launch_file, MASTER_PORT, self.logs, self.env, args=args,
                             prefix=self.cluster.base.exec_prefix())
        if not wait_until(self.master_up, timeout_s, self.launch.dead):
            raise StackError("the base station's master did not answer")
        self.launch.start_roslaunch()
        wanted = [f"/{r}/{n}" for r in self.robots for n in ROBOT_NODES] + list(BASE_NODES)
        if not wait_until(lambda: not self.missing(wanted), timeout_s, self.launch.dead, period=0.5):
            raise StackError(f"nodes {self.missing(wanted)} never registered; roslaunch's log ends:\n"
                             f"{tail(self.launch.log_path, 40)}")

    # ---------------------------------------------------------------- the base's network, from here
    def master(self, method: str, *args: Any) -> Any:
        """``method(*args)`` of the master's XML-RPC API (call it inside ``self.cluster.on_base()``)."""
        return xmlrpc_call(self.env["ROS_MASTER_URI"], method, *args)

    def master_up(self) -> bool:
        with self.cluster.on_base():
            try:
                self.master("getPid", "/test")
            except OSError:
                return False
        return True

    def missing(self, nodes: Sequence[str]) -> List[str]:
        """Which of ``nodes`` the master does not know (yet)."""
        with self.cluster.on_base():
            _code, _msg, state = self.master("getSystemState", "/test")
        known = {n for group in state for _topic, names in group for n in names}
        return [n for n in nodes if n not in known]

    def placement(self, nodes: Sequence[str]) -> Dict[str, Dict[str, Any]]:
        """Each node's pid and host (see :meth:`HostCluster.placement`)."""
        with self.cluster.on_base():
            return self.cluster.placement(self.env["ROS_MASTER_URI"], nodes)

    # ---------------------------------------------------------------- processes on the base station
    def dispatcher(self, name: str, mission: Dict[str, Any], params: Sequence[str] = ()) -> Child:
        """goal_dispatcher on the base station, one-shot, with ``mission`` and its summary file."""
        path = os.path.join(self.folder, f"{name}_mission.yaml")
        with open(path, "w", encoding="utf-8") as handle:
            yaml.safe_dump(mission, handle)
        cmd = [*self.cluster.base.exec_prefix(), node_executable("goal_dispatcher"), f"__name:={name}",
               f"_mission:={path}", f"_summary_file:={self.summary_path(name)}", "_one_shot:=true", *params]
        return Child(name, cmd, os.path.join(self.logs, f"{name}.log"), self.env)

    def summary_path(self, name: str) -> str:
        return os.path.join(self.folder, f"{name}_summary.json")

    def summary(self, name: str) -> Dict[str, Any]:
        """The summary a dispatcher named ``name`` wrote."""
        with open(self.summary_path(name), encoding="utf-8") as handle:
            return json.load(handle)

    def close(self) -> None:
        """roslaunch (it stops the robots' nodes over ssh), the master, then the hosts."""
        if self.launch is not None:
            self.launch.stop()
        self.cluster.down()


def wait_exit(child: Child, timeout_s: float) -> int:
    """The child's exit code; stopped and a failure raised if it runs past ``timeout_s``."""
    try:
        code = child.proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        child.stop(10.0)
        raise AssertionError(f"{child.name} still ran after {timeout_s:.0f} s; its log ends:\n"
                             f"{tail(child.log_path, 40)}") from None
    child.stop(1.0)  # closes its log; ends anything it left in its session
    return code
