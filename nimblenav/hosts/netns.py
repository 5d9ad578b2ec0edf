"""Network namespaces as hosts: one base station and N robot hosts on one bridge, on one machine.

Why namespaces: each one is a real network stack (its own interfaces, addresses, ports and
routes), so ROS nodes in different namespaces reach each other only over the veth links, exactly
as computers on a LAN do, and a link can be cut. Processes still share the file system, so every
host runs the same checkout.

Layout: the bridge lives *inside* the base station's namespace, with the base's address on it;
each robot host has one end of a veth pair (``eth0``) and the other end is a bridge port. No
address is ever given to an interface of the machine's own namespace, so nothing made here is
reachable from outside it, nor routes anywhere but between these namespaces.

Needs root (CAP_NET_ADMIN) and the ``ip`` command (iproute2).
"""
from __future__ import annotations

import contextlib
import ctypes
import os
import shutil
import subprocess
import threading
from dataclasses import dataclass
from typing import Iterator, List, Optional, Sequence

__all__ = ["HostError", "NetHost", "Network", "can_make_namespaces", "delete_namespaces", "entered", "netns_inode",
           "pid_netns_inode"]

NETNS_DIR = "/run/netns"
CLONE_NEWNET = 0x40000000


class HostError(RuntimeError):
    """A namespace host could not be made or used; the message says what to do."""


def can_make_namespaces() -> Optional[str]:
    """None where namespaces can be made here, else why not (for a test's skip reason)."""
    if shutil.which("ip") is None:
        return "the ip command (iproute2) is missing: apt-get install iproute2"
    if os.geteuid() != 0:
        return "network namespaces need root (CAP_NET_ADMIN): run as root, or in CI"
    return None


def _ip(args: Sequence[str], check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run(["ip", *args], check=False, capture_output=True, text=True)
    if check and proc.returncode != 0:
        raise HostError(f"ip {' '.join(args)} failed: {proc.stderr.strip() or proc.returncode}")
    return proc


def netns_inode(name: str) -> int:
    """The inode of a named namespace (``/run/netns/NAME``): what ``/proc/PID/ns/net`` of its processes shows."""
    return os.stat(os.path.join(NETNS_DIR, name)).st_ino


def pid_netns_inode(pid: int) -> Optional[int]:
    """The network namespace inode of process ``pid`` (None when it is gone)."""
    try:
        return os.stat(f"/proc/{pid}/ns/net").st_ino
    except OSError:
        return None


def _setns(fd: int) -> None:
    # libc's setns (os.setns is Python 3.12+)
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.setns(fd, CLONE_NEWNET) != 0:
        err = ctypes.get_errno()
        raise HostError(f"setns failed: {os.strerror(err)}")


@contextlib.contextmanager
def entered(netns: str) -> Iterator[None]:
    """Run this thread (and every thread and process it starts meanwhile) in namespace ``netns``.

    Why in-process: the caller's own ROS node (a test's, the demo's observer) must talk to the
    master on the base station as the base's other nodes do. Enter before starting any thread
    that must be inside; the thread returns to its own namespace on exit.
    """
    if threading.current_thread() is not threading.main_thread():
        raise HostError("enter a namespace from the main thread, before starting the threads that use it")
    own = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
    target = os.open(os.path.join(NETNS_DIR, netns), os.O_RDONLY)
    try:
        _setns(target)
        try:
            yield
        finally:
            _setns(own)
    finally:
        os.close(target)
        os.close(own)


@dataclass(frozen=True)
class NetHost:
    """One host: its namespace, its address on the shared subnet, and (robots) its bridge port."""

    name: str  # short name: "base", "robot0", ...
    netns: str
    address: str
    bridge_port: str = ""  # the veth end in the base's namespace ("" for the base itself)

    def exec_prefix(self) -> List[str]:
        """The argv prefix that runs a command on this host."""
        return ["ip", "netns", "exec", self.netns]

    def pids(self) -> List[int]:
        """Every process now in this host's namespace."""
        out = _ip(["netns", "pids", self.netns], check=False).stdout
        return [int(p) for p in out.split() if p.isdigit()]


class Network:
    """``robots`` robot hosts and one base station joined by a bridge in the base's namespace.

    ``tag`` keeps concurrent networks apart (namespace and interface names); ``subnet`` is the
    first three octets of a /24 that exists only inside these namespaces.
    """

    def __init__(self, robots: int, tag: str, subnet: str = "10.213.7") -> None:
        if robots < 1:
            raise HostError(f"a network needs at least one robot host, got {robots}")
        if robots > 200:
            raise HostError(f"{robots} robot hosts do not fit one /24; use at most 200")
        if len(tag) > 6 or not tag.isalnum():
            raise HostError(f"tag {tag!r}: at most 6 letters or digits (interface names are 15 characters)")
        self.tag = tag
        self.base = NetHost("base", f"nnh-{tag}-base", f"{subnet}.1")
        self.robots = [NetHost(f"robot{i}", f"nnh-{tag}-r{i}", f"{subnet}.{10 + i}", f"nv{tag}p{i}")
                       for i in range(robots)]
        self.bridge = "nnbr0"
        self.made: List[str] = []  # namespaces made so far, for teardown

    @property
    def hosts(self) -> List[NetHost]:
        return [self.base, *self.robots]

    def up(self) -> None:
        """Make every namespace and link; on any failure, undo what was made and raise."""
        try:
            self._add_netns(self.base)
            _ip(["-n", self.base.netns, "link", "add", self.bridge, "type", "bridge"])
            _ip(["-n", self.base.netns, "addr", "add", f"{self.base.address}/24", "dev", self.bridge])
            _ip(["-n", self.base.netns, "link", "set", self.bridge, "up"])
            for host in self.robots:
                self._add_netns(host)
                inner = f"nv{self.tag}h{host.name[5:]}"  # temporary name until it is eth0 inside
                _ip(["link", "add", inner, "type", "veth", "peer", "name", host.bridge_port])
                _ip(["link", "set", inner, "netns", host.netns])
                _ip(["link", "set", host.bridge_port, "netns", self.base.netns])
                _ip(["-n", host.netns, "link", "set", inner, "name", "eth0"])
                _ip(["-n", host.netns, "addr", "add", f"{host.address}/24", "dev", "eth0"])
                _ip(["-n", host.netns, "link", "set", "eth0", "up"])
                _ip(["-n", self.base.netns, "link", "set", host.bridge_port, "master", self.bridge])
                _ip(["-n", self.base.netns, "link", "set", host.bridge_port, "up"])
        except BaseException:
            self.down()
            raise

    def _add_netns(self, host: NetHost) -> None:
        if os.path.exists(os.path.join(NETNS_DIR, host.netns)):
            raise HostError(f"namespace {host.netns} already exists (left by an earlier run?): "
                            f"remove it with `ip netns delete {host.netns}`")
        _ip(["netns", "add", host.netns])
        self.made.append(host.netns)
        _ip(["-n", host.netns, "link", "set", "lo", "up"])

    def cut(self, host: NetHost) -> None:
        """Take ``host``'s link down at the bridge: its packets go nowhere, its TCP connections stall
        (no reset is sent, as when a Wi-Fi link drops)."""
        _ip(["-n", self.base.netns, "link", "set", host.bridge_port, "down"])

    def restore(self, host: NetHost) -> None:
        """Bring ``host``'s link back up (stalled TCP connections resume on their next retransmit)."""
        _ip(["-n", self.base.netns, "link", "set", host.bridge_port, "up"])

    def down(self) -> List[str]:
        """Kill every process still in these namespaces, then delete them (veths and bridge go with
        them). Returns what could not be removed (empty when all went)."""
        self.made = delete_namespaces(list(reversed(self.made)))
        return self.made


def delete_namespaces(names: Sequence[str]) -> List[str]:
    """Kill every process in each namespace, then delete it; returns those that could not be removed."""
    left: List[str] = []
    for netns in names:
        for pid in NetHost("", netns, "").pids():
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, 9)
        if _ip(["netns", "delete", netns], check=False).returncode != 0 and \
                os.path.exists(os.path.join(NETNS_DIR, netns)):
            left.append(netns)
    return left
