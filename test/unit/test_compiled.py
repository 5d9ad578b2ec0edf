"""nimblenav.compiled: the numba switch, its cache folder and the warm-up registry."""
from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

from nimblenav import compiled


def _run(code: str, **env: str) -> str:
    """Run ``code`` in a fresh interpreter (the switch is decided once per process)."""
    full_env = dict(os.environ)
    for key in ("NIMBLENAV_NUMBA", "NUMBA_CACHE_DIR", "ROS_HOME"):
        full_env.pop(key, None)
    full_env.update(env)
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], env=full_env, check=True,
                         capture_output=True, text=True)
    return out.stdout.strip()


def test_cache_dir_prefers_numba_cache_dir_then_ros_home(monkeypatch: pytest.MonkeyPatch, tmp_path) -> None:
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "explicit"))
    assert compiled.cache_dir() == str(tmp_path / "explicit")
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("ROS_HOME", str(tmp_path / "ros"))
    assert compiled.cache_dir() == os.path.join(str(tmp_path / "ros"), "numba_cache")
    monkeypatch.delenv("ROS_HOME")
    assert compiled.cache_dir() == os.path.join(os.path.expanduser("~"), ".ros", "numba_cache")


def test_turned_off_returns_the_python_function_and_warm_up_is_free() -> None:
    out = _run("""
        from nimblenav import compiled
        def f(x):
            return x + 1
        calls = []
        compiled.register_warm_up("f", lambda: calls.append(1))
        print(compiled.enabled(), compiled.jit(f) is f, compiled.warm_up(), calls, compiled.describe())
    """, NIMBLENAV_NUMBA="0")
    assert out.startswith("False True 0.0 []"), out
    assert "NIMBLENAV_NUMBA=0" in out


def test_compiled_kernel_caches_under_ros_home(tmp_path) -> None:
    pytest.importorskip("numba")
    module = tmp_path / "kernel_mod.py"
    module.write_text(textwrap.dedent("""
        from nimblenav.compiled import jit, register_warm_up
        @jit
        def total(a):
            s = 0.0
            for v in a:
                s += v
            return s
        import numpy as np
        register_warm_up("total", lambda: total(np.ones(3)))
    """))
    ros_home = tmp_path / "ros_home"
    code = f"""
        import sys; sys.path.insert(0, {str(tmp_path)!r})
        from nimblenav import compiled
        import kernel_mod
        print(compiled.enabled(), compiled.warm_up() > 0.0, type(kernel_mod.total).__name__)
    """
    out = _run(code, ROS_HOME=str(ros_home))
    assert out == "True True CPUDispatcher", out
    cached = [name for _, _, files in os.walk(ros_home / "numba_cache") for name in files]
    assert any(name.endswith(".nbi") for name in cached), cached  # numba's cache index was written


def test_main_compiles_every_kernel_module() -> None:
    pytest.importorskip("numba")
    out = _run("from nimblenav.compiled import main; main()")
    assert "kernels compiled or loaded" in out, out
    for name in ("planner.dijkstra", "footprint.outline_cost", "rollout_cost.rollout_terms"):
        assert name in out, out


def test_main_without_numba_says_so() -> None:
    out = subprocess.run([sys.executable, "-m", "nimblenav.compiled"], capture_output=True, text=True, check=True,
                         env=dict(os.environ, NIMBLENAV_NUMBA="0")).stdout
    assert "numpy path" in out and "compiled or loaded" not in out, out
