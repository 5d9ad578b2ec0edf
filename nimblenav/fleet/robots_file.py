"""The robots file (``config/robots/*.yaml``), and the simulator's ``~robots`` parameter, parsed once.

Format::

    robots:
      - name: turtle_0
        pose: [1.0, 1.0, 0.0]          # x, y (m) and yaw (rad) in the map frame
      - name: turtle_1
        x: 2.0                         # or x, y, yaw keys (the simulator's ~robots form)
        y: 1.0
        yaw: 1.57
        machine:                       # optional: run this robot's nodes on its own computer
          address: 192.168.1.21
          user: ubuntu
          env_loader: /home/ubuntu/catkin_ws/src/nimblenav/launch/env_loader.sh

A bare list of robots is accepted too. Errors are :class:`FleetError` naming the source, the
robot and the field.
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence

import yaml

from nimblenav.fleet.robot import FleetError, Machine, Robot, check_name
from nimblenav.validators import as_float, as_int

MACHINE_FIELDS = ("address", "user", "env_loader", "ssh_port", "timeout")


def _machine_from(doc: Any, where: str) -> Optional[Machine]:
    if doc is None:
        return None
    if not isinstance(doc, dict):
        raise FleetError(f"{where}: 'machine' must be a mapping with address, user, env_loader")
    unknown = set(doc) - set(MACHINE_FIELDS)
    if unknown:
        raise FleetError(f"{where}: unknown machine field(s) {sorted(unknown)}; "
                         f"allowed: {', '.join(MACHINE_FIELDS)}")
    address = str(doc.get("address", "")).strip()
    if not address:
        raise FleetError(f"{where}: machine needs an 'address' (host name or IP of the robot)")
    return Machine(address=address, user=str(doc.get("user", "") or ""),
                   env_loader=str(doc.get("env_loader", "") or ""),
                   ssh_port=as_int(doc.get("ssh_port", 22), f"{where}: ssh_port", minimum=1, error=FleetError),
                   timeout=as_float(doc.get("timeout", 10.0), f"{where}: timeout", error=FleetError))


def _pose_from(entry: Dict[str, Any], where: str) -> List[float]:
    if "pose" in entry:
        pose = entry["pose"]
        if not isinstance(pose, (list, tuple)) or len(pose) not in (2, 3):
            raise FleetError(f"{where}: 'pose' must be [x, y] or [x, y, yaw] in metres/radians, got {pose!r}")
        values = list(pose) + [0.0] * (3 - len(pose))
    elif "x" in entry and "y" in entry:
        values = [entry["x"], entry["y"], entry.get("yaw", 0.0)]
    else:
        raise FleetError(f"{where}: give 'pose: [x, y, yaw]' (or x, y, yaw) in metres/radians")
    return [as_float(v, f"{where} {axis}", error=FleetError) for v, axis in zip(values, ("x", "y", "yaw"))]


def parse_robots(doc: Any, source: str = "robots") -> List[Robot]:
    """Validate a robots document (``{robots: [...]}`` or a bare list) into :class:`Robot`s."""
    if isinstance(doc, dict):
        if "robots" not in doc:
            raise FleetError(f"{source}: expected a top-level 'robots:' list")
        doc = doc["robots"]
    if not isinstance(doc, list) or not doc:
        raise FleetError(f"{source}: 'robots' must be a non-empty list of robots")
    robots: List[Robot] = []
    for i, entry in enumerate(doc):
        where = f"{source}: robot #{i}"
        if not isinstance(entry, dict):
            raise FleetError(f"{where} must be a mapping with name and pose")
        name = check_name(str(entry.get("name", f"turtle_{i}")).strip("/"), where)
        where = f"{where} ({name})"
        x, y, yaw = _pose_from(entry, where)
        robots.append(Robot.at(name, x, y, yaw, _machine_from(entry.get("machine"), where)))
    names = [r.name for r in robots]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise FleetError(f"{source}: robot names must be unique; repeated: {dupes}")
    return robots


def load_robots(path: str) -> List[Robot]:
    """Read a robots YAML file (see the module docstring for its format)."""
    try:
        with open(path, encoding="utf-8") as handle:
            doc = yaml.safe_load(handle)
    except OSError as exc:
        raise FleetError(f"cannot read robots file {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise FleetError(f"robots file {path} is not valid YAML: {exc}") from None
    return parse_robots(doc, path)


def robots_document(robots: Sequence[Robot]) -> Dict[str, Any]:
    """The robots file's document for ``robots`` (what :func:`parse_robots` reads back)."""
    out = []
    for r in robots:
        entry: Dict[str, Any] = {"name": r.name, "pose": [round(r.x, 3), round(r.y, 3), round(r.yaw, 3)]}
        if r.machine is not None:
            entry["machine"] = {"address": r.machine.address, "user": r.machine.user,
                                "env_loader": r.machine.env_loader, "ssh_port": r.machine.ssh_port,
                                "timeout": r.machine.timeout}
        out.append(entry)
    return {"robots": out}


def robots_param(robots: Sequence[Robot]) -> str:
    """The simulator's ``~robots`` parameter: one flow-style YAML line of {name, x, y, yaw}."""
    items = [{"name": r.name, "x": float(r.x), "y": float(r.y), "yaw": float(r.yaw)} for r in robots]
    return yaml.safe_dump(items, default_flow_style=True, width=10**6).strip()
