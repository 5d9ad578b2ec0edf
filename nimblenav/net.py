"""A free local port, asked of the OS (every private ROS master and loopback link), and XML-RPC
with a socket timeout (probes of a master or node that may be gone or behind a cut link)."""
from __future__ import annotations

import http.client
import socket
import xmlrpc.client
from typing import Any


def free_port(kind: int = socket.SOCK_STREAM, host: str = "127.0.0.1") -> int:
    """A port nothing is bound to right now on ``host`` (TCP, or UDP with ``socket.SOCK_DGRAM``).

    Why: a ``roscore`` already running (on 11311, or rostest's) must not see a private stack's
    nodes, nor a test's link another's. The small window before the user binds it is covered by
    callers retrying a failed start.
    """
    with socket.socket(socket.AF_INET, kind) as sock:
        sock.bind((host, 0))
        return int(sock.getsockname()[1])


class TimeoutTransport(xmlrpc.client.Transport):
    """XML-RPC over HTTP with a socket timeout: a master behind a cut network must not hang the caller."""

    def __init__(self, timeout_s: float) -> None:
        super().__init__()
        self.timeout_s = timeout_s

    def make_connection(self, host: Any) -> http.client.HTTPConnection:
        conn = super().make_connection(host)
        conn.timeout = self.timeout_s
        return conn


def xmlrpc_call(uri: str, method: str, *args: Any, timeout_s: float = 5.0) -> Any:
    """``method(*args)`` of the ROS XML-RPC API at ``uri`` (a master's or a node's): ``[code, msg, value]``.
    A master or node that is gone, or behind a cut link, raises OSError after ``timeout_s`` instead of hanging."""
    return getattr(xmlrpc.client.ServerProxy(uri, transport=TimeoutTransport(timeout_s)), method)(*args)
