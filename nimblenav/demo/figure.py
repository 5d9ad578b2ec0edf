"""The picture of a mission: the overhead image, the map made from it, and each robot's paths.

A person checks a navigation run faster by looking than by reading logs: this draws the planned
(dashed) and driven (solid) path of every robot on the map, with starts (circles) and goals
(stars), beside the UAV's picture and the generated map. matplotlib's Agg backend: no display.
"""
from __future__ import annotations

import io
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from nimblenav.io_utils import atomic_write_bytes
from nimblenav.mapping.map_files import OccupancyMap, grid_to_pgm_pixels

XY = Tuple[float, float]


@dataclass
class RobotTrace:
    """What one robot did: where it started, its goals, its plans and where it drove."""

    start: Optional[XY] = None
    goals: List[XY] = field(default_factory=list)
    planned: List[List[XY]] = field(default_factory=list)
    driven: List[XY] = field(default_factory=list)
    result: str = ""


def _extent(occ: OccupancyMap) -> Tuple[float, float, float, float]:
    x0, y0 = occ.origin[0], occ.origin[1]
    return (x0, x0 + occ.width * occ.resolution, y0, y0 + occ.height * occ.resolution)


def render_mission(path: str, occ: OccupancyMap, traces: Dict[str, RobotTrace],
                   overhead_bgr: Optional[np.ndarray] = None, title: str = "NimbleNav mission",
                   first_map: Optional[OccupancyMap] = None) -> str:
    """Write the mission figure as a PNG at ``path`` (atomically) and return the path.

    ``first_map``: the map before a new capture replaced it (``--uav``): shown in the map panel,
    while the paths are drawn on ``occ``, the map the robots ended with.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 3 if overhead_bgr is not None else 2
    fig, axes = plt.subplots(1, panels, figsize=(5.2 * panels, 5.4))
    axes = list(np.atleast_1d(axes))
    if overhead_bgr is not None:
        ax = axes.pop(0)
        ax.imshow(overhead_bgr[:, :, ::-1] if overhead_bgr.ndim == 3 else overhead_bgr, cmap="gray")
        ax.set_title("overhead image")
        ax.axis("off")
    pixels = grid_to_pgm_pixels(occ.data)  # top-down, map_saver's grey levels
    extent = _extent(occ)
    shown = first_map if first_map is not None else occ
    axes[0].imshow(grid_to_pgm_pixels(shown.data), cmap="gray", vmin=0, vmax=255, extent=_extent(shown))
    axes[0].set_title(("map from the first capture" if first_map is not None else "generated map")
                      + f" ({shown.width}x{shown.height} @ {shown.resolution:.2f} m)")
    axes[0].set_xlabel("x [m]")
    axes[0].set_ylabel("y [m]")
    ax = axes[1]
    ax.imshow(pixels, cmap="gray", vmin=0, vmax=255, extent=extent)
    colours = plt.get_cmap("tab10")
    for i, (name, trace) in enumerate(sorted(traces.items())):
        colour = colours(i % 10)
        for plan in trace.planned:
            if len(plan) > 1:
                xs, ys = zip(*plan)
                ax.plot(xs, ys, "--", color=colour, linewidth=1.0, alpha=0.8)
        if len(trace.driven) > 1:
            xs, ys = zip(*trace.driven)
            ax.plot(xs, ys, "-", color=colour, linewidth=2.0, label=f"{name} {trace.result}".strip())
        if trace.start is not None:
            ax.plot(*trace.start, "o", color=colour, markersize=8, markeredgecolor="k")
        for goal in trace.goals:
            ax.plot(*goal, "*", color=colour, markersize=14, markeredgecolor="k")
    ax.set_title("second capture's map: plans (dashed), driven (solid)" if first_map is not None
                 else "plans (dashed), driven paths (solid)")
    ax.set_xlabel("x [m]")
    if traces:
        ax.legend(loc="lower right", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    atomic_write_bytes(path, buffer.getvalue())
    return path


def path_length(points: Sequence[XY]) -> float:
    """Length in metres of a polyline."""
    if len(points) < 2:
        return 0.0
    arr = np.asarray(points, dtype=float)
    return float(np.sum(np.hypot(*np.diff(arr, axis=0).T)))
