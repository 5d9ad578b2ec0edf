"""Fault tests' figures, gathered: each test reports one ``fault <name>: ...`` line.

Why a file: rostest and pytest capture what tests print, so the figures would stay in logs no
one reads; ``run-tests.sh`` sets ``NIMBLENAV_FAULT_LOG`` and prints the lines at the end.
"""
from __future__ import annotations

import os

__all__ = ["report_fault"]


def report_fault(line: str) -> None:
    """Print ``line`` and append it to ``$NIMBLENAV_FAULT_LOG`` when that is set."""
    line = line.strip()
    print(line, flush=True)
    path = os.environ.get("NIMBLENAV_FAULT_LOG")
    if path:
        # one short append per line: O_APPEND keeps lines from concurrent tests whole
        with open(path, "a", encoding="utf-8") as handle:
            handle.write(line + "\n")
