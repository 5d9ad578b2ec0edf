"""Benchmark: robots localised from the picture against ground truth, over generated scenes and seeds.

Per seed, a 1280x768 arena scene (``nimblenav.scenes.arena``) with 2, 3 or 4 TurtleBot markers in
free maze cells at random headings, alternately with and without the nose dot (every marker with
its fleet colour), goes through :func:`nimblenav.mapping.robot_markers.localise_robots` with the
generator's pixel -> map transform (``map_scaling``, held equal to ``generate_map``'s by the unit
tests). Two scale sources:

* ``known``: the scene's exact m/px (``mpp:``, what a GSD from telemetry gives): the error is the
  detection's alone.
* ``auto``: the paper's scale from one robot's box (``scale: auto``), markers axis-aligned (the
  ROI detector needs one so): the error adds the box's ±1 px rounding of the scale, which grows
  with the distance from the map's centre.

Both rules run: ``nearest`` with rough poses drawn 0.25 m (std) off the truth in x and y and
0.3 rad off in yaw, ``colour`` with every rough pose at (0, 0). Errors are in the map frame:
position (m), heading (deg) where the nose shows it, and the axis (deg, modulo 180) where it
does not; matched = robots named correctly. The last line is
``marker_localization: key=value ...``.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path
from typing import Dict, List

import numpy as np

from nimblenav.fleet.robot import Robot, robot_rgb
from nimblenav.mapping.generator import GeneratorConfig
from nimblenav.mapping.robot_markers import (
    MarkerMatchError,
    image_pose_to_map,
    localise_robots,
    map_scaling,
)
from nimblenav.scenes.arena import RobotMarkerSpec, make_arena_scene

sys.path.insert(0, str(Path(__file__).resolve().parent))
from procs import cpu_description  # noqa: E402


def angle_error(a: float, b: float) -> float:
    return abs(math.atan2(math.sin(a - b), math.cos(a - b)))


def run(seeds: int, scale: str) -> Dict[str, List[float]]:
    """Errors and timings over ``seeds`` scenes for one scale source (``known`` or ``auto``)."""
    out: Dict[str, List[float]] = {"pos": [], "heading": [], "axis": [], "ms": [], "matched": [], "robots": []}
    for seed in range(seeds):
        count = 2 + seed % 3
        rng = np.random.default_rng(1000 + seed)
        specs = [RobotMarkerSpec(colour=robot_rgb(i), nose=(i + seed) % 2 == 0) for i in range(count)]
        if scale == "auto":
            # Axis-aligned at random right angles, in the free cells a first draw gives.
            cells = make_arena_scene(seed=seed, robots=count).robots
            specs = [RobotMarkerSpec((c.u, c.v, float(rng.integers(4)) * math.pi / 2), s.colour, s.nose)
                     for c, s in zip(cells, specs)]
        scene = make_arena_scene(seed=seed, robots=specs)
        config = GeneratorConfig(scale=f"mpp:{scene.metres_per_pixel!r}" if scale == "known" else "auto")
        # Truth in the map the known scale gives: the true metres, whatever the scale source guessed.
        true_scaled, _ = map_scaling(scene.image, GeneratorConfig(scale=f"mpp:{scene.metres_per_pixel!r}"))
        truth = [image_pose_to_map(true_scaled, r.u, r.v, r.heading) for r in scene.robots]
        for rule in ("nearest", "colour"):
            if rule == "nearest":
                robots = [Robot.at(f"turtle_{i}", x + rng.normal(0, 0.25), y + rng.normal(0, 0.25),
                                   yaw + rng.normal(0, 0.3)) for i, (x, y, yaw) in enumerate(truth)]
            else:
                robots = [Robot.at(f"turtle_{i}", 0.0, 0.0) for i in range(count)]
            start = time.perf_counter()
            try:
                scaled, estimate = map_scaling(scene.image, config)
                result = localise_robots(scene.image, robots, scaled, rule, max_distance=1.0, scale=estimate)
            except MarkerMatchError as exc:
                print(f"  seed {seed} {scale} {rule}: {exc}")
                out["matched"].append(0.0)
                out["robots"].append(count)
                continue
            out["ms"].append((time.perf_counter() - start) * 1000.0)
            out["robots"].append(count)
            out["matched"].append(float(count))
            for got, painted, (x, y, yaw) in zip(result.robots, scene.robots, truth):
                out["pos"].append(math.hypot(got.x - x, got.y - y))
                if painted.nose:
                    out["heading"].append(math.degrees(angle_error(got.yaw, yaw)))
                else:
                    axis = min(angle_error(got.yaw, yaw), angle_error(got.yaw, yaw + math.pi))
                    out["axis"].append(math.degrees(axis))
    return out


def summary(tag: str, r: Dict[str, List[float]]) -> Dict[str, float]:
    """Print one row and return its summary keys."""
    def stat(values: List[float], f) -> float:
        return float(f(values)) if values else float("nan")

    keys = {f"{tag}_pos_mean_mm": stat(r["pos"], statistics.mean) * 1000,
            f"{tag}_pos_max_mm": stat(r["pos"], max) * 1000,
            f"{tag}_heading_mean_deg": stat(r["heading"], statistics.mean),
            f"{tag}_heading_max_deg": stat(r["heading"], max),
            f"{tag}_axis_max_deg": stat(r["axis"], max),
            f"{tag}_matched": sum(r["matched"]) / max(sum(r["robots"]), 1),
            f"{tag}_ms": stat(r["ms"], statistics.median)}
    print(f"{tag:6s} robots {len(r['pos']):3d}  position mean {keys[tag + '_pos_mean_mm']:5.2f} max "
          f"{keys[tag + '_pos_max_mm']:5.2f} mm  heading (nose) mean {keys[tag + '_heading_mean_deg']:5.2f} max "
          f"{keys[tag + '_heading_max_deg']:5.2f} deg  axis (no nose) max {keys[tag + '_axis_max_deg']:5.2f} deg  "
          f"matched {keys[tag + '_matched']:.3f}  median {keys[tag + '_ms']:.1f} ms per frame")
    return keys


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=12, help="scenes per scale source (2-4 robots each)")
    args = parser.parse_args()
    print(cpu_description())
    keys: Dict[str, float] = {}
    for tag in ("known", "auto"):
        keys.update(summary(tag, run(args.seeds, tag)))
    print("marker_localization: " + " ".join(f"{k}={v:.3f}" for k, v in keys.items()))


if __name__ == "__main__":
    main()
