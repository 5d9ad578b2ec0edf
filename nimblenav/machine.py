"""Facts about this machine that several modules key caches or reports on: ROS_HOME and the CPU."""
from __future__ import annotations

import os
import platform
from typing import FrozenSet, Tuple


def ros_home() -> str:
    """``$ROS_HOME``, or ``~/.ros`` as ROS 1 defaults it: where per-machine caches live."""
    return os.environ.get("ROS_HOME") or os.path.join(os.path.expanduser("~"), ".ros")


def cpu_model_and_flags() -> Tuple[str, FrozenSet[str]]:
    """The CPU's model name and feature flags (``avx2``, ``avx512_bf16``, ...) from ``/proc/cpuinfo``."""
    model = ""
    flags: FrozenSet[str] = frozenset()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and not model:
                    model = value.strip()
                elif key.strip() == "flags" and not flags:
                    flags = frozenset(value.split())
                if model and flags:
                    break
    except OSError:
        pass
    return model or platform.processor(), flags
