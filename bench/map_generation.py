"""Benchmark: one 1280x768 overhead frame to map_server files, the whole map generator.

A generated arena scene (``nimblenav.scenes.arena``) goes through
:func:`nimblenav.mapping.generator.generate_map` with the controlled pipeline (faithful and
``--fast``), the automatic robot scale and the default 0.05 m / 384x384 canvas, writing
``arena.pgm`` + ``arena.yaml`` into a temporary folder each run. Prints the median of ``--runs``
for each stage (scale source = robot detection, segment, scale = resample + place, write) and
the free-space IoU of the map against the map made from the scene's ground truth. The last line
is the summary for the default (faithful) pipeline:
``map_generation: ms=... fast_ms=... segment_ms=... scale_ms=... write_ms=... iou=...``,
followed by the growth keys below.

Growth (issue 21, ``--sizes``, default 1 5 20 50 MP, 3:2 frames): per size, one generated arena
(the same 3 m arena, so more pixels per cell: the generator reduces the frame to ~10 px per
cell) through ``generate_map`` faithful and fast, with its IoU against the ground-truth map, and
one frame of uniform noise (``mpp`` scale of the same size's arena) through ``generate_map`` and
through the controlled segmentation *at full resolution* (no reduction: the content-bound
worst case, which took minutes before). Printed as ms and ms per MP; the summary adds
``arena_ms_per_mp_<N>``, ``noise_ms_per_mp_<N>`` (full-resolution faithful segmentation of
noise), ``iou_<N>`` for the smallest and largest size. Total run time: a few minutes on 2 cores.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from typing import Any, Dict, List, Tuple

import numpy as np
from procs import cpu_description  # bench/procs.py (the script's folder is on sys.path)

from nimblenav.mapping.generator import GeneratorConfig, generate_map
from nimblenav.mapping.scale import FREE
from nimblenav.scenes.arena import make_arena_scene
from nimblenav.segmentation.controlled import run_pipeline


def run(image: np.ndarray, config: GeneratorConfig, stem: str, runs: int) -> Dict[str, float]:
    """Median per-stage milliseconds over ``runs`` runs (after one warm-up run)."""
    generate_map(image, config, stem)
    samples: Dict[str, List[float]] = {}
    for _ in range(runs):
        for key, value in generate_map(image, config, stem).timings_ms.items():
            samples.setdefault(key, []).append(value)
    return {key: statistics.median(values) for key, values in samples.items()}


def free_iou(got: np.ndarray, truth: np.ndarray) -> float:
    """IoU of the free cells of two grids."""
    union = np.count_nonzero((got == FREE) | (truth == FREE))
    return np.count_nonzero((got == FREE) & (truth == FREE)) / max(union, 1)


def _timed(fn, *args, **kwargs) -> Tuple[float, Any]:
    start = time.perf_counter()
    out = fn(*args, **kwargs)
    return (time.perf_counter() - start) * 1e3, out


def growth(sizes_mp: List[float], seed: int) -> Dict[str, float]:
    """The per-size figures (see the module docstring); returns the summary's growth keys."""
    keys: Dict[str, float] = {}
    print(f"{'frame':>12s} {'MP':>5s} | arena: faithful ms (ms/MP)  fast ms (ms/MP)  1/f  IoU faithful fast | "
          "noise: generate ms  full-res segment faithful ms (ms/MP)  fast ms (ms/MP)")
    for mp in sizes_mp:
        h = int(round((mp * 1e6 / 1.5) ** 0.5))
        w = int(round(h * 1.5))
        real_mp = w * h / 1e6
        scene = make_arena_scene(w, h, seed=seed)
        truth = generate_map(scene.image, GeneratorConfig(work_px_per_cell=0),
                             segmenter=lambda image, s=scene: s.free).scaled.grid
        a_ms, slow = _timed(generate_map, scene.image, GeneratorConfig())
        q_ms, quick = _timed(generate_map, scene.image, GeneratorConfig(fast=True))
        mpp = 3.0 / (0.8 * h)  # the arena's own scale, so the noise map fits the canvas too
        scene = None  # memory: one large frame at a time
        noise = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
        n_ms, _ = _timed(generate_map, noise, GeneratorConfig(scale=f"mpp:{mpp}"))
        nf_ms, _ = _timed(run_pipeline, noise)
        nq_ms, _ = _timed(run_pipeline, noise, fast=True)
        noise = None
        iou_slow, iou_fast = free_iou(slow.scaled.grid, truth), free_iou(quick.scaled.grid, truth)
        print(f"{w:>5d}x{h:<6d} {real_mp:5.1f} | {a_ms:8.0f} ({a_ms / real_mp:5.1f})  "
              f"{q_ms:7.0f} ({q_ms / real_mp:5.1f})  {slow.work_scale:3d}  {iou_slow:.4f} {iou_fast:.4f} | "
              f"{n_ms:8.0f}  "
              f"{nf_ms:8.0f} ({nf_ms / real_mp:5.1f})  {nq_ms:7.0f} ({nq_ms / real_mp:5.1f})")
        tag = f"{mp:g}"
        keys[f"arena_ms_per_mp_{tag}"] = a_ms / real_mp
        keys[f"noise_ms_per_mp_{tag}"] = nf_ms / real_mp
        keys[f"iou_{tag}"] = iou_slow
    return keys


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sizes", type=float, nargs="*", default=[1, 5, 20, 50],
                        help="frame sizes in megapixels for the growth figures (none: skip them)")
    args = parser.parse_args()
    print(cpu_description())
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
    iou = free_iou(got, truth)
    t = rows["faithful"]
    print(f"free-space IoU of the map vs the ground-truth map: {iou:.4f}")
    keys = growth(args.sizes, args.seed) if args.sizes else {}
    ends = (f"_{min(args.sizes):g}", f"_{max(args.sizes):g}") if args.sizes else ()
    picked = [k for k in keys if k.endswith(ends)]
    extra = "".join(f" {k}={keys[k]:.4f}" if k.startswith("iou") else f" {k}={keys[k]:.1f}" for k in picked)
    print(f"map_generation: ms={t['total']:.2f} fast_ms={rows['fast']['total']:.2f} "
          f"segment_ms={t['segment']:.2f} scale_ms={t['scale_source'] + t['scale']:.2f} "
          f"write_ms={t['write']:.2f} iou={iou:.4f}{extra}")


if __name__ == "__main__":
    main()
