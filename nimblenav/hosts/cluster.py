"""A base station and N robot hosts, each a network namespace, the robots with their own sshd.

    with HostCluster(2, "/tmp/run") as cluster:
        env = cluster.base_env()            # ROS_IP, HOME (ssh files), ROS_MASTER_URI for the base
        subprocess.run(cluster.base.exec_prefix() + ["roslaunch", ...], env=env)
        cluster.machine(0)                  # the robots file's `machine:` entry of robot host 0
        cluster.host_of_pid(pid)            # which host a node runs on (from /proc)

Everything is removed on exit, on an exception and on Ctrl-C (the caller's ``with``), and a
state file (``cluster.json``) lets ``python -m nimblenav.hosts down FOLDER`` (or ``clean``)
remove what a killed run left.
"""
from __future__ import annotations

import contextlib
import getpass
import json
import logging
import os
import time
import xmlrpc.client
from typing import Any, Dict, List, Optional, Sequence

from nimblenav.demo.processes import Child
from nimblenav.hosts.netns import HostError, NetHost, Network, delete_namespaces, entered, netns_inode, pid_netns_inode
from nimblenav.hosts.sshd import SSHD, ClientFiles, make_key, prepare_host, wait_for_login
from nimblenav.io_utils import atomic_write_text
from nimblenav.machine import ros_home
from nimblenav.net import xmlrpc_call

__all__ = ["STATE_FILE", "HostCluster", "clean", "tag_for_pid"]

LOG = logging.getLogger("nimblenav.hosts")
STATE_FILE = "cluster.json"
_DIGITS = "0123456789abcdefghijklmnopqrstuvwxyz"


def tag_for_pid(pid: int) -> str:
    """The owner's pid in base 36 (at most 5 characters for Linux pids): names stay unique per
    process, and ``clean`` can tell whether a network's owner is still alive."""
    out = ""
    while True:
        pid, digit = divmod(pid, 36)
        out = _DIGITS[digit] + out
        if pid == 0:
            return out


def pid_of_tag(tag: str) -> int:
    return int(tag, 36)


class HostCluster:
    """``robots`` robot hosts (sshd each) and a base station, in namespaces under ``folder``."""

    def __init__(self, robots: int, folder: str, user: str = "") -> None:
        self.folder = os.path.abspath(folder)
        self.network = Network(robots, tag_for_pid(os.getpid()))
        self.user = user or getpass.getuser()
        self.client = ClientFiles(os.path.join(self.folder, "base_home"), os.path.join(self.folder, "client_key"),
                                  self.user)
        self.sshd: Dict[str, Child] = {}

    @property
    def base(self) -> NetHost:
        return self.network.base

    @property
    def robots(self) -> List[NetHost]:
        return self.network.robots

    # ------------------------------------------------------------------ up and down
    def up(self, login_timeout_s: float = 15.0) -> None:
        """Namespaces, links, keys, one sshd per robot host, each login tried once; undone on failure."""
        t0 = time.monotonic()
        os.makedirs(self.folder, exist_ok=True)
        self._write_state()
        try:
            self.network.up()
            client_pub = make_key(self.client.key)
            host_keys = {}
            for host in self.robots:
                folder = os.path.join(self.folder, host.name)
                host_keys[host.name] = prepare_host(host, folder, client_pub)
                self.sshd[host.name] = Child(f"sshd {host.name}", host.exec_prefix() + [
                    SSHD, "-D", "-e", "-f", os.path.join(folder, "sshd_config")],
                    os.path.join(folder, "sshd.log"), dict(os.environ))
            self.client.write(self.robots, host_keys)
            for host in self.robots:
                reason = self.sshd[host.name].dead()
                if reason:
                    raise HostError(reason)
                wait_for_login(self.base, self.client, host, login_timeout_s)
        except BaseException:
            self.down()
            raise
        LOG.info("hosts up in %.1f s: base %s (%s), %s", time.monotonic() - t0, self.base.netns, self.base.address,
                 ", ".join(f"{h.name} {h.address}" for h in self.robots))

    def down(self) -> None:
        """Stop every sshd, kill what is left in the namespaces, delete them; the state file goes last."""
        for child in self.sshd.values():
            child.stop(3.0)
        self.sshd.clear()
        left = self.network.down()
        if left:
            LOG.error("could not delete namespace(s) %s: remove them with `ip netns delete NAME`", ", ".join(left))
            return
        with contextlib.suppress(FileNotFoundError):
            os.unlink(os.path.join(self.folder, STATE_FILE))

    def __enter__(self) -> HostCluster:
        self.up()
        return self

    def __exit__(self, *_exc: Any) -> None:
        self.down()

    def _write_state(self) -> None:
        state = {"owner_pid": os.getpid(), "namespaces": [h.netns for h in self.network.hosts],
                 "hosts": {h.name: {"netns": h.netns, "address": h.address} for h in self.network.hosts}}
        atomic_write_text(os.path.join(self.folder, STATE_FILE), json.dumps(state, indent=2) + "\n")

    # ------------------------------------------------------------------ use
    def base_env(self, env: Optional[Dict[str, str]] = None, master_port: int = 11311) -> Dict[str, str]:
        """The environment of a process on the base station: it advertises the base's address
        (ROS_IP, ROS_HOSTNAME unset), finds the master there, and roslaunch finds the ssh files.

        ROS_HOME stays where it was, since HOME changes (the numba cache and logs live there).
        """
        out = dict(os.environ if env is None else env)
        out.pop("ROS_HOSTNAME", None)
        out.pop("ROSLAUNCH_SSH_UNKNOWN", None)  # the hosts are known: never accept unknown ones
        out["ROS_HOME"] = ros_home()
        out.update(ROS_IP=self.base.address, HOME=self.client.home,
                   ROS_MASTER_URI=f"http://{self.base.address}:{master_port}")
        return out

    def machine(self, index: int, env_loader: str = "", timeout_s: float = 20.0) -> Dict[str, Any]:
        """The robots file's ``machine:`` entry for robot host ``index`` (``env_loader``: the
        package's ``launch/env_loader.sh`` unless given; every host sees the same file system)."""
        if not env_loader:
            import rospkg

            env_loader = os.path.join(rospkg.RosPack().get_path("nimblenav"), "launch", "env_loader.sh")
        host = self.robots[index]
        return {"address": host.address, "user": self.user, "env_loader": env_loader, "timeout": timeout_s}

    def host_of_pid(self, pid: int) -> Optional[str]:
        """The name of the host (``base``, ``robot0``, ...) process ``pid`` runs on; None if elsewhere or gone."""
        inode = pid_netns_inode(pid)
        for host in self.network.hosts:
            if inode is not None and inode == netns_inode(host.netns):
                return host.name
        return None

    def placement(self, master_uri: str, nodes: Sequence[str]) -> Dict[str, Dict[str, Any]]:
        """Where each named node runs: its pid (asked of the node over XML-RPC) and its host, from /proc."""
        out: Dict[str, Dict[str, Any]] = {}
        for node in nodes:
            entry: Dict[str, Any] = {"pid": None, "host": None, "uri": None}
            try:
                code, _msg, uri = xmlrpc_call(master_uri, "lookupNode", "/nimblenav_hosts", node)
                if code == 1:
                    entry["uri"] = uri
                    code, _msg, pid = xmlrpc_call(uri, "getPid", "/nimblenav_hosts")
                    if code == 1:
                        entry.update(pid=int(pid), host=self.host_of_pid(int(pid)))
            except (OSError, xmlrpc.client.Error) as exc:
                entry["error"] = str(exc)
            out[node] = entry
        return out

    def on_base(self) -> Any:
        """``with cluster.on_base():`` this thread, and what it starts, runs on the base station."""
        return entered(self.base.netns)

    def cut(self, index: int) -> None:
        """Cut robot host ``index``'s network link (see :meth:`Network.cut`)."""
        self.network.cut(self.robots[index])

    def restore(self, index: int) -> None:
        self.network.restore(self.robots[index])


def clean(folder: str = "", all_dead: bool = False) -> List[str]:
    """Remove what a killed run left: the namespaces named in ``folder``'s state file, or with
    ``all_dead`` every ``nnh-*`` namespace whose owner process is gone. Returns what was removed."""
    names: List[str] = []
    if folder:
        path = os.path.join(folder, STATE_FILE)
        try:
            with open(path, encoding="utf-8") as handle:
                names = list(json.load(handle)["namespaces"])
        except (OSError, ValueError, KeyError) as exc:
            raise HostError(f"cannot read {path}: {exc}") from None
    if all_dead:
        for name in sorted(os.listdir("/run/netns")) if os.path.isdir("/run/netns") else []:
            parts = name.split("-")
            if len(parts) == 3 and parts[0] == "nnh" and not os.path.exists(f"/proc/{pid_of_tag(parts[1])}"):
                names.append(name)
    present = [n for n in dict.fromkeys(names) if os.path.exists(f"/run/netns/{n}")]
    left = delete_namespaces(present)
    removed = [n for n in present if n not in left]
    if folder and not left:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(os.path.join(folder, STATE_FILE))
    return removed
