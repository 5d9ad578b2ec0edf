"""Tests of tiled inference and the free-space entry point (nimblenav.segmentation.unet.infer)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from torch import nn

from nimblenav.segmentation.unet.checkpoint import CheckpointError, save_checkpoint
from nimblenav.segmentation.unet.data import image_to_tensor
from nimblenav.segmentation.unet.infer import Segmenter, free_space, main
from nimblenav.segmentation.unet.model import UNet


def _model(base=4, depth=2):
    torch.manual_seed(0)
    m = UNet(base=base, depth=depth)
    with torch.no_grad():
        for mod in m.modules():
            if isinstance(mod, nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.1, 0.1)
                mod.running_var.uniform_(0.5, 1.5)
    return m.eval()


def _image(h, w, seed=0):
    return (np.random.default_rng(seed).random((h, w, 3)) * 255).astype(np.uint8)


def test_tiled_equals_whole_image():
    # depth 2, base 4: receptive-field radius ~22 px, so a 24 px margin makes tiling exact
    m = _model()
    img = _image(160, 160)
    with torch.no_grad():
        whole = m(image_to_tensor(img)[None])[0, 0].numpy()
    tiled = Segmenter(m, tile=96, overlap=64, margin=24, fast=False)
    assert np.abs(tiled.predict_logits(img) - whole).max() < 1e-4
    fast32 = Segmenter(m, tile=96, overlap=64, margin=24, fast=True, precision="fp32")
    assert np.abs(fast32.predict_logits(img) - whole).max() < 1e-4
    # too small a margin lets zero-padding artefacts in: the test can fail
    sloppy = Segmenter(m, tile=96, overlap=64, margin=4, fast=False)
    assert np.abs(sloppy.predict_logits(img) - whole).max() > 1e-3


@pytest.mark.parametrize(("h", "w"), [(150, 173), (37, 20), (768 // 4, 1280 // 4)])
def test_any_size(h, w):
    seg = Segmenter(_model(base=2), tile=64, overlap=32, margin=8, fast=False)
    mask = seg.predict(_image(h, w))
    assert mask.shape == (h, w) and mask.dtype == bool
    prob = seg.predict_proba(_image(h, w))
    assert prob.dtype == np.float32 and (prob >= 0).all() and (prob <= 1).all()
    assert np.array_equal(prob > 0.5, mask)


def test_full_size_frames_shape():
    # the map generator's frame sizes; a tiny network keeps it cheap
    seg = Segmenter(_model(base=2, depth=2), tile=256, overlap=64, margin=16, batch_size=4)
    for h, w in ((768, 1280), (1500, 1500)):
        assert seg.predict(_image(h, w)).shape == (h, w)


def test_free_space_from_checkpoint_and_errors(tmp_path):
    m = _model()
    path = tmp_path / "best.pt"
    save_checkpoint(str(path), m)
    img = _image(64, 80)
    mask = free_space(img, str(path), tile=64, overlap=32, margin=8, fast=False)
    expected = Segmenter(m, tile=64, overlap=32, margin=8, fast=False).predict(img)
    assert mask.dtype == bool and np.array_equal(mask, expected)
    assert np.array_equal(free_space(img, m, tile=64, overlap=32, margin=8, fast=False), expected)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        free_space(img, str(tmp_path / "missing.pt"))
    bad = tmp_path / "bad.pt"
    torch.save({"weights": 1}, str(bad))
    with pytest.raises(CheckpointError):
        free_space(img, str(bad))
    with pytest.raises(ValueError, match="BGR uint8"):
        free_space(img[..., 0], m, fast=False)


def test_segmenter_validates_settings():
    m = _model()
    with pytest.raises(ValueError, match="multiple"):
        Segmenter(m, tile=30)
    with pytest.raises(ValueError, match="margin"):
        Segmenter(m, tile=64, overlap=16, margin=8)
    with pytest.raises(ValueError, match="threshold"):
        Segmenter(m, tile=64, overlap=32, margin=8, threshold=1.0)


def test_cli_writes_masks(tmp_path, capsys):
    m = _model()
    ck = tmp_path / "best.pt"
    save_checkpoint(str(ck), m)
    img_path = tmp_path / "frame.png"
    cv2.imwrite(str(img_path), _image(70, 90))
    rc = main([str(img_path), "--checkpoint", str(ck), "--out-dir", str(tmp_path), "--tile", "64",
               "--overlap", "32", "--margin", "8", "--prob", "--precision", "fp32"])
    assert rc == 0
    mask = cv2.imread(str(tmp_path / "frame_road.png"), cv2.IMREAD_GRAYSCALE)
    assert mask.shape == (70, 90) and set(np.unique(mask)) <= {0, 255}
    assert (tmp_path / "frame_prob.png").exists()
    assert main([str(img_path), "--checkpoint", str(tmp_path / "nope.pt")]) == 2
    assert "does not exist" in capsys.readouterr().err
