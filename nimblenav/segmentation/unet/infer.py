"""U-Net inference on images of any size: overlapping tiles, blended, thresholded to a road mask.

Tiling: the image is reflect-padded to a multiple of ``2**depth``, cut into ``tile``-sized
windows whose starts lie on that grid (so each window's pooling grid lines up with the whole
image's), overlapping by at least ``overlap``. Each window's logits are weighted by a
trapezoid that is **zero** within ``margin`` px of an inner window edge (where zero padding
distorts the prediction), ramps up linearly across the rest of the overlap and is 1 inside;
edges on the image border keep weight 1. The weighted logits are normalised by the summed
weights. When ``margin`` covers the network's receptive field the result equals whole-image
prediction (tested); the default ``margin`` is a practical compromise for the 64->1024 network.

``free_space(image, checkpoint)`` is the entry point the map generator uses: True = road =
free for a ground robot. Without a checkpoint it uses the one that ships with NimbleNav, and by
default the engine measured fastest on this machine (:mod:`.engines`).
"""
from __future__ import annotations

import argparse
import os
import sys
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import cv2
import numpy as np
import torch

from nimblenav.io_utils import atomic_write_bytes
from nimblenav.segmentation.unet.checkpoint import CheckpointError, load_model, resolve_checkpoint
from nimblenav.segmentation.unet.data import image_to_tensor, tile_starts
from nimblenav.segmentation.unet.engines import ENGINES, choose_engine
from nimblenav.segmentation.unet.fast import FastUNet
from nimblenav.segmentation.unet.model import UNet

__all__ = ["CheckpointError", "Segmenter", "free_space", "load_model", "main"]


def _ramp(n: int, low_inner: bool, high_inner: bool, margin: int, ramp: int) -> np.ndarray:
    """1-D tile weight: 0 for ``margin`` px at an inner edge, linear over ``ramp`` px, then 1."""
    x = np.arange(n, dtype=np.float32)
    w = np.ones(n, np.float32)
    if low_inner:
        w = np.minimum(w, np.clip((x - margin + 1) / ramp, 0.0, 1.0))
    if high_inner:
        w = np.minimum(w, np.clip((n - x - margin) / ramp, 0.0, 1.0))
    return w


class Segmenter:
    """A loaded U-Net plus its tiling and fast-path settings.

    Args:
        model: a :class:`UNet` (eval mode is enforced).
        tile: window side in px, a multiple of ``2**depth`` (the paper's 512).
        overlap: minimum overlap of neighbouring windows, > 2 * ``margin``.
        margin: px ignored at inner window edges.
        batch_size: windows per forward pass.
        fast: use :class:`FastUNet` (folded BN, channels_last, bf16 where supported).
        precision: ``"auto"``, ``"bf16"`` or ``"fp32"`` for the fast path.
        threshold: probability above which a pixel is road.
        engine: None: the torch fast path with ``precision``; ``"auto"``: the engine measured
            fastest on this machine within the mask bound; or a name from ``engines.ENGINES``
            (one that fails to load falls back to torch with a log line). Only with ``fast``.
    """

    def __init__(
        self,
        model: UNet,
        tile: int = 512,
        overlap: int = 128,
        margin: int = 32,
        batch_size: int = 2,
        fast: bool = True,
        precision: str = "auto",
        threshold: float = 0.5,
        jit: bool = False,
        engine: Optional[str] = None,
    ) -> None:
        self.model = model.eval()
        self.multiple = model.multiple
        if tile < self.multiple or tile % self.multiple:
            raise ValueError(f"Segmenter: tile ({tile}) must be a positive multiple of 2**depth = {self.multiple}")
        if margin < 0 or overlap <= 2 * margin or overlap >= tile:
            raise ValueError(
                f"Segmenter: need 0 <= 2 * margin < overlap < tile, got margin={margin}, overlap={overlap}, tile={tile}"
            )
        if not 0.0 < threshold < 1.0:
            raise ValueError(f"Segmenter: threshold must be in (0, 1), got {threshold}")
        self.tile, self.overlap, self.margin = int(tile), int(overlap), int(margin)
        self.batch_size = max(1, int(batch_size))
        self.threshold = float(threshold)
        self.net: Any = model
        self.description = "fp32-eager"
        if fast and engine is not None:
            self.net = choose_engine(model, engine)
            self.description = self.net.describe()
        elif fast:
            self.net = FastUNet(model, precision=precision, jit=jit)
            self.description = self.net.describe()

    def _forward(self, batch: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode():
            return self.net(batch).float()

    def predict_logits(self, image: np.ndarray) -> np.ndarray:
        """Road logits, float32 H x W, for a BGR uint8 H x W x 3 image of any size."""
        x = image_to_tensor(image)
        h, w = x.shape[1:]
        k = self.multiple
        ph, pw = (-h) % k, (-w) % k
        if ph or pw:
            mode = "reflect" if ph < h and pw < w else "replicate"
            x = torch.nn.functional.pad(x[None], (0, pw, 0, ph), mode=mode)[0]
        H, W = h + ph, w + pw
        th, tw = min(self.tile, H), min(self.tile, W)
        ys, xs = tile_starts(H, th, self.overlap, k), tile_starts(W, tw, self.overlap, k)
        windows = [(y, xx) for y in ys for xx in xs]
        acc = np.zeros((H, W), np.float32)
        wsum = np.zeros((H, W), np.float32)
        ramp = max(1, self.overlap - 2 * self.margin)
        for i in range(0, len(windows), self.batch_size):
            chunk = windows[i : i + self.batch_size]
            batch = torch.stack([x[:, y : y + th, xx : xx + tw] for y, xx in chunk])
            logits = self._forward(batch)[:, 0].numpy()
            for (y, xx), lg in zip(chunk, logits):
                wy = _ramp(th, y > 0, y + th < H, self.margin, ramp)
                wx = _ramp(tw, xx > 0, xx + tw < W, self.margin, ramp)
                wt = wy[:, None] * wx[None, :]
                acc[y : y + th, xx : xx + tw] += wt * lg
                wsum[y : y + th, xx : xx + tw] += wt
        return (acc / np.maximum(wsum, 1e-12))[:h, :w]

    def predict_proba(self, image: np.ndarray) -> np.ndarray:
        """Road probability (sigmoid of the blended logits), float32 H x W."""
        lg = self.predict_logits(image)
        return (1.0 / (1.0 + np.exp(-np.clip(lg, -60, 60)))).astype(np.float32)

    def predict(self, image: np.ndarray) -> np.ndarray:
        """Boolean road mask H x W (True = road = free for a ground robot)."""
        # sigmoid(l) > t  <=>  l > logit(t): threshold the logits directly
        t = self.threshold
        return self.predict_logits(image) > np.log(t / (1.0 - t))


_CACHE: Dict[Tuple, Segmenter] = {}


def get_segmenter(checkpoint: str, **kwargs) -> Segmenter:
    """A :class:`Segmenter` for ``checkpoint``, cached by path, file mtime and settings."""
    path = os.path.abspath(os.fspath(checkpoint))
    mtime = os.path.getmtime(path) if os.path.isfile(path) else None
    key = (path, mtime, tuple(sorted(kwargs.items())))
    if key not in _CACHE:
        _CACHE.clear()  # one model at a time: they are large
        _CACHE[key] = Segmenter(load_model(path), **kwargs)
    return _CACHE[key]


def free_space(
    image: np.ndarray,
    checkpoint: Union[None, str, os.PathLike[str], Segmenter, UNet] = None,
    threshold: float = 0.5,
    tile: int = 512,
    overlap: int = 128,
    margin: int = 32,
    fast: bool = True,
    precision: str = "auto",
    engine: Optional[str] = "auto",
) -> np.ndarray:
    """Road (free-space) mask of a BGR uint8 aerial image: bool H x W, True = road = free.

    Args:
        image: BGR uint8 H x W x 3, any size (e.g. 1500 x 1500 or 1280 x 768).
        checkpoint: a checkpoint path (loaded once and cached), None for the shipped one, a
            loaded :class:`UNet` or a ready :class:`Segmenter` (its own settings then apply).
        threshold, tile, overlap, margin, fast, precision, engine: see :class:`Segmenter`.

    Raises:
        FileNotFoundError / CheckpointError: the checkpoint is missing or does not fit.
        ValueError: the image is not BGR uint8 H x W x 3.
    """
    kwargs: Dict[str, Any] = {
        "tile": tile, "overlap": overlap, "margin": margin, "fast": fast, "precision": precision,
        "threshold": threshold, "engine": engine,
    }
    if isinstance(checkpoint, Segmenter):
        seg = checkpoint
    elif isinstance(checkpoint, UNet):
        seg = Segmenter(checkpoint, **kwargs)
    else:
        seg = get_segmenter(resolve_checkpoint(None if checkpoint is None else os.fspath(checkpoint)), **kwargs)
    return seg.predict(image)


def _encode_png(img: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", img)
    if not ok:
        raise OSError("PNG encoding failed")
    return buf.tobytes()


def main(argv: Optional[Sequence[str]] = None) -> int:
    """CLI: segment images with a trained checkpoint; write road masks (255 = road) as PNG."""
    ap = argparse.ArgumentParser(
        prog="segment_unet",
        description="Road segmentation with a trained NimbleNav U-Net: image(s) -> binary PNG mask(s).",
    )
    ap.add_argument("images", nargs="+", help="input images (any size, colour)")
    ap.add_argument("--checkpoint", help="checkpoint from scripts/train_unet (default: the shipped one, "
                                         "trained on generated road scenes only)")
    ap.add_argument("--out-dir", default=".", help="where <stem>_road.png masks go (default: .)")
    ap.add_argument("--prob", action="store_true", help="also write <stem>_prob.png (probability x 255)")
    ap.add_argument("--threshold", type=float, default=0.5)
    ap.add_argument("--tile", type=int, default=512)
    ap.add_argument("--overlap", type=int, default=128)
    ap.add_argument("--margin", type=int, default=32)
    ap.add_argument("--precision", choices=("auto", "bf16", "fp32"), default="auto")
    ap.add_argument("--engine", choices=("auto", "torch", *ENGINES), default="auto",
                    help="auto: the engine measured fastest on this machine (cached); torch: --precision")
    ap.add_argument("--slow", action="store_true", help="plain fp32 eager model (no fast path)")
    ap.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    args = ap.parse_args(argv)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    try:
        seg = Segmenter(
            load_model(resolve_checkpoint(args.checkpoint)), tile=args.tile, overlap=args.overlap,
            margin=args.margin, fast=not args.slow, precision=args.precision, threshold=args.threshold,
            engine=None if args.engine == "torch" else args.engine,
        )
    except (OSError, ValueError, RuntimeError) as exc:
        print(f"segment_unet: {exc}", file=sys.stderr)
        return 2
    status = 0
    for path in args.images:
        image = cv2.imread(path, cv2.IMREAD_COLOR)
        if image is None:
            print(f"segment_unet: cannot read image {path!r}; skipped", file=sys.stderr)
            status = 1
            continue
        stem = os.path.splitext(os.path.basename(path))[0]
        logits = seg.predict_logits(image)
        t = seg.threshold
        mask = logits > np.log(t / (1 - t))
        out = os.path.join(args.out_dir, stem + "_road.png")
        atomic_write_bytes(out, _encode_png(mask.astype(np.uint8) * 255))
        if args.prob:
            prob = 1.0 / (1.0 + np.exp(-np.clip(logits, -60, 60)))
            atomic_write_bytes(os.path.join(args.out_dir, stem + "_prob.png"), _encode_png(np.uint8(prob * 255)))
        print(f"{path}: {image.shape[1]}x{image.shape[0]} -> {out} (road {mask.mean():.1%}, {seg.description})")
    return status


if __name__ == "__main__":
    sys.exit(main())
