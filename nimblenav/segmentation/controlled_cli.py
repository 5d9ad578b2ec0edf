"""CLI: run the controlled pipeline on an image (or a generated arena) and write every stage as PNGs.

Files written into ``--out`` (named like the paper's figures):
``01_input.png``, ``02_dilation_gaussian.png``, ``03_abs_difference.png``, ``04_first_step.png``,
``05_histogram.png`` (the first-step output's histogram with Otsu's threshold, matplotlib Agg),
``06_otsu.png``, ``07_contour_roi.png`` (the Otsu image cut to the ROI, contour drawn on the input),
``08_binary_map.png`` (the final map: white = free), plus ``summary.json``.

Example::

    scripts/segment_controlled --scene-seed 0 --out /tmp/figures
    scripts/segment_controlled frame.png --out /tmp/figures --map-rule paper --sigma-rule paper
"""
from __future__ import annotations

import argparse
import io
import json
import sys
from typing import List, Optional

import cv2
import numpy as np

from nimblenav.io_utils import atomic_write_bytes, atomic_write_text
from nimblenav.segmentation.controlled import (
    MAP_RULES,
    ROI_MODES,
    SIGMA_RULES,
    ControlledParams,
    ControlledResult,
    describe,
    run_pipeline,
)


def _png(path: str, image: np.ndarray) -> None:
    """Encode ``image`` as PNG and write it atomically."""
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError(f"could not encode {path}")
    atomic_write_bytes(path, buf.tobytes())


def histogram_png(gray: np.ndarray, threshold: Optional[float]) -> bytes:
    """PNG bytes of the histogram of ``gray`` (log counts) with Otsu's threshold marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.2), dpi=100)
    counts = np.bincount(gray.ravel(), minlength=256)
    ax.bar(np.arange(256), counts, width=1.0, color="0.3")
    ax.set_yscale("log")
    if threshold is not None:
        ax.axvline(threshold, color="r", label=f"Otsu threshold {threshold:.0f}")
        ax.legend()
    ax.set_xlabel("grey level of the first-step output")
    ax.set_ylabel("pixels")
    ax.set_xlim(0, 255)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def write_figures(result: ControlledResult, out_dir: str) -> List[str]:
    """Write the stage PNGs and summary.json of a faithful ``result`` into ``out_dir``; return paths."""
    if result.fast:
        raise ValueError("figures need the faithful stages: run without fast=True")
    if result.otsu_input is None or result.otsu is None:
        raise ValueError("figures need the faithful stages: this result has no Otsu stage")
    paths = []

    def put(name: str, image: np.ndarray) -> None:
        path = f"{out_dir}/{name}"
        _png(path, image)
        paths.append(path)

    put("01_input.png", result.image)
    put("02_dilation_gaussian.png", result.background)
    # The raw difference is dark; stretch it for viewing (the figure only, not the pipeline).
    put("03_abs_difference.png", cv2.normalize(result.difference, None, 0, 255, cv2.NORM_MINMAX))
    put("04_first_step.png", cv2.normalize(result.first_step, None, 0, 255, cv2.NORM_MINMAX))
    hist = f"{out_dir}/05_histogram.png"
    atomic_write_bytes(hist, histogram_png(result.otsu_input, result.otsu_threshold))
    paths.append(hist)
    put("06_otsu.png", result.otsu)
    roi_fig = cv2.cvtColor(np.where(result.otsu_roi, result.otsu, 0).astype(np.uint8), cv2.COLOR_GRAY2BGR)
    contours, _ = cv2.findContours(result.roi.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    overlay = result.image.copy()
    cv2.drawContours(overlay, contours, -1, (0, 0, 255), 3)
    put("07_contour_roi.png", np.hstack([overlay, roi_fig]))
    put("08_binary_map.png", result.free.astype(np.uint8) * 255)
    summary = f"{out_dir}/summary.json"
    atomic_write_text(summary, json.dumps(describe(result), indent=2) + "\n")
    paths.append(summary)
    return paths


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of ``scripts/segment_controlled``; returns the exit status."""
    parser = argparse.ArgumentParser(description="The paper's controlled pipeline, stage by stage, as PNGs.")
    parser.add_argument("image", nargs="?", help="input image (default: a generated arena scene)")
    parser.add_argument("--scene-seed", type=int, default=0, help="seed of the generated scene")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument("--sigma-rule", choices=SIGMA_RULES, default="opencv")
    parser.add_argument("--map-rule", choices=MAP_RULES, default="refined")
    parser.add_argument("--roi", choices=ROI_MODES, default="largest")
    parser.add_argument("--roi-point", type=int, nargs=2, metavar=("X", "Y"))
    parser.add_argument("--relative-threshold", type=float, default=0.4)
    args = parser.parse_args(argv)
    try:
        params = ControlledParams(sigma_rule=args.sigma_rule, map_rule=args.map_rule, roi_mode=args.roi,
                                  roi_point=tuple(args.roi_point) if args.roi_point else None,
                                  relative_threshold=args.relative_threshold)
        if args.image:
            source = args.image
        else:
            from nimblenav.scenes.arena import make_arena_scene

            source = make_arena_scene(seed=args.scene_seed).image
        result = run_pipeline(source, params)
        paths = write_figures(result, args.out)
    except (OSError, ValueError, TypeError) as exc:
        print(f"segment_controlled: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(describe(result)))
    for path in paths:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
