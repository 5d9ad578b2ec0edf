"""The private Xvfb display and the child runner nimblenav's ``stage`` node relies on."""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys

import pytest

from nimblenav.sim.virtual_display import VirtualDisplay, VirtualDisplayError, run_forwarding_signals


@pytest.mark.skipif(shutil.which("Xvfb") is None, reason="Xvfb not installed (./setup.sh installs it)")
def test_display_comes_up_and_goes_away() -> None:
    vd = VirtualDisplay()
    with vd as env:
        number = env["DISPLAY"].lstrip(":")
        assert number.isdigit() and env["LIBGL_ALWAYS_SOFTWARE"] == "1"
        assert os.path.exists(f"/tmp/.X11-unix/X{number}")  # the server's socket is there
        out = subprocess.run([sys.executable, "-c", "import os; print(os.environ['DISPLAY'])"],
                             env=env, capture_output=True, text=True, check=True).stdout
        assert out.strip() == env["DISPLAY"]
        # two displays at once get different numbers (no race for a fixed one)
        with VirtualDisplay() as env2:
            assert env2["DISPLAY"] != env["DISPLAY"]
    assert vd.proc is not None and vd.proc.poll() is not None  # Xvfb stopped with the block


def test_missing_xvfb_is_a_clear_error() -> None:
    with pytest.raises(VirtualDisplayError, match="install the xvfb package"):
        VirtualDisplay(xvfb="no-such-xvfb-here").start()


def test_child_exit_codes() -> None:
    assert run_forwarding_signals([sys.executable, "-c", "raise SystemExit(3)"]) == 3
    killed = [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGTERM)"]
    assert run_forwarding_signals(killed) == 128 + signal.SIGTERM
