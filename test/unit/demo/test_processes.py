"""The demo's processes: a free port for its own master."""
from __future__ import annotations

import socket

from nimblenav.demo.processes import free_port


def test_free_port_can_be_bound():
    port = free_port()
    assert 1024 < port < 65536
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", port))
