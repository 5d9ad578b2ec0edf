"""Which navigation stack and simulator a fleet runs: the real ROS nodes or NimbleNav's stand-ins.

``nav:=auto`` resolves to ``ros`` when Noetic's move_base, map_server and fake_localization are
all found by rospkg, else to ``lite`` (NimbleNav's stand-ins). ROS-free apart from an optional
rospkg lookup, which tests replace with a ``finder``.
"""
from __future__ import annotations

import shutil
from typing import Callable, Optional

from nimblenav.fleet.robot import FleetError

NAV_STACKS = ("ros", "lite")
SIMULATORS = ("lite", "stage", "none")
#: Packages nav:=ros needs (pkg names of the real nodes the launch files start).
REAL_NAV_PACKAGES = ("move_base", "map_server", "fake_localization")


def rospkg_finder(pkg: str) -> bool:
    """Whether rospkg finds ROS package ``pkg`` (False without rospkg)."""
    try:
        import rospkg  # optional: only needed to resolve nav:=auto
    except ImportError:
        return False
    try:
        rospkg.RosPack().get_path(pkg)
    except rospkg.ResourceNotFound:
        return False
    return True


def xacro_command(finder: Optional[Callable[[str], bool]] = None) -> str:
    """How robot.launch should call xacro: the one on PATH (PyPI xacro in the venv), else Noetic's
    ROS package (its script lives in lib/xacro, not on PATH), else plain ``xacro``."""
    if shutil.which("xacro"):
        return "xacro"
    if (finder or rospkg_finder)("xacro"):
        return "$(find xacro)/xacro"
    return "xacro"


#: What to do where the real stack is missing (Debian 12 builds it; Noetic installs it by apt).
UPSTREAM_HINT = ("run ./setup.sh --upstream (Debian 12: builds the upstream sources) or, on Ubuntu "
                 "20.04 + Noetic, apt-get install {apt}; then source env.sh")


def resolve_nav(nav: str, finder: Optional[Callable[[str], bool]] = None, check: bool = True) -> str:
    """``auto`` -> ``ros`` if every real navigation package is installed, else ``lite``.

    An explicit ``ros`` whose packages are missing is an error naming how to get them (with
    ``check=False``, e.g. to write a launch file for another computer, it is taken as asked).
    """
    if nav not in NAV_STACKS + ("auto",):
        raise FleetError(f"nav must be one of ros, lite, auto; got {nav!r}")
    if nav == "lite" or (nav == "ros" and not check):
        return nav
    find = finder or rospkg_finder
    missing = [p for p in REAL_NAV_PACKAGES if not find(p)]
    if nav == "auto":
        return "lite" if missing else "ros"
    if missing:
        apt = " ".join("ros-noetic-" + p.replace("_", "-") for p in missing)
        raise FleetError(f"nav:=ros needs {', '.join(missing)}, not found: " + UPSTREAM_HINT.format(apt=apt))
    return nav


def check_simulator(sim: str, finder: Optional[Callable[[str], bool]] = None, check: bool = True) -> None:
    """``sim:=stage`` needs stage_ros: an error naming how to get it where it is missing
    (not looked for with ``check=False``, as in :func:`resolve_nav`)."""
    if sim not in SIMULATORS:
        raise FleetError(f"sim must be one of {', '.join(SIMULATORS)}; got {sim!r}")
    if check and sim == "stage" and not (finder or rospkg_finder)("stage_ros"):
        raise FleetError("sim:=stage needs stage_ros, not found: "
                         + UPSTREAM_HINT.format(apt="ros-noetic-stage-ros"))
