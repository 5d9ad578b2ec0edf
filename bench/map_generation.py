"""Benchmark: one 1280x768 overhead frame to map_server files, the whole map generator.

A generated arena scene (``nimblenav.scenes.arena``) goes through
:func:`nimblenav.mapping.generator.generate_map` with the controlled pipeline (faithful and
``--fast``), the automatic robot scale and the default 0.05 m / 384x384 canvas, writing
``arena.pgm`` + ``arena.yaml`` into a temporary folder each run. Prints the median of ``--runs``
for each stage (scale source = robot detection, segment, scale = resample + place, write) and
the free-space IoU of the map against the map made from the scene's ground truth. The last line
is the summary for the default (faithful) pipeline:
``map_generation: ms=... fast_ms=... segment_ms=... scale_ms=... write_ms=... iou=...``.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from typing import Dict, List

import numpy as np

from nimblenav.mapping.generator import GeneratorConfig, generate_map
from nimblenav.mapping.scale import FREE
from nimblenav.scenes.arena import make_arena_scene


def run(image: np.ndarray, config: GeneratorConfig, stem: str, runs: int) -> Dict[str, float]:
    """Median per-stage milliseconds over ``runs`` runs (after one warm-up run)."""
    generate_map(image, config, stem)
    samples: Dict[str, List[float]] = {}
    for _ in range(runs):
        for key, value in generate_map(image, config, stem).timings_ms.items():
            samples.setdefault(key, []).append(value)
    return {key: statistics.median(values) for key, values in samples.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    scene = make_arena_scene(1280, 768, seed=args.seed)
    with tempfile.TemporaryDirectory() as folder:
        stem = os.path.join(folder, "arena")
        rows = {}
        for label, fast in (("faithful", False), ("fast", True)):
            config = GeneratorConfig(method="controlled", scale="auto", fast=fast)
            rows[label] = run(scene.image, config, stem, args.runs)
            t = rows[label]
            print(f"{label:8s} total {t['total']:7.2f} ms  robot detection {t['scale_source']:6.2f}  "
                  f"segment {t['segment']:7.2f}  scale {t['scale']:6.2f}  write {t['write']:5.2f} ms")
        got = generate_map(scene.image, GeneratorConfig()).scaled.grid
    truth = generate_map(scene.image, GeneratorConfig(), segmenter=lambda image: scene.free).scaled.grid
    iou = np.count_nonzero((got == FREE) & (truth == FREE)) / max(np.count_nonzero((got == FREE) | (truth == FREE)), 1)
    t = rows["faithful"]
    print(f"free-space IoU of the map vs the ground-truth map: {iou:.4f}")
    print(f"map_generation: ms={t['total']:.2f} fast_ms={rows['fast']['total']:.2f} "
          f"segment_ms={t['segment']:.2f} scale_ms={t['scale_source'] + t['scale']:.2f} "
          f"write_ms={t['write']:.2f} iou={iou:.4f}")


if __name__ == "__main__":
    main()
