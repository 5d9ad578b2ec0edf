"""An sshd of its own on each robot host, and the client files roslaunch reads to reach them.

roslaunch starts a ``<machine>``'s nodes over ssh with paramiko: it reads ``~/.ssh/config``
(user, IdentityFile) and ``~/.ssh/known_hosts`` and refuses an unknown host. So the base station
gets a home folder of its own (``HOME`` for the processes started there) holding exactly those
two files, for a key made for this run only; the user's own ``~/.ssh`` is never touched.
"""
from __future__ import annotations

import os
import subprocess
import time
from typing import Dict, List, Sequence

from nimblenav.hosts.netns import HostError, NetHost
from nimblenav.io_utils import atomic_write_text

__all__ = ["SSHD", "ClientFiles", "make_key", "sshd_config"]

SSHD = "/usr/sbin/sshd"


def make_key(path: str, comment: str = "nimblenav-hosts") -> str:
    """An ed25519 key pair at ``path`` / ``path.pub`` without passphrase; returns the public line."""
    if not os.path.exists(path):
        proc = subprocess.run(["ssh-keygen", "-q", "-t", "ed25519", "-N", "", "-C", comment, "-f", path],
                              check=False, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        if proc.returncode != 0:
            raise HostError(f"ssh-keygen could not make {path}: {proc.stdout.strip()} "
                            "(apt-get install openssh-client)")
    with open(path + ".pub", encoding="utf-8") as handle:
        return handle.read().strip()


def sshd_config(host: NetHost, folder: str) -> str:
    """sshd_config for ``host``: its address only, key login for root, files kept in ``folder``."""
    return "\n".join([
        f"ListenAddress {host.address}",
        "Port 22",
        f"HostKey {folder}/host_key",
        f"PidFile {folder}/sshd.pid",
        f"AuthorizedKeysFile {folder}/authorized_keys",
        "PermitRootLogin prohibit-password",
        "PasswordAuthentication no",
        "KbdInteractiveAuthentication no",
        "UsePAM no",
        "StrictModes no",  # the run's folder is the test's, not a home with ssh's modes
        "PrintMotd no",
        "LogLevel ERROR",
        "",
    ])


def prepare_host(host: NetHost, folder: str, client_pub: str) -> str:
    """Write ``host``'s host key, authorized_keys and config under ``folder``; returns its host key line."""
    os.makedirs(folder, exist_ok=True)
    host_pub = make_key(os.path.join(folder, "host_key"), f"nimblenav-{host.name}")
    atomic_write_text(os.path.join(folder, "authorized_keys"), client_pub + "\n")
    atomic_write_text(os.path.join(folder, "sshd_config"), sshd_config(host, folder))
    os.makedirs("/run/sshd", exist_ok=True)  # sshd's privilege-separation folder
    return host_pub


class ClientFiles:
    """The base station's ``HOME/.ssh``: config (user, key) and known_hosts for every robot host."""

    def __init__(self, home: str, key: str, user: str) -> None:
        self.home, self.key, self.user = home, key, user
        self.ssh_dir = os.path.join(home, ".ssh")

    def write(self, hosts: Sequence[NetHost], host_keys: Dict[str, str]) -> None:
        os.makedirs(self.ssh_dir, mode=0o700, exist_ok=True)
        blocks: List[str] = []
        known: List[str] = []
        for host in hosts:
            blocks += [f"Host {host.address}", f"  User {self.user}", f"  IdentityFile {self.key}",
                       "  IdentitiesOnly yes", ""]
            kind, blob = host_keys[host.name].split()[:2]
            known.append(f"{host.address} {kind} {blob}")
        atomic_write_text(os.path.join(self.ssh_dir, "config"), "\n".join(blocks))
        atomic_write_text(os.path.join(self.ssh_dir, "known_hosts"), "\n".join(known) + "\n")

    def ssh_command(self, host: NetHost, command: Sequence[str]) -> List[str]:
        """``ssh`` as roslaunch will log in (same key, same known_hosts), for a readiness check."""
        return ["ssh", "-F", os.path.join(self.ssh_dir, "config"), "-o", "BatchMode=yes",
                "-o", f"UserKnownHostsFile={os.path.join(self.ssh_dir, 'known_hosts')}",
                "-o", "StrictHostKeyChecking=yes", "-o", "ConnectTimeout=2", host.address, *command]


def wait_for_login(base: NetHost, client: ClientFiles, host: NetHost, timeout_s: float = 15.0) -> None:
    """Log in from the base station to ``host`` until it works; raise naming the last error."""
    deadline = time.monotonic() + timeout_s
    last = ""
    while time.monotonic() < deadline:
        proc = subprocess.run(base.exec_prefix() + client.ssh_command(host, ["true"]),
                              check=False, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              env=dict(os.environ, HOME=client.home), timeout=10)
        if proc.returncode == 0:
            return
        last = proc.stdout.strip()
        time.sleep(0.3)
    raise HostError(f"cannot log in to {host.name} ({host.address}) from the base station within "
                    f"{timeout_s:.0f} s: {last or 'no answer'}")
