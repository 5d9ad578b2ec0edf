"""Process bookkeeping the benchmarks share: a free port for a private ROS master, the processes
a roslaunch started (from /proc), and the CPU seconds they used."""
from __future__ import annotations

import os
from typing import Dict, List, Optional, Sequence

from nimblenav.machine import cpu_model_and_flags
from nimblenav.net import free_port

HZ = os.sysconf("SC_CLK_TCK")

__all__ = ["HZ", "cpu_description", "cpu_seconds", "descendants", "free_port", "proc_stat"]


def proc_stat(pid: int) -> Optional[List[str]]:
    """The fields of ``/proc/<pid>/stat`` after the command name, or None if the process is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def descendants(root: int) -> Dict[int, str]:
    """Every live process below ``root``: pid -> start time (to tell a reused pid apart)."""
    children: Dict[int, List[int]] = {}
    starts: Dict[int, str] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            fields = proc_stat(int(entry))
            if fields and len(fields) > 19:
                children.setdefault(int(fields[1]), []).append(int(entry))
                starts[int(entry)] = fields[19]
    out: Dict[int, str] = {}
    todo = [root]
    while todo:
        for c in children.get(todo.pop(), []):
            out[c] = starts[c]
            todo.append(c)
    return out


def cpu_seconds(pids: Sequence[int], needle: str) -> float:
    """User + system CPU seconds of the processes among ``pids`` whose command line contains ``needle``."""
    total = 0.0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if needle not in f.read().decode(errors="replace"):
                    continue
        except OSError:
            continue
        fields = proc_stat(pid)
        if fields and len(fields) > 12:
            total += (int(fields[11]) + int(fields[12])) / HZ
    return total


def cpu_description() -> str:
    """One line: the CPU model, core count and which SIMD / matrix extensions it has (from /proc/cpuinfo)."""
    model, flags = cpu_model_and_flags()
    wanted = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512_vnni", "avx512_bf16", "amx_tile",
              "amx_bf16", "amx_int8")
    have = [w for w in wanted if w in flags]
    lacks = [w for w in wanted if w not in flags]
    return (f"cpu: {model or 'unknown'}, {os.cpu_count()} cores; flags {' '.join(have) or 'none'}"
            f"{'; lacks ' + ' '.join(lacks) if lacks else ''}")
