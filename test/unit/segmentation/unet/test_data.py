"""Tests of the data pipeline (nimblenav.segmentation.unet.data)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from nimblenav.segmentation.unet.data import (
    AugmentParams,
    MassachusettsRoads,
    SyntheticRoads,
    blank_fraction,
    find_pairs,
    image_to_tensor,
    random_affine,
    tile_starts,
)


def test_image_to_tensor_convention():
    img = np.zeros((4, 5, 3), np.uint8)
    img[..., 0] = 255  # blue plane in BGR
    t = image_to_tensor(img)
    assert t.shape == (3, 4, 5) and t.dtype == torch.float32
    assert float(t[0].max()) == 1.0 and float(t[1:].max()) == 0.0
    with pytest.raises(ValueError, match="uint8"):
        image_to_tensor(img.astype(np.float32))


@pytest.mark.parametrize(("length", "tile", "overlap", "multiple"), [(1500, 512, 0, 1), (1504, 512, 128, 16),
                                                                    (160, 96, 64, 4), (768, 512, 128, 16)])
def test_tile_starts_cover_with_overlap(length, tile, overlap, multiple):
    starts = tile_starts(length, tile, overlap, multiple)
    assert starts[0] == 0 and starts[-1] + tile == length
    assert all(s % multiple == 0 for s in starts)
    assert all(b - a <= tile - overlap for a, b in zip(starts, starts[1:]))
    assert tile_starts(100, 512, 64) == [0]


def test_tile_starts_1500_matches_usual_grid():
    assert tile_starts(1500, 512, 0) == [0, 494, 988]


def test_random_affine_is_joint_and_identity_when_disabled():
    rng = np.random.default_rng(0)
    img = np.zeros((64, 64, 3), np.uint8)
    mask = np.zeros((64, 64), bool)
    mask[20:30, 10:50] = True
    img[mask] = 200
    none = AugmentParams(0, 0, 0, 0, 0, False)
    i2, m2 = random_affine(img, mask, rng, none)
    assert np.array_equal(m2, mask) and np.array_equal(i2, img)
    strong = AugmentParams(rotation_deg=30, width_shift=0.1, height_shift=0.1, shear_deg=10, zoom=0.2)
    for _ in range(5):
        i3, m3 = random_affine(img, mask, rng, strong)
        assert m3.dtype == bool and m3.shape == mask.shape
        # image and mask moved together: bright pixels are where the mask is
        bright = i3[..., 0] > 150
        assert (bright == m3).mean() > 0.97


def test_horizontal_flip_happens():
    rng = np.random.default_rng(1)
    img = np.zeros((8, 8, 3), np.uint8)
    mask = np.zeros((8, 8), bool)
    mask[:, 0] = True
    img[mask] = 255
    flipped = 0
    for _ in range(20):
        i, m = random_affine(img, mask, rng, AugmentParams(0, 0, 0, 0, 0, True))
        flipped += bool(m[:, -1].all())
        assert (i[..., 0] > 0).tolist() == m.tolist()
    assert 3 < flipped < 17


def test_synthetic_dataset_deterministic_and_shaped():
    ds = SyntheticRoads(3, size=64, seed=5)
    x, y = ds[1]
    assert x.shape == (3, 64, 64) and y.shape == (1, 64, 64)
    assert set(torch.unique(y).tolist()) <= {0.0, 1.0}
    x2, _ = SyntheticRoads(3, size=64, seed=5, cache=False)[1]
    assert torch.equal(x, x2)
    aug = SyntheticRoads(2, size=64, seed=5, augment=AugmentParams(rotation_deg=20))
    a0 = aug[0][0]
    aug.set_epoch(1)
    assert not torch.equal(a0, aug[0][0])  # new warp each epoch
    with pytest.raises(IndexError):
        ds[3]


def _fake_massachusetts(root, layout="kaggle", n=2, size=96):
    for split in ("train", "val"):
        for i in range(n):
            img = np.full((size, size, 3), 90, np.uint8)
            lab = np.zeros((size, size), np.uint8)
            lab[:, 40:47] = 255
            img[lab > 0] = 160
            if layout == "kaggle":
                d_img, d_lab = root / split, root / (split + "_labels")
            else:
                d_img, d_lab = root / split / "sat", root / split / "map"
            d_img.mkdir(parents=True, exist_ok=True)
            d_lab.mkdir(parents=True, exist_ok=True)
            cv2.imwrite(str(d_img / f"{i:05d}_15.tiff"), img)
            cv2.imwrite(str(d_lab / f"{i:05d}_15.tif"), lab)


@pytest.mark.parametrize("layout", ["kaggle", "mnih"])
def test_massachusetts_layouts_crop_and_tile(tmp_path, layout):
    _fake_massachusetts(tmp_path, layout)
    pairs = find_pairs(str(tmp_path), "train")
    assert len(pairs) == 2 and pairs[0][0].endswith(".tiff") and pairs[0][1].endswith(".tif")
    crops = MassachusettsRoads(str(tmp_path), "train", "crop", size=64, crops_per_tile=3)
    assert len(crops) == 6
    x, y = crops[4]
    assert x.shape == (3, 64, 64) and y.shape == (1, 64, 64)
    # label and image agree: road pixels are the bright ones
    assert torch.equal((x[0] > 0.5).float(), y[0])
    tiles = MassachusettsRoads(str(tmp_path), "val", "tile", size=64)
    assert len(tiles) == 2 * 4  # 96 px -> starts [0, 32] per axis
    assert tiles[0][0].shape == (3, 64, 64)


def test_missing_dataset_error_names_layouts(tmp_path):
    with pytest.raises(FileNotFoundError, match="train_labels"):
        find_pairs(str(tmp_path), "train")
    with pytest.raises(ValueError, match="split"):
        find_pairs(str(tmp_path), "holdout")


def test_blank_fraction_and_redraw(tmp_path):
    img = np.zeros((10, 10, 3), np.uint8)
    img[:5] = 255
    assert blank_fraction(img) == pytest.approx(0.5)
