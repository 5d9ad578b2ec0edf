"""nimblenav.hosts: names, configs and client files (anywhere), real namespaces and links (root)."""
from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

from nimblenav.hosts import HostError, can_make_namespaces, clean
from nimblenav.hosts.cluster import STATE_FILE, HostCluster, pid_of_tag, tag_for_pid
from nimblenav.hosts.netns import NetHost, Network, pid_netns_inode
from nimblenav.hosts.sshd import ClientFiles, sshd_config

needs_root = pytest.mark.skipif(can_make_namespaces() is not None, reason=str(can_make_namespaces()))


@pytest.mark.parametrize("pid", [1, 35, 36, 4194304, 99999])
def test_tag_round_trips_and_fits_interface_names(pid: int) -> None:
    tag = tag_for_pid(pid)
    assert pid_of_tag(tag) == pid and len(tag) <= 5
    net = Network(200, tag)
    names = [h.bridge_port for h in net.robots] + [f"nv{tag}h{h.name[5:]}" for h in net.robots]
    assert max(len(n) for n in names) <= 15  # Linux interface names


@pytest.mark.parametrize("robots, tag, needle", [(0, "a", "at least one"), (201, "a", "at most 200"),
                                                 (2, "bad-tag", "at most 6 letters")])
def test_bad_networks_are_refused(robots: int, tag: str, needle: str) -> None:
    with pytest.raises(HostError, match=needle):
        Network(robots, tag)


def test_addresses_are_one_subnet_base_first() -> None:
    net = Network(3, "t1")
    assert net.base.address == "10.213.7.1"
    assert [h.address for h in net.robots] == ["10.213.7.10", "10.213.7.11", "10.213.7.12"]
    assert len({h.netns for h in net.hosts}) == 4


def test_sshd_config_listens_on_the_host_only_with_keys(tmp_path: Path) -> None:
    text = sshd_config(NetHost("robot0", "ns", "10.213.7.10"), str(tmp_path))
    assert "ListenAddress 10.213.7.10" in text
    assert "PasswordAuthentication no" in text and "PermitRootLogin prohibit-password" in text
    assert f"AuthorizedKeysFile {tmp_path}/authorized_keys" in text


def test_client_files_name_each_host_its_key_and_host_key(tmp_path: Path) -> None:
    hosts = [NetHost("robot0", "a", "10.213.7.10"), NetHost("robot1", "b", "10.213.7.11")]
    client = ClientFiles(str(tmp_path / "home"), "/k/client_key", "root")
    client.write(hosts, {"robot0": "ssh-ed25519 AAAA0 c", "robot1": "ssh-ed25519 AAAA1 c"})
    config = (tmp_path / "home" / ".ssh" / "config").read_text()
    known = (tmp_path / "home" / ".ssh" / "known_hosts").read_text().splitlines()
    assert config.count("IdentityFile /k/client_key") == 2 and "Host 10.213.7.11" in config
    assert known == ["10.213.7.10 ssh-ed25519 AAAA0", "10.213.7.11 ssh-ed25519 AAAA1"]


def test_clean_refuses_an_unreadable_state_file(tmp_path: Path) -> None:
    (tmp_path / STATE_FILE).write_text("{not json")
    with pytest.raises(HostError, match="cannot read"):
        clean(str(tmp_path))


def _reaches(cluster: HostCluster, address: str) -> bool:
    with cluster.on_base():
        try:
            socket.create_connection((address, 22), timeout=1.0).close()
        except OSError:
            return False
    return True


@needs_root
def test_cluster_hosts_reach_each_other_until_cut_and_all_goes_on_exit(tmp_path: Path) -> None:
    cluster = HostCluster(2, str(tmp_path))
    with cluster:
        netns = [h.netns for h in cluster.network.hosts]
        assert all(os.path.exists(f"/run/netns/{n}") for n in netns)
        robot = cluster.robots[1]
        assert _reaches(cluster, robot.address)  # its sshd, through the bridge
        assert cluster.host_of_pid(cluster.sshd["robot1"].proc.pid) == "robot1"
        assert cluster.host_of_pid(os.getpid()) is None  # this process: on none of them
        with cluster.on_base():
            assert cluster.host_of_pid(os.getpid()) == "base"  # the main thread entered it
        assert cluster.host_of_pid(os.getpid()) is None and pid_netns_inode(os.getpid()) is not None  # and left
        cluster.cut(1)
        assert not _reaches(cluster, robot.address)
        assert _reaches(cluster, cluster.robots[0].address)  # the other host is untouched
        cluster.restore(1)
        # the port comes back up asynchronously: reachable again within a few seconds
        assert any(_reaches(cluster, robot.address) for _ in range(5))
        assert (tmp_path / STATE_FILE).exists()
    assert not any(os.path.exists(f"/run/netns/{n}") for n in netns)
    assert not (tmp_path / STATE_FILE).exists()


@needs_root
def test_a_failed_start_removes_what_it_made(tmp_path: Path) -> None:
    cluster = HostCluster(1, str(tmp_path))
    os.system(f"ip netns add {cluster.robots[0].netns}")  # the robot's namespace name is taken
    try:
        with pytest.raises(HostError, match="already exists"):
            cluster.up()
        assert not os.path.exists(f"/run/netns/{cluster.base.netns}")  # the base it made is gone
    finally:
        os.system(f"ip netns delete {cluster.robots[0].netns}")
