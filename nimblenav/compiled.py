"""numba where it is installed, the numpy path where it is not: the one switch for compiled kernels.

NimbleNav's hot loops (the planner's Dijkstra, the controller's rollouts, the costmap's
raytracing and inflation) are written twice: a kernel in plain Python loops, compiled with
:func:`jit`, and a numpy (or scipy / scikit-image / OpenCV) path that gives the same results. A
module asks :func:`enabled` which one to run; the tests run both and compare.

* ``NIMBLENAV_NUMBA=0`` turns the kernels off (the numpy path everywhere), e.g. to compare.
* Compiled code is cached per machine in ``NUMBA_CACHE_DIR``, by default
  ``$ROS_HOME/numba_cache`` (``~/.ros/numba_cache``), so an install that is read-only (a
  catkin ``install/`` space, a Debian package) still caches, and a node's second start does not
  compile again. :func:`warm_up` compiles what a node will call before the node says it is ready.

Without numba (or with it turned off) :func:`jit` returns the Python function unchanged, which is
correct but slow: callers take the numpy path then, and this module says so once in the log.
"""
from __future__ import annotations

import logging
import os
import threading
import time
from typing import Any, Callable, List, Optional, Sequence, Tuple, TypeVar

from nimblenav.machine import ros_home

F = TypeVar("F", bound=Callable[..., Any])
#: A scalar a kernel reads out of an array: numba types it as the array's scalar, numpy's stubs as an
#: array, so kernels' helpers take it as this (their float32 / float64 / int64 stays what it was).
Scalar = Any

_log = logging.getLogger(__name__)
_lock = threading.Lock()
_numba: Any = None
_state: Optional[Tuple[bool, str]] = None  # (enabled, why): decided once per process
_warmers: List[Tuple[str, Callable[[], None]]] = []
#: The modules that hold kernels (each registers its warm-up when imported): what ``main`` compiles.
KERNEL_MODULES = ("nimblenav.nav.footprint", "nimblenav.nav.dijkstra", "nimblenav.nav.distance_field",
                  "nimblenav.sim.lidar",
                  "nimblenav.nav.costmap",
                  "nimblenav.nav.rollout_cost", "nimblenav.nav.planner", "nimblenav.nav.controller")


def cache_dir() -> str:
    """Where compiled kernels are cached: ``NUMBA_CACHE_DIR``, else ``$ROS_HOME/numba_cache``."""
    explicit = os.environ.get("NUMBA_CACHE_DIR")
    if explicit:
        return explicit
    return os.path.join(ros_home(), "numba_cache")


def _decide() -> Tuple[bool, str]:
    global _numba, _state
    with _lock:
        if _state is not None:
            return _state
        flag = os.environ.get("NIMBLENAV_NUMBA", "1").strip().lower()
        if flag in ("0", "false", "no", "off"):
            _state = (False, "turned off by NIMBLENAV_NUMBA=0: the numpy path is used")
            return _state
        os.environ.setdefault("NUMBA_CACHE_DIR", cache_dir())  # read by numba at import
        try:
            import numba
        except ImportError as exc:  # pragma: no cover - depends on the install
            _state = (False, f"numba is not installed ({exc}): the numpy path is used, "
                             "slower (./setup.sh installs numba)")
            return _state
        _numba = numba
        _state = (True, f"numba {numba.__version__}, cache {os.environ['NUMBA_CACHE_DIR']}")
        return _state


_said = False


def enabled() -> bool:
    """Whether the compiled kernels run (numba importable and not turned off)."""
    global _said
    on, why = _decide()
    if not _said:
        _said = True
        (_log.info if on else _log.warning)("compiled kernels: %s", why)
    return on


def describe() -> str:
    """One line for logs and benchmarks: which path runs, and why."""
    on, why = _decide()
    return ("compiled (" if on else "numpy path (") + why + ")"


def jit(func: F) -> F:
    """``numba.njit(cache=True, nogil=True)`` when :func:`enabled`, else ``func`` itself.

    ``nogil`` lets rospy's other threads (callbacks, tf) run while a kernel computes. The
    decorated function must be numba-compilable; the numpy path is a separate function.
    """
    if not enabled():
        return func
    return _numba.njit(cache=True, nogil=True)(func)


def register_warm_up(name: str, call: Callable[[], None]) -> None:
    """Record a tiny call that compiles (or loads from the cache) one kernel, for :func:`warm_up`."""
    _warmers.append((name, call))


def warm_up() -> float:
    """Compile or load every registered kernel now; returns the seconds it took (0 without numba).

    Nodes call it before they report ready, so the first goal does not pay for compilation.
    """
    if not enabled():
        return 0.0
    t0 = time.monotonic()
    for name, call in list(_warmers):
        t = time.monotonic()
        call()
        _log.debug("compiled kernel %s ready in %.2f s", name, time.monotonic() - t)
    return time.monotonic() - t0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """``python -m nimblenav.compiled``: compile every kernel into the machine's cache (setup.sh runs it).

    A cold compile takes tens of seconds; done once here, every node loads the kernels from the
    cache in about a second instead of compiling them itself at start-up.
    """
    import importlib

    del argv
    print(f"[nimblenav] kernels: {describe()}", flush=True)
    if not enabled():
        return 0
    for name in KERNEL_MODULES:
        importlib.import_module(name)
    seconds = warm_up()
    print(f"[nimblenav] {len(_warmers)} kernels compiled or loaded in {seconds:.1f} s: "
          + ", ".join(name for name, _ in _warmers), flush=True)
    return 0


if __name__ == "__main__":
    # run as the imported module: the kernel modules register with nimblenav.compiled, not __main__
    from nimblenav.compiled import main as _main

    raise SystemExit(_main())
