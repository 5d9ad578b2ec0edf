"""Tests of checkpoint save/load (nimblenav.segmentation.unet.checkpoint)."""
from __future__ import annotations

import pytest
import torch

from nimblenav.segmentation.unet.checkpoint import CheckpointError, load_checkpoint, load_model, save_checkpoint
from nimblenav.segmentation.unet.model import UNet


def test_round_trip_identical_outputs(tmp_path):
    torch.manual_seed(0)
    m = UNet(base=4, depth=2, dropout=0.0)
    with torch.no_grad():  # non-trivial BN statistics
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.2, 0.2)
                mod.running_var.uniform_(0.5, 2.0)
    path = tmp_path / "ck.pt"
    save_checkpoint(str(path), m, epoch=3, history=[{"epoch": 1, "val_iou": 0.5}])
    m2 = load_model(str(path))
    assert m2.config == m.config and not m2.training
    x = torch.rand(1, 3, 32, 32)
    m.eval()
    with torch.no_grad():
        assert torch.equal(m(x), m2(x))
    assert load_checkpoint(str(path))["epoch"] == 3
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temp file


def test_missing_file_clear_error(tmp_path):
    with pytest.raises(FileNotFoundError, match="train_unet"):
        load_model(str(tmp_path / "nope.pt"))


def test_foreign_and_corrupt_files(tmp_path):
    foreign = tmp_path / "foreign.pt"
    torch.save({"state_dict": {}}, str(foreign))
    with pytest.raises(CheckpointError, match="not a NimbleNav U-Net checkpoint"):
        load_model(str(foreign))
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"definitely not a zip")
    with pytest.raises(CheckpointError, match="cannot be read"):
        load_model(str(corrupt))


def test_mismatched_weights_named(tmp_path):
    path = tmp_path / "ck.pt"
    save_checkpoint(str(path), UNet(base=4, depth=2))
    payload = torch.load(str(path), weights_only=True)
    payload["model_config"]["base"] = 8  # config says base 8, weights are base 4
    torch.save(payload, str(path))
    with pytest.raises(CheckpointError, match="shape mismatches"):
        load_model(str(path))
    save_checkpoint(str(path), UNet(base=4, depth=2))
    with pytest.raises(CheckpointError, match="base=4"):
        load_model(str(path), expect={"base": 64})
