"""Tests of training (nimblenav.segmentation.unet.train): learning, checkpoints, resume, CLI.

The learning test trains a small U-Net (base 8, depth 3) on 48 generated 128 px road scenes for
6 epochs (~20-40 s on 2 CPU cores) and requires validation road IoU >= 0.5 and at least 0.25
above the untrained network's on held-out scenes.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from torch.utils.data import DataLoader

from nimblenav.segmentation.unet.checkpoint import load_checkpoint, load_model
from nimblenav.segmentation.unet.data import SyntheticRoads, collate_pairs
from nimblenav.segmentation.unet.fast import bf16_supported
from nimblenav.segmentation.unet.infer import Segmenter
from nimblenav.segmentation.unet.metrics import confusion
from nimblenav.segmentation.unet.model import UNet
from nimblenav.segmentation.unet.train import TrainConfig, evaluate, main, train

SMALL = {"synthetic": 48, "synthetic_val": 8, "synthetic_size": 128, "batch_size": 8, "lr": 3e-3,
         "alpha": 0.5, "base": 8, "depth": 3, "dropout": 0.0, "progress": False}


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    cfg = TrainConfig(out=str(out), epochs=6, **SMALL)
    torch.manual_seed(cfg.seed)
    untrained = UNet(base=cfg.base, depth=cfg.depth, dropout=cfg.dropout)
    val = SyntheticRoads(cfg.synthetic_val, cfg.synthetic_size, cfg.seed + 7919)
    before = evaluate(untrained, DataLoader(val, batch_size=8, collate_fn=collate_pairs), torch.device("cpu"))
    history = train(cfg)
    return out, history, before, val


def test_training_raises_road_iou(trained):
    _, history, before, _ = trained
    after = history[-1]["val_iou"]
    assert after >= 0.5, history
    assert after >= before["iou"] + 0.25, (before, history[-1])
    assert history[-1]["train_loss"] < history[0]["train_loss"]


def test_logs_plots_and_best_checkpoint(trained):
    out, history, _, _ = trained
    for name in ("last.pt", "best.pt", "history.csv", "history.json", "loss.png", "iou.png", "dice.png"):
        assert (out / name).is_file(), name
    logged = json.loads((out / "history.json").read_text())
    assert len(logged) == 6 and logged[-1]["epoch"] == 6
    header = (out / "history.csv").read_text().splitlines()[0].split(",")
    assert {"train_loss", "val_loss", "val_iou", "val_dice", "val_breakeven"} <= set(header)
    best = load_checkpoint(str(out / "best.pt"))
    assert best["best_value"] == pytest.approx(max(r["val_iou"] for r in history))


def test_fast_path_masks_match_fp32_on_trained_model(trained):
    out, _, _, val = trained
    model = load_model(str(out / "best.pt"))
    slow = Segmenter(model, tile=128, overlap=64, margin=16, fast=False)
    fast = Segmenter(model, tile=128, overlap=64, margin=16, fast=True)
    ious = []
    for i in range(4):
        img = val.scene(i).image
        ious.append(confusion(fast.predict(img), slow.predict(img)).iou)
    threshold = 0.99 if bf16_supported() else 0.999
    assert min(ious) >= threshold, (fast.description, ious)


def test_resume_equals_uninterrupted(tmp_path):
    tiny = dict(SMALL, synthetic=8, synthetic_val=2, synthetic_size=64, base=4, depth=2, batch_size=4,
                plots=False, dropout=0.1)
    train(TrainConfig(out=str(tmp_path / "a"), epochs=2, **tiny))
    train(TrainConfig(out=str(tmp_path / "b"), epochs=1, **tiny))
    history = train(TrainConfig(out=str(tmp_path / "b"), epochs=2, resume=True, **tiny))
    assert [r["epoch"] for r in history] == [1, 2]
    a = load_checkpoint(str(tmp_path / "a" / "last.pt"))["model_state"]
    b = load_checkpoint(str(tmp_path / "b" / "last.pt"))["model_state"]
    for k in a:
        assert torch.allclose(a[k].float(), b[k].float(), atol=1e-6), k


def test_cli(tmp_path, capsys):
    rc = main(["--synthetic", "4", "--synthetic-val", "1", "--synthetic-size", "32", "--base", "2",
               "--depth", "2", "--epochs", "1", "--batch-size", "2", "--out", str(tmp_path), "--no-progress"])
    assert rc == 0 and (tmp_path / "best.pt").is_file()
    assert main(["--out", str(tmp_path / "x")]) == 2
    assert "--synthetic" in capsys.readouterr().err
    assert main(["--data", str(tmp_path / "nowhere"), "--out", str(tmp_path / "y")]) == 2
    assert np.isfinite(json.loads((tmp_path / "history.json").read_text())[0]["val_loss"])
