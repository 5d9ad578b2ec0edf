"""Shared demo fixtures: one prepared run (a generated scene, its map and plan), small plans and maps."""
from __future__ import annotations

from typing import Any, Callable, Dict, List

import numpy as np
import pytest

from nimblenav.demo.options import parse_options
from nimblenav.demo.plan import RobotPlan
from nimblenav.demo.prepare import prepare
from nimblenav.fleet import Robot
from nimblenav.fleet.robot import Pose2D
from nimblenav.mapping.map_files import FREE, OccupancyMap
from nimblenav.mission.summary import MissionSummary


@pytest.fixture(scope="session")
def built(tmp_path_factory) -> Dict[str, Any]:
    """One generated scene through prepare() (shared: it takes a second)."""
    out = str(tmp_path_factory.mktemp("demo"))
    opts = parse_options(["--out", out, "--robots", "2", "--goals-per-robot", "2"])
    prepared, opts = prepare(opts, lambda n, text: None)
    return {"opts": opts, "image": prepared.image, "info": prepared.image_info, "generated": prepared.generated,
            "occ": prepared.occ, "plans": list(prepared.plans), "out": out, "prepared": prepared}


@pytest.fixture
def demo_plans() -> List[RobotPlan]:
    return [RobotPlan(Robot("turtle_0", Pose2D(0.5, 0.5, 0.0)), (Pose2D(2.0, 0.5, 0.0), Pose2D(2.0, 1.5, 1.57))),
            RobotPlan(Robot("turtle_1", Pose2D(0.5, 1.5, 3.14)), (Pose2D(1.0, 1.0, -1.57),))]


@pytest.fixture
def room() -> OccupancyMap:
    data = np.full((40, 60), 100, np.int8)
    data[2:-2, 2:-2] = FREE
    return OccupancyMap(data, 0.05, (0.0, 0.0, 0.0))


@pytest.fixture
def mission_summary() -> Callable[..., MissionSummary]:
    """A dispatcher summary with one goal per entry of ``results`` ({goal id: result}), read back
    from its JSON form as the demo reads the dispatcher's file."""
    def make(results: Dict[str, str], **extra: Any) -> MissionSummary:
        goals = [{"goal": g, "agent": g.split("_g")[0], "result": r, "attempts": 1 if r == "SUCCEEDED" else 2,
                  "x": 1.0, "y": 2.0, "text": "" if r == "SUCCEEDED" else "Failed to find a valid plan."}
                 for g, r in results.items()]
        ok = sum(1 for r in results.values() if r == "SUCCEEDED")
        summary = {"mission": "demo", "succeeded": ok == len(results), "goals_total": len(results),
                   "goals_succeeded": ok, "wall_s": 12.5, "dropped_agents": [], "stopped_reason": None,
                   "agents": {}, "goals": goals}
        summary.update(extra)
        return MissionSummary.from_dict(summary)
    return make
