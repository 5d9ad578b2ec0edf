"""Benchmark: the paper's controlled pipeline, faithful vs fast, on one generated 1280x768x3 frame.

Runs both modes interleaved (so load on the shared CPUs hits both alike), median of ``--runs``
each, and prints milliseconds, frames per second, the speed-up, the fast map's pixel agreement
and IoU against the faithful map, both maps' IoU against the scene's ground truth, and the same
figures for the literal ``map_rule='paper'``. The last line is the summary for the default rule:
``controlled_pipeline: faithful_ms=... fast_ms=... speedup=... agreement=... iou=...``.
Targets (issue 3): speed-up >= 10, agreement >= 0.99, IoU >= 0.98. Paper: 69 ms on 4 cores.
"""
from __future__ import annotations

import argparse
import statistics
import time
from typing import Callable, List, Tuple

import cv2

from nimblenav.scenes.arena import make_arena_scene
from nimblenav.segmentation.controlled import ControlledParams, agreement, run_pipeline


def _interleaved(fns: List[Callable[[], object]], runs: int) -> List[float]:
    """Median wall time (ms) of each function, runs interleaved, after one warm-up call each."""
    for fn in fns:
        fn()
    times: List[List[float]] = [[] for _ in fns]
    for _ in range(runs):
        for i, fn in enumerate(fns):
            start = time.perf_counter()
            fn()
            times[i].append((time.perf_counter() - start) * 1e3)
    return [statistics.median(t) for t in times]


def compare(image, truth, params: ControlledParams, runs: int) -> Tuple[float, float, float, float, float, float]:
    """(faithful_ms, fast_ms, agreement, iou fast-vs-faithful, faithful gt IoU, fast gt IoU)."""
    faithful_ms, fast_ms = _interleaved([lambda: run_pipeline(image, params),
                                         lambda: run_pipeline(image, params, fast=True)], runs)
    slow = run_pipeline(image, params).free
    fast = run_pipeline(image, params, fast=True).free
    agree, iou = agreement(fast, slow)
    return faithful_ms, fast_ms, agree, iou, agreement(slow, truth)[1], agreement(fast, truth)[1]


def main() -> None:
    """Parse arguments, run the comparison, print the figures and the summary line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=15, help="timed runs per mode (>= 10)")
    parser.add_argument("--seed", type=int, default=0, help="scene seed")
    args = parser.parse_args()
    scene = make_arena_scene(1280, 768, seed=args.seed)
    print(f"frame 1280x768x3 seed={args.seed}; OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads")
    rows = {}
    for rule in ("paper", "refined"):
        params = ControlledParams(map_rule=rule)
        f_ms, q_ms, agree, iou, gt_f, gt_q = compare(scene.image, scene.free, params, max(10, args.runs))
        rows[rule] = (f_ms, q_ms, agree, iou)
        print(f"map_rule={rule:8s} faithful {f_ms:7.2f} ms ({1e3 / f_ms:6.1f} fps)  fast {q_ms:6.2f} ms "
              f"({1e3 / q_ms:6.1f} fps)  speedup {f_ms / q_ms:5.1f}x  agreement {agree:.4f}  "
              f"iou(fast, faithful) {iou:.4f}  gt iou faithful {gt_f:.4f} fast {gt_q:.4f}")
    f_ms, q_ms, agree, iou = rows["refined"]
    print(f"controlled_pipeline: faithful_ms={f_ms:.2f} fast_ms={q_ms:.2f} speedup={f_ms / q_ms:.1f} "
          f"agreement={agree:.4f} iou={iou:.4f}")


if __name__ == "__main__":
    main()
