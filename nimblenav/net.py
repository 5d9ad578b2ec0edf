"""A free local port, asked of the OS: the one helper for every private ROS master and loopback link."""
from __future__ import annotations

import socket


def free_port(kind: int = socket.SOCK_STREAM, host: str = "127.0.0.1") -> int:
    """A port nothing is bound to right now on ``host`` (TCP, or UDP with ``socket.SOCK_DGRAM``).

    Why: a ``roscore`` already running (on 11311, or rostest's) must not see a private stack's
    nodes, nor a test's link another's. The small window before the user binds it is covered by
    callers retrying a failed start.
    """
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])
