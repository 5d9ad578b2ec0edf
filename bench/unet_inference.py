"""Benchmark: the paper's U-Net (base 64, depth 4, ~31 M parameters) on one 512 x 512 image, CPU.

Naive fp32 eager (eval mode, ``torch.no_grad``, NCHW) against every inference engine
(``nimblenav.segmentation.unet.engines``: torch fp32 / bf16 fast path, ONNX Runtime fp32 and
int8 after calibration on generated road scenes, OpenVINO fp32 on the same fp32 ONNX file)
and the engine the fast path picks on this machine (``engines.best_engine`` over the same
measurements, as ``engine="auto"`` does), side by side in one run. Runs are interleaved (naive,
engine, naive, ...) so that load from other processes hits all alike; medians are reported.
Intermediate torch variants are timed too, to show where the time goes. An engine that cannot
load here is listed with the reason.

The weights are random (He init) unless ``--checkpoint`` (or ``--shipped``) is given: speed does
not depend on them, and the mask IoU (engine vs fp32 masks, road class) is computed on a
generated road scene. With random weights many logits sit near 0, so int8's IoU is a worst case.

Both wall time and process CPU time are recorded; the summary line uses ``--clock`` (wall by
default). On a machine shared with other jobs, wall time is meaningless and CPU time with
``--threads 1`` is the steadier comparison. ONNX Runtime and OpenVINO run with torch's thread
count (process CPU time counts their worker threads too).

Before the timings it prints the CPU's features and measures this CPU's ceiling: the network's
multiply-accumulates (forward hooks on every conv) and the best dense matmul throughput torch
reaches here in fp32, bf16 and int8 (``torch._int_mm``: the int8 route). The time of the whole
network at the fastest of these rates is a lower bound for any path that computes the same
convolutions directly, so ``naive / bound`` is the largest speed-up such a path can reach here;
the fast path's share of that ceiling is printed beside the targets (3x on AVX2 without bf16,
4x with bf16). Winograd would beat the bound; none of these engines offers it on CPU.

Usage: python bench/unet_inference.py [--repeats 5] [--threads N] [--clock wall|cpu] [--checkpoint best.pt | --shipped]
Ends with: ``unet_inference: naive_ms=... fast_ms=... speedup=... mask_iou=... engine=... ceiling=... of_ceiling=...``
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from typing import Callable, Dict, List, Optional, Tuple

import torch

from nimblenav.scenes.roads import make_road_scene
from nimblenav.segmentation.unet import SHIPPED_CHECKPOINT
from nimblenav.segmentation.unet.checkpoint import load_model
from nimblenav.segmentation.unet.data import image_to_tensor
from nimblenav.segmentation.unet.engines import ENGINES, EngineError, Measurement, best_engine, make_engine
from nimblenav.segmentation.unet.fast import FastUNet, bf16_supported, fold_batchnorm
from nimblenav.segmentation.unet.metrics import confusion
from nimblenav.segmentation.unet.model import UNet, count_parameters

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from procs import cpu_description  # noqa: E402  (bench/ is not a package)


def _timed(fn: Callable[[], torch.Tensor]) -> Tuple[float, float]:
    """Wall seconds and process CPU seconds (all threads) of one call."""
    t0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - t0, time.process_time() - c0


def conv_macs(model: torch.nn.Module, x: torch.Tensor) -> int:
    """Multiply-accumulates of all (transposed) convolutions in one forward pass of ``x``."""
    total = 0

    def hook(mod: torch.nn.Module, inp: Tuple[torch.Tensor, ...], out: torch.Tensor) -> None:
        nonlocal total
        w = mod.weight
        if isinstance(mod, torch.nn.ConvTranspose2d):  # every input pixel meets the whole kernel
            total += inp[0].numel() * w.shape[1] * w.shape[2] * w.shape[3]
        else:
            total += out.numel() * w.shape[1] * w.shape[2] * w.shape[3]

    convs = [m for m in model.modules() if isinstance(m, (torch.nn.Conv2d, torch.nn.ConvTranspose2d))]
    handles = [m.register_forward_hook(hook) for m in convs]
    try:
        with torch.no_grad():
            model(x)
    finally:
        for h in handles:
            h.remove()
    return total


def matmul_peaks(clock: str, n: int = 2048, repeats: int = 5) -> Dict[str, float]:
    """Best dense matmul throughput torch reaches here, per dtype (int8 where available).

    GMAC per wall second (all threads together), or per process-CPU second with ``clock="cpu"``,
    which a loaded machine disturbs far less. Each dtype is first probed at 256²: one that runs
    at under half the fp32 rate (bf16 or int8 emulated on an AVX2 CPU: minutes at 2048²) keeps
    its probe rate instead of the full measurement.
    """
    pick = 0 if clock == "wall" else 1

    def best(fn: Callable[[], torch.Tensor], times: int) -> float:
        fn()
        return min(_timed(fn)[pick] for _ in range(times))

    def rate(kind: str, size: int, times: int) -> float:
        if kind == "int8":
            ai = torch.randint(-100, 100, (size, size), dtype=torch.int8)
            bi = torch.randint(-100, 100, (size, size), dtype=torch.int8)
            return size ** 3 / best(lambda: torch._int_mm(ai, bi), times) / 1e9
        a = torch.randn(size, size, dtype=torch.bfloat16 if kind == "bf16" else torch.float32)
        b = torch.randn(size, size, dtype=a.dtype)
        return size ** 3 / best(lambda: a @ b, times) / 1e9

    peaks = {"fp32": rate("fp32", n, repeats)}
    for kind in ("bf16", "int8"):
        try:
            probe = rate(kind, 256, 2)
        except (RuntimeError, AttributeError):  # no int8 GEMM in this build
            continue
        peaks[kind] = rate(kind, n, repeats) if probe >= 0.5 * rate("fp32", 256, 2) else probe
    return peaks


def _more_variants(model: UNet, x: torch.Tensor) -> Dict[str, Callable[[], torch.Tensor]]:
    """The variants between naive and fast: inference mode, BatchNorm folded, channels-last, bf16, TorchScript."""
    folded = fold_batchnorm(model)
    folded_cl = fold_batchnorm(model).to(memory_format=torch.channels_last)
    x_cl = x.contiguous(memory_format=torch.channels_last)

    def inference_mode_only() -> torch.Tensor:
        with torch.inference_mode():
            return model(x)

    def fold_only() -> torch.Tensor:
        with torch.inference_mode():
            return folded(x)

    def fold_cl() -> torch.Tensor:
        with torch.inference_mode():
            return folded_cl(x_cl)

    variants: Dict[str, Callable[[], torch.Tensor]] = {
        "inference_mode": inference_mode_only, "bn_folded": fold_only, "bn_folded+channels_last": fold_cl,
    }
    if bf16_supported():
        def naive_autocast() -> torch.Tensor:
            with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):
                return model(x)

        jit_net = FastUNet(model, precision="auto", jit=True)
        variants.update({"bf16_autocast_only": naive_autocast, "fast+torchscript": lambda: jit_net(x)})
    else:
        jit_net = FastUNet(model, precision="fp32", jit=True)
        variants["fast+torchscript"] = lambda: jit_net(x)
    return variants


def _median_ms(variants: Dict[str, Callable[[], torch.Tensor]],
               repeats: int) -> Tuple[Dict[str, float], Dict[str, float]]:
    """Median wall and CPU milliseconds of each variant over ``repeats`` interleaved runs."""
    wall: Dict[str, List[float]] = {name: [] for name in variants}
    cpu: Dict[str, List[float]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, fn in variants.items():
            w, c = _timed(fn)
            wall[name].append(w)
            cpu[name].append(c)
    wall_ms = {name: statistics.median(ts) * 1000 for name, ts in wall.items()}
    cpu_ms = {name: statistics.median(ts) * 1000 for name, ts in cpu.items()}
    return wall_ms, cpu_ms


def _engines(model: UNet, x: torch.Tensor) -> Tuple[Dict[str, Callable[[], torch.Tensor]], Dict[str, str]]:
    """Every engine that loads here, as timed callables, and why each other one did not."""
    ready: Dict[str, Callable[[], torch.Tensor]] = {}
    failed: Dict[str, str] = {}
    for name in ENGINES:
        try:
            engine = make_engine(name, model)
        except EngineError as exc:
            failed[name] = str(exc)
            continue
        ready[name] = lambda engine=engine: engine(x)
    return ready, failed


def _report(variants: Dict[str, Callable[[], torch.Tensor]], outputs: Dict[str, torch.Tensor],
            wall_ms: Dict[str, float], cpu_ms: Dict[str, float]) -> Dict[str, float]:
    """Print the table; return each variant's mask IoU against naive fp32."""
    ref = outputs["naive"][0, 0].float().numpy() > 0
    ious: Dict[str, float] = {}
    print(f"{'variant':26s} {'wall ms':>9s} {'speedup':>8s} {'cpu ms':>9s} {'speedup':>8s} {'mask IoU vs fp32':>17s}")
    for name in variants:
        ious[name] = confusion(outputs[name][0, 0].float().numpy() > 0, ref).iou
        print(
            f"{name:26s} {wall_ms[name]:9.1f} {wall_ms['naive'] / wall_ms[name]:8.2f} "
            f"{cpu_ms[name]:9.1f} {cpu_ms['naive'] / cpu_ms[name]:8.2f} {ious[name]:17.4f}"
        )
    print(f"road fraction {ref.mean():.3f}; load avg {os.getloadavg()[0]:.1f}")
    return ious


def _load(args: argparse.Namespace) -> UNet:
    path: Optional[str] = SHIPPED_CHECKPOINT if args.shipped else args.checkpoint
    return load_model(path) if path else UNet(base=args.base, depth=args.depth)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--base", type=int, default=64)
    ap.add_argument("--depth", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per variant (median reported)")
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0: torch's default)")
    ap.add_argument("--checkpoint", help="time a trained checkpoint instead of random weights")
    ap.add_argument("--shipped", action="store_true", help="time the checkpoint that ships with NimbleNav")
    ap.add_argument("--no-variants", action="store_true", help="only naive and the engines")
    ap.add_argument(
        "--clock", choices=("wall", "cpu"), default="wall",
        help="clock of the summary line: wall time, or process CPU time (steadier on a loaded machine)",
    )
    args = ap.parse_args()
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    model = _load(args).eval()
    scene = make_road_scene(args.size, args.size, seed=1)
    x = image_to_tensor(scene.image)[None]
    print(cpu_description())
    print(
        f"U-Net {model.config}: {count_parameters(model) / 1e6:.2f} M params, input {tuple(x.shape)}, "
        f"torch {torch.__version__}, threads {torch.get_num_threads()}, "
        f"cpu capability {torch.backends.cpu.get_cpu_capability()}, native bf16 {bf16_supported()}, "
        f"load avg {os.getloadavg()[0]:.1f}"
    )

    macs = conv_macs(model, x)
    peaks = matmul_peaks(args.clock)
    best_dtype = max(peaks, key=lambda k: peaks[k])
    bound_ms = macs / (peaks[best_dtype] * 1e9) * 1000
    print(f"convolutions: {macs / 1e9:.2f} GMAC per image; dense matmul peaks here (GMAC per {args.clock} s): "
          + ", ".join(f"{k} {v:.0f}" for k, v in peaks.items())
          + f"; at the {best_dtype} peak the network needs >= {bound_ms:.0f} {args.clock} ms")

    def naive() -> torch.Tensor:
        with torch.no_grad():
            return model(x)

    engines, failed = _engines(model, x)
    variants: Dict[str, Callable[[], torch.Tensor]] = {"naive": naive, **engines}
    if not args.no_variants:
        variants.update(_more_variants(model, x))
    for name, why in failed.items():
        print(f"engine {name}: not available here ({why})")

    outputs = {name: fn() for name, fn in variants.items()}  # warm-up (oneDNN primitives, traces, sessions)
    wall_ms, cpu_ms = _median_ms(variants, args.repeats)
    med = wall_ms if args.clock == "wall" else cpu_ms
    ious = _report(variants, outputs, wall_ms, cpu_ms)

    # the fast path's pick, by the rule engine="auto" applies (fastest within the mask bound)
    chosen = best_engine([Measurement(n, med[n], ious[n]) for n in engines])
    speedup = med["naive"] / med[chosen]
    ceiling = med["naive"] / bound_ms
    target = 4.0 if bf16_supported() else 3.0
    print(f"fast path here: {chosen} (fastest engine with mask IoU >= 0.99 against fp32); "
          f"summary clock: {args.clock} (medians of {args.repeats})")
    print(f"ceiling: at the best dense rate measured here these convolutions need >= {bound_ms:.0f} "
          f"{args.clock} ms, so a direct-convolution path is at most {ceiling:.1f}x faster than naive; "
          f"the fast path's {speedup:.2f}x is {speedup / ceiling:.0%} of it "
          f"(target {target:.0f}x {'with' if bf16_supported() else 'without'} bf16: "
          f"{'met' if speedup >= target else 'not met'})")
    print(
        f"unet_inference: naive_ms={med['naive']:.0f} fast_ms={med[chosen]:.0f} "
        f"speedup={speedup:.2f} mask_iou={ious[chosen]:.4f} engine={chosen} "
        f"ceiling={ceiling:.2f} of_ceiling={speedup / ceiling:.2f}"
    )


if __name__ == "__main__":
    main()
