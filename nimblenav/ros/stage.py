"""``stage``: stage_ros's ``stageros``, held to real time even with no display.

``stageros -g`` (no window) runs Stage's headless loop, which does not pace the world: here it
raced about 170x ahead of real time and move_base drowned in missed control cycles and tf
extrapolation errors. Stage paces the world (``speedup 1``, one ``interval_sim`` step per
``interval_sim`` of wall time) only in its GUI, so without a display for a person this node
starts a private Xvfb and runs stageros's GUI there (unmodified Stage, its own pacing).

    rosrun nimblenav stage [-g] [-u] world.world     # stageros's own arguments
      -g          no window for a person: the GUI runs on a private Xvfb, paced (the default
                  of launch/include/simulator.launch)
      --unpaced   with -g: stageros's own headless loop, as fast as the CPU allows (sim time
                  only; nothing driven by wall time keeps up)

Without -g, stageros opens its window on ``$DISPLAY`` (on a private Xvfb if none is set).
Every other argument, roslaunch's ``__name:=``/``__log:=`` and remappings included, goes to
stageros unchanged.
"""
from __future__ import annotations

import os
import sys
from typing import List, Optional, Sequence, Tuple

from nimblenav.sim.virtual_display import VirtualDisplay, VirtualDisplayError, run_forwarding_signals

INSTALL_HINT = ("stage_ros's stageros is not installed: on Debian 12 run ./setup.sh --upstream "
                "(builds Stage and stage_ros), on Ubuntu 20.04 + Noetic apt-get install ros-noetic-stage-ros")


def find_stageros() -> Optional[str]:
    """Path of stage_ros's ``stageros`` executable, or None."""
    import roslib.packages

    try:
        found = roslib.packages.find_node("stage_ros", "stageros")
    except roslib.packages.ROSPkgException:
        return None
    return found[0] if found else None


def stageros_command(stageros: str, argv: Sequence[str]) -> Tuple[List[str], bool]:
    """(stageros command line, whether it needs a virtual display) for this node's ``argv``."""
    args = list(argv)
    headless = "-g" in args
    unpaced = "--unpaced" in args
    args = [a for a in args if a != "--unpaced"]
    if headless and not unpaced:
        args = [a for a in args if a != "-g"]  # the GUI, on a screen nobody sees
        return [stageros, *args], True
    return [stageros, *args], not headless and not os.environ.get("DISPLAY")


def main(argv: Optional[Sequence[str]] = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    stageros = find_stageros()
    if stageros is None:
        print(f"[stage] ERROR: {INSTALL_HINT}", file=sys.stderr)
        return 1
    cmd, virtual = stageros_command(stageros, argv)
    if not virtual:
        return run_forwarding_signals(cmd)
    try:
        with VirtualDisplay() as env:
            print(f"[stage] stageros paced to real time by its GUI on a private Xvfb ({env['DISPLAY']})",
                  file=sys.stderr)
            return run_forwarding_signals(cmd, env)
    except VirtualDisplayError as err:
        print(f"[stage] ERROR: {err}", file=sys.stderr)
        return 1
