"""The checkpoint that ships with NimbleNav: it loads, it maps held-out generated road scenes, it fails clearly."""
from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from nimblenav.segmentation import unet
from nimblenav.segmentation.unet import SHIPPED_CHECKPOINT, checkpoint
from nimblenav.segmentation.unet.checkpoint import CheckpointError, load_checkpoint, load_model, resolve_checkpoint
from nimblenav.segmentation.unet.data import SyntheticRoads
from nimblenav.segmentation.unet.infer import free_space
from nimblenav.segmentation.unet.metrics import confusion
from nimblenav.segmentation.unet.train import TEST_SEED_OFFSET

#: docs/unet.md: the run's seed. Scenes with seed TRAIN_SEED + TEST_SEED_OFFSET were never trained on.
TRAIN_SEED = 20
#: pooled road IoU the shipped checkpoint must keep on these held-out scenes (it measured 0.8+ on 32 of them)
MIN_HELD_OUT_IOU = 0.75


def test_shipped_checkpoint_is_small_fp16_and_self_describing():
    assert os.path.isfile(SHIPPED_CHECKPOINT)
    assert os.path.getsize(SHIPPED_CHECKPOINT) < 5e6
    payload = load_checkpoint(SHIPPED_CHECKPOINT)
    assert payload["weights_dtype"] == "float16"
    assert payload["model_config"]["base"] == 8 and payload["model_config"]["depth"] == 4
    assert "never a real aerial photograph" in payload["trained_on"]
    assert payload["train_config"]["seed"] == TRAIN_SEED
    model = load_model(SHIPPED_CHECKPOINT)
    assert all(p.dtype == torch.float32 for p in model.parameters())  # cast back on load
    assert resolve_checkpoint(None) == resolve_checkpoint("") == SHIPPED_CHECKPOINT


def test_shipped_checkpoint_maps_held_out_road_scenes():
    scenes = SyntheticRoads(3, 160, TRAIN_SEED + TEST_SEED_OFFSET)
    conf = None
    for i in range(len(scenes)):
        sc = scenes.scene(i)
        mask = free_space(sc.image, engine="torch-fp32")  # no checkpoint named: the shipped one
        assert mask.shape == sc.road.shape and mask.dtype == bool
        c = confusion(mask, sc.road)
        conf = c if conf is None else conf + c
    assert conf is not None and conf.iou > MIN_HELD_OUT_IOU, conf


def test_missing_or_corrupt_checkpoint_gives_a_clear_error(tmp_path, monkeypatch):
    image = np.zeros((32, 32, 3), np.uint8)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        free_space(image, str(tmp_path / "nope.pt"))
    corrupt = tmp_path / "corrupt.pt"
    with open(SHIPPED_CHECKPOINT, "rb") as f:
        corrupt.write_bytes(f.read()[:5000])  # a truncated download
    with pytest.raises(CheckpointError, match="cannot be read"):
        free_space(image, str(corrupt))
    monkeypatch.setattr(unet, "SHIPPED_CHECKPOINT", str(tmp_path / "gone.pt"))
    monkeypatch.setattr(checkpoint, "SHIPPED_CHECKPOINT", str(tmp_path / "gone.pt"))
    with pytest.raises(FileNotFoundError, match="shipped U-Net checkpoint .* is missing"):
        resolve_checkpoint(None)
