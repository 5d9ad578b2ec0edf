"""Training and evaluation of the U-Net (the paper's recipe), as a library function and a CLI.

Recipe (paper §III-B): Adam at lr 1e-4, ReduceLROnPlateau on the validation loss, ~30 epochs,
BCE + alpha * Dice with alpha = 0.0005, 512 x 512 crops, the Keras augmentations. Data is a
local Massachusetts Roads copy (``--data``) or generated road scenes (``--synthetic N``).

Each epoch writes, atomically, into ``--out``: ``last.pt`` (everything needed to resume),
``best.pt`` when the chosen validation metric improves, ``history.csv`` / ``history.json``
and the per-epoch curves ``loss.png``, ``iou.png``, ``dice.png`` (the paper's Figs. 7 and 8).
``--resume`` continues from ``last.pt``; ``--compact CKPT OUT`` writes a checkpoint's weights
as fp16 for shipping (the package's own checkpoint was made so: docs/unet.md).
``--evaluate CKPT`` scores a checkpoint on full tiles of a split with road IoU, Dice/F1, pixel
accuracy, two-class mean IoU and Mnih's relaxed breakeven (rho = 3).
"""
from __future__ import annotations

import argparse
import csv
import io
import json
import os
import sys
import time
from dataclasses import asdict, dataclass
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset

from nimblenav.io_utils import atomic_write_bytes, atomic_write_text
from nimblenav.segmentation.unet.checkpoint import load_checkpoint, load_model, save_checkpoint, save_compact
from nimblenav.segmentation.unet.data import (
    AugmentParams,
    MassachusettsRoads,
    SyntheticRoads,
    collate_pairs,
    find_pairs,
    read_pair,
)
from nimblenav.segmentation.unet.losses import PAPER_ALPHA, BCEDiceLoss
from nimblenav.segmentation.unet.metrics import Confusion, RelaxedBreakeven, confusion
from nimblenav.segmentation.unet.model import UNet

VAL_METRICS = ("iou", "dice", "breakeven", "loss")


@dataclass
class TrainConfig:
    """Everything a training run depends on (stored in the checkpoint)."""

    out: str = "runs/unet"
    data: Optional[str] = None
    synthetic: int = 0
    synthetic_val: int = 8
    synthetic_size: int = 256
    label: str = "road"
    crop: int = 512
    crops_per_tile: int = 1
    epochs: int = 30
    batch_size: int = 4
    workers: int = 0
    seed: int = 0
    lr: float = 1e-4
    alpha: float = PAPER_ALPHA
    pos_weight: Optional[float] = None
    base: int = 64
    depth: int = 4
    dropout: float = 0.1
    augment: bool = True
    plateau_factor: float = 0.5
    plateau_patience: int = 3
    val_metric: str = "iou"
    max_steps: int = 0
    device: str = "auto"
    resume: bool = False
    progress: bool = True
    plots: bool = True


def _device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def build_datasets(cfg: TrainConfig) -> Tuple[Dataset, Dataset]:
    """Training and validation datasets for ``cfg`` (real data if ``cfg.data``, else synthetic)."""
    aug = AugmentParams() if cfg.augment else None
    if cfg.data:
        train = MassachusettsRoads(
            cfg.data, "train", "crop", cfg.crop, cfg.crops_per_tile, augment=aug, seed=cfg.seed
        )
        val = MassachusettsRoads(cfg.data, "val", "tile", cfg.crop, seed=cfg.seed)
        return train, val
    if cfg.synthetic < 1:
        raise ValueError("train: give --data <Massachusetts Roads folder> or --synthetic <number of scenes>")
    # distinct seeds: the validation scenes never appear in training
    train = SyntheticRoads(cfg.synthetic, cfg.synthetic_size, cfg.seed, cfg.label, augment=aug)
    val = SyntheticRoads(max(1, cfg.synthetic_val), cfg.synthetic_size, cfg.seed + 7919, cfg.label)
    return train, val


def evaluate(
    model: torch.nn.Module, batches: Iterable[Tuple[torch.Tensor, torch.Tensor]], device: torch.device,
    loss_fn: Optional[torch.nn.Module] = None, breakeven: bool = True,
) -> Dict[str, float]:
    """Pooled metrics of ``model`` over (image, mask) batches: loss, road IoU, Dice, accuracy, mIoU, breakeven."""
    model.eval()
    conf = Confusion()
    rb = RelaxedBreakeven() if breakeven else None
    loss_sum, n = 0.0, 0
    with torch.no_grad():
        for images, masks in batches:
            images, masks = images.to(device), masks.to(device)
            logits = model(images)
            if loss_fn is not None:
                loss_sum += float(loss_fn(logits, masks)) * images.shape[0]
            n += images.shape[0]
            prob = torch.sigmoid(logits).cpu().numpy()[:, 0]
            truth = masks.cpu().numpy()[:, 0] > 0.5
            for p, t in zip(prob, truth):
                conf = conf + confusion(p > 0.5, t)
                if rb is not None:
                    rb.update(p, t)
    out = {
        "iou": conf.iou, "dice": conf.dice, "accuracy": conf.accuracy, "mean_iou": conf.mean_iou,
        "precision": conf.precision, "recall": conf.recall,
    }
    if loss_fn is not None:
        out["loss"] = loss_sum / max(1, n)
    if rb is not None:
        out["breakeven"] = rb.result().value
    return out


def _plot(history: List[Dict[str, Any]], out_dir: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    epochs = [r["epoch"] for r in history]
    for key, title in (("loss", "BCE + alpha*Dice loss"), ("iou", "road IoU"), ("dice", "road Dice / F1")):
        fig, ax = plt.subplots(figsize=(5, 3.2), dpi=100)
        for split in ("train", "val"):
            ys = [r.get(f"{split}_{key}", float("nan")) for r in history]
            ax.plot(epochs, ys, marker="o", label=split)
        ax.set_xlabel("epoch")
        ax.set_title(title)
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        plt.close(fig)
        atomic_write_bytes(os.path.join(out_dir, f"{key}.png"), buf.getvalue())


def plot_curves(history: List[Dict[str, Any]], path: str, title: str = "") -> None:
    """One PNG with the four training curves: loss, road IoU, Dice (train and val), val relaxed breakeven."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    epochs = [r["epoch"] for r in history]
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.4), dpi=90)
    panels = (("loss", "BCE + alpha*(1-Dice) loss", ("train", "val")), ("iou", "road IoU", ("train", "val")),
              ("dice", "road Dice / F1", ("train", "val")), ("breakeven", "relaxed breakeven (rho=3)", ("val",)))
    for ax, (key, name, splits) in zip(axes, panels):
        for split in splits:
            ax.plot(epochs, [r.get(f"{split}_{key}", float("nan")) for r in history], marker=".", label=split)
        ax.set_xlabel("epoch")
        ax.set_title(name)
        ax.grid(alpha=0.3)
        ax.legend()
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())


def _write_logs(history: List[Dict[str, Any]], out_dir: str, plots: bool) -> None:
    atomic_write_text(os.path.join(out_dir, "history.json"), json.dumps(history, indent=1))
    if history:
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(history[-1].keys()))
        writer.writeheader()
        writer.writerows(history)
        atomic_write_text(os.path.join(out_dir, "history.csv"), buf.getvalue())
    if plots and history:
        _plot(history, out_dir)
        plot_curves(history, os.path.join(out_dir, "curves.png"))


def _better(metric: str, value: float, best: Optional[float]) -> bool:
    if best is None:
        return True
    return value < best if metric == "loss" else value > best


def train(cfg: TrainConfig) -> List[Dict[str, Any]]:
    """Run (or resume) training as ``cfg`` says; return the per-epoch history."""
    if cfg.val_metric not in VAL_METRICS:
        raise ValueError(f"train: val_metric must be one of {VAL_METRICS}, got {cfg.val_metric!r}")
    if cfg.epochs < 1 or cfg.batch_size < 1:
        raise ValueError(f"train: epochs and batch_size must be >= 1, got {cfg.epochs}, {cfg.batch_size}")
    device = _device(cfg.device)
    torch.manual_seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    train_ds, val_ds = build_datasets(cfg)
    model = UNet(base=cfg.base, depth=cfg.depth, dropout=cfg.dropout).to(device)
    optim = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optim, mode="min", factor=cfg.plateau_factor, patience=cfg.plateau_patience
    )
    loss_fn = BCEDiceLoss(cfg.alpha, pos_weight=cfg.pos_weight).to(device)
    os.makedirs(cfg.out, exist_ok=True)
    last_path, best_path = os.path.join(cfg.out, "last.pt"), os.path.join(cfg.out, "best.pt")
    history: List[Dict[str, Any]] = []
    best: Optional[float] = None
    start = 0
    if cfg.resume and os.path.isfile(last_path):
        history, best, start = _resume(last_path, device, model, optim, sched)
    gen = torch.Generator().manual_seed(cfg.seed)
    val_loader = DataLoader(val_ds, batch_size=cfg.batch_size, num_workers=cfg.workers, collate_fn=collate_pairs)
    try:
        from tqdm import tqdm
    except ImportError:  # progress bar is a nicety
        tqdm = None
    for epoch in range(start, cfg.epochs):
        t0 = time.perf_counter()
        train_ds.set_epoch(epoch)
        gen.manual_seed(cfg.seed * 1000 + epoch)  # same shuffles after a resume
        loader = DataLoader(
            train_ds, batch_size=cfg.batch_size, shuffle=True, num_workers=cfg.workers,
            collate_fn=collate_pairs, generator=gen, drop_last=len(train_ds) > cfg.batch_size,
        )
        it = loader
        if tqdm is not None and cfg.progress:
            it = tqdm(loader, desc=f"epoch {epoch + 1}/{cfg.epochs}", leave=False)
        conf, loss_sum, n = _train_epoch(model, it, optim, loss_fn, device, cfg.max_steps)
        val = evaluate(model, val_loader, device, loss_fn)
        sched.step(val["loss"])
        row = {
            "epoch": epoch + 1, "lr": optim.param_groups[0]["lr"],
            "train_loss": loss_sum / max(1, n), "train_iou": conf.iou, "train_dice": conf.dice,
            **{f"val_{k}": v for k, v in val.items()}, "seconds": time.perf_counter() - t0,
        }
        history.append(row)
        value = val[cfg.val_metric]
        improved = _better(cfg.val_metric, value, best)
        if improved:
            best = value
        state = {
            "epoch": epoch + 1, "history": history, "best_metric": cfg.val_metric, "best_value": best,
            "optimizer_state": optim.state_dict(), "scheduler_state": sched.state_dict(),
            "train_config": asdict(cfg), "torch_rng": torch.get_rng_state(),
        }
        save_checkpoint(last_path, model, **state)
        if improved:
            save_checkpoint(best_path, model, **state)
        _write_logs(history, cfg.out, cfg.plots)
        _print_epoch(epoch, cfg.epochs, row, val, improved)
    return history


def _resume(last_path: str, device: Any, model: UNet, optim: Any,
            sched: Any) -> Tuple[List[Dict[str, Any]], Optional[float], int]:
    """Model, optimiser, scheduler and torch RNG from ``last_path``: (history, best value, epochs done)."""
    ck = load_checkpoint(last_path, map_location=str(device))
    model.load_state_dict(ck["model_state"])
    optim.load_state_dict(ck["optimizer_state"])
    sched.load_state_dict(ck["scheduler_state"])
    history, best, start = list(ck.get("history", [])), ck.get("best_value"), int(ck["epoch"])
    torch.set_rng_state(ck["torch_rng"].cpu())
    print(f"train_unet: resumed from {last_path} after epoch {start}")
    return history, best, start


def _train_epoch(model: UNet, batches: Iterable[Any], optim: Any, loss_fn: Any, device: Any,
                 max_steps: int) -> Tuple[Confusion, float, int]:
    """One pass over ``batches`` (at most ``max_steps`` when set): (training confusion, loss sum, samples)."""
    model.train()
    conf, loss_sum, n = Confusion(), 0.0, 0
    for step, (images, masks) in enumerate(batches):
        if max_steps and step >= max_steps:
            break
        images, masks = images.to(device), masks.to(device)
        logits = model(images)
        loss = loss_fn(logits, masks)
        optim.zero_grad(set_to_none=True)
        loss.backward()
        optim.step()
        loss_sum += loss.item() * images.shape[0]
        n += images.shape[0]
        with torch.no_grad():
            pred = (logits > 0).cpu().numpy()[:, 0]
            truth = masks.cpu().numpy()[:, 0] > 0.5
            for p, t in zip(pred, truth):
                conf = conf + confusion(p, t)
        if hasattr(batches, "set_postfix"):
            batches.set_postfix(loss=f"{loss_sum / n:.4f}", iou=f"{conf.iou:.3f}")
    return conf, loss_sum, n


def _print_epoch(epoch: int, epochs: int, row: Dict[str, Any], val: Dict[str, float], improved: bool) -> None:
    print(
        f"epoch {epoch + 1}/{epochs}: train loss {row['train_loss']:.4f} iou {row['train_iou']:.3f} | "
        f"val loss {val['loss']:.4f} iou {val['iou']:.3f} dice {val['dice']:.3f} "
        f"breakeven {val['breakeven']:.3f}{' *' if improved else ''} ({row['seconds']:.1f} s)",
        flush=True,
    )


def evaluate_tiles(
    checkpoint: str, pairs: Sequence[Tuple[str, str]], fast: bool = True, **segmenter_kwargs: Any
) -> Dict[str, float]:
    """Score a checkpoint on full tiles (tiled, blended inference), pooled over all tiles."""
    from nimblenav.segmentation.unet.infer import Segmenter

    seg = Segmenter(load_model(checkpoint), fast=fast, **segmenter_kwargs)
    conf, rb = Confusion(), RelaxedBreakeven()
    for image_path, label_path in pairs:
        image, truth = read_pair(image_path, label_path)
        prob = seg.predict_proba(image)
        conf = conf + confusion(prob > seg.threshold, truth)
        rb.update(prob, truth)
    be = rb.result()
    return {
        "tiles": len(pairs), "iou": conf.iou, "dice": conf.dice, "accuracy": conf.accuracy,
        "mean_iou": conf.mean_iou, "precision": conf.precision, "recall": conf.recall,
        "breakeven": be.value, "breakeven_threshold": be.threshold,
    }


#: Seed offset of the held-out test scenes: training uses ``seed``, validation ``seed + 7919``.
TEST_SEED_OFFSET = 104729


def evaluate_synthetic(checkpoint: Optional[str], count: int, size: int, seed: int,
                       controlled: bool = True) -> Dict[str, Dict[str, float]]:
    """Score a checkpoint (None: the shipped one) on ``count`` held-out generated road scenes.

    The scenes use seed ``seed + TEST_SEED_OFFSET``, so with the training run's ``seed`` they were
    seen neither in training nor in validation. With ``controlled`` the controlled pipeline
    (``nimblenav.segmentation.controlled.free_space``, default parameters, and with
    ``roi_mode="none"``) is scored on the same scenes against the same road truth. Pixel counts
    are pooled over the scenes.
    """
    from nimblenav.segmentation.unet.checkpoint import resolve_checkpoint
    from nimblenav.segmentation.unet.infer import Segmenter

    seg = Segmenter(load_model(resolve_checkpoint(checkpoint)), fast=False)
    scenes = SyntheticRoads(count, size, seed + TEST_SEED_OFFSET)
    methods: Dict[str, Any] = {"unet": seg.predict_proba}
    if controlled:
        from nimblenav.segmentation import controlled as ctl

        methods["controlled"] = lambda image: ctl.free_space(image).astype(np.float32)
        # its default keeps the largest enclosed region (an arena's floor); without that ROI step
        no_roi = ctl.ControlledParams(roi_mode="none")
        methods["controlled_roi_none"] = lambda image: ctl.free_space(image, no_roi).astype(np.float32)
    out: Dict[str, Dict[str, float]] = {}
    for name, predict in methods.items():
        conf, rb = Confusion(), RelaxedBreakeven()
        for i in range(count):
            sc = scenes.scene(i)
            prob = predict(sc.image)
            conf = conf + confusion(prob > 0.5, sc.road)
            rb.update(prob, sc.road)
        out[name] = {"scenes": count, "size_px": size, "iou": conf.iou, "dice": conf.dice,
                     "precision": conf.precision, "recall": conf.recall, "accuracy": conf.accuracy,
                     "breakeven": rb.result().value}
    return out


def compact(checkpoint: str, out: str) -> None:
    """Write ``checkpoint`` as a small shippable file: fp16 weights, config, history, no optimiser state."""
    ck = load_checkpoint(checkpoint)
    model = load_model(checkpoint)
    keep = {k: ck[k] for k in ("epoch", "history", "best_metric", "best_value", "train_config") if k in ck}
    save_compact(out, model, trained_on="generated road scenes (nimblenav.scenes.roads) only, "
                 "never a real aerial photograph", **keep)
    print(f"train_unet: {checkpoint} -> {out} ({os.path.getsize(out) / 1e6:.2f} MB, fp16 weights)")


def build_parser() -> argparse.ArgumentParser:
    """The ``train_unet`` argument parser."""
    d = TrainConfig()
    ap = argparse.ArgumentParser(prog="train_unet", description=__doc__.split("\n\n")[0])
    src = ap.add_argument_group("data (one of)")
    src.add_argument("--data", help="local Massachusetts Roads folder (see docs/unet.md for layouts)")
    src.add_argument("--synthetic", type=int, default=0, help="train on N generated road scenes")
    ap.add_argument("--synthetic-val", type=int, default=d.synthetic_val)
    ap.add_argument("--synthetic-size", type=int, default=d.synthetic_size)
    ap.add_argument("--label", choices=("road", "centerline"), default=d.label, help="synthetic ground truth")
    ap.add_argument("--out", default=d.out, help="run folder (checkpoints, logs, plots)")
    ap.add_argument("--crop", type=int, default=d.crop)
    ap.add_argument("--crops-per-tile", type=int, default=d.crops_per_tile)
    ap.add_argument("--epochs", type=int, default=d.epochs)
    ap.add_argument("--batch-size", type=int, default=d.batch_size)
    ap.add_argument("--workers", type=int, default=d.workers)
    ap.add_argument("--seed", type=int, default=d.seed)
    ap.add_argument("--lr", type=float, default=d.lr)
    ap.add_argument("--alpha", type=float, default=d.alpha, help="Dice weight (paper: 0.0005)")
    ap.add_argument("--pos-weight", type=float, default=None, help="BCE weight of the road class")
    ap.add_argument("--base", type=int, default=d.base)
    ap.add_argument("--depth", type=int, default=d.depth)
    ap.add_argument("--dropout", type=float, default=d.dropout)
    ap.add_argument("--no-augment", action="store_true")
    ap.add_argument("--plateau-factor", type=float, default=d.plateau_factor)
    ap.add_argument("--plateau-patience", type=int, default=d.plateau_patience)
    ap.add_argument("--val-metric", choices=VAL_METRICS, default=d.val_metric, help="keeps best.pt")
    ap.add_argument("--max-steps", type=int, default=0, help="cap on steps per epoch (0: none)")
    ap.add_argument("--device", default=d.device, help="auto, cpu or cuda[:i]")
    ap.add_argument("--resume", action="store_true", help="continue from <out>/last.pt")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: default)")
    ap.add_argument("--evaluate", metavar="CKPT", help="only score CKPT ('shipped': the package's) on "
                    "--eval-split full tiles, or with --synthetic N on N held-out generated scenes")
    ap.add_argument("--eval-split", default="test", choices=("train", "val", "test"))
    ap.add_argument("--compact", nargs=2, metavar=("CKPT", "OUT"),
                    help="only write CKPT's weights as fp16 with its config and history to OUT (for shipping)")
    return ap


def main(argv: Optional[Sequence[str]] = None) -> int:
    """CLI entry point of ``scripts/train_unet``."""
    args = build_parser().parse_args(argv)
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    try:
        if args.compact:
            compact(*args.compact)
            return 0
        if args.evaluate and not args.data and args.synthetic:
            ck = None if args.evaluate == "shipped" else args.evaluate
            res_syn = evaluate_synthetic(ck, args.synthetic, args.synthetic_size, args.seed)
            print(json.dumps(res_syn, indent=1))
            return 0
        if args.evaluate:
            if not args.data:
                raise ValueError("--evaluate needs --data (the Massachusetts Roads folder) or --synthetic N "
                                 "(held-out generated scenes, compared with the controlled pipeline)")
            res = evaluate_tiles(args.evaluate, find_pairs(args.data, args.eval_split))
            print(json.dumps(res, indent=1))
            return 0
        cfg = TrainConfig(
            out=args.out, data=args.data, synthetic=args.synthetic, synthetic_val=args.synthetic_val,
            synthetic_size=args.synthetic_size, label=args.label, crop=args.crop,
            crops_per_tile=args.crops_per_tile, epochs=args.epochs, batch_size=args.batch_size,
            workers=args.workers, seed=args.seed, lr=args.lr, alpha=args.alpha, pos_weight=args.pos_weight,
            base=args.base, depth=args.depth, dropout=args.dropout, augment=not args.no_augment,
            plateau_factor=args.plateau_factor, plateau_patience=args.plateau_patience,
            val_metric=args.val_metric, max_steps=args.max_steps, device=args.device, resume=args.resume,
            progress=not args.no_progress,
        )
        train(cfg)
    except (OSError, ValueError) as exc:
        print(f"train_unet: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
