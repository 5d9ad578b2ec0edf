"""Data for the U-Net: Massachusetts Roads from a local copy, synthetic roads, joint augmentation.

Nothing is downloaded. :class:`MassachusettsRoads` reads a local copy in either usual layout:

- Kaggle ("balraj98/massachusetts-roads-dataset"): ``<root>/train/*.tiff`` with labels in
  ``<root>/train_labels/*.tif``, same for ``val`` and ``test``;
- Mnih's original: ``<root>/train/sat/*.tiff`` with labels in ``<root>/train/map/*.tif``
  (split names ``train``, ``valid`` or ``val``, ``test``).

Images are kept in OpenCV's BGR order and scaled to [0, 1]; the checkpoint records that, so
inference feeds the network exactly what it was trained on.

Augmentation follows the paper's Keras settings (the same numbers as the widely copied Keras
U-Net, ``ImageDataGenerator(rotation_range=0.2, width_shift_range=0.05, height_shift_range=0.05,
shear_range=0.05, zoom_range=0.05, horizontal_flip=True, fill_mode='nearest')``). In Keras the
rotation and shear ranges are in **degrees**, so 0.2 is a tiny rotation: that is kept as the
faithful default and exposed as a parameter. Image and mask get the same affine warp (image
bilinear, mask nearest, edges replicated like Keras' ``'nearest'`` fill).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import List, Optional, Sequence, Tuple

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from nimblenav.scenes.roads import make_road_scene

IMAGE_SCALE = 1.0 / 255.0


def image_to_tensor(image: np.ndarray) -> torch.Tensor:
    """BGR uint8 H x W x 3 -> float32 3 x H x W in [0, 1] (the network's input convention)."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(
            f"expected a BGR uint8 H x W x 3 image, got dtype {image.dtype} shape {image.shape}"
        )
    return torch.from_numpy(np.ascontiguousarray(image.transpose(2, 0, 1))).float().mul_(IMAGE_SCALE)


def mask_to_tensor(mask: np.ndarray) -> torch.Tensor:
    """Boolean H x W -> float32 1 x H x W of 0/1."""
    return torch.from_numpy(np.ascontiguousarray(mask, dtype=np.float32))[None]


def tile_starts(length: int, tile: int, overlap: int, multiple: int = 1) -> List[int]:
    """Start offsets of tiles of size ``tile`` covering ``[0, length)`` with at least ``overlap``.

    Starts are spread evenly and rounded down to ``multiple`` (so pooling grids of every tile
    line up with the whole image's); the last tile ends exactly at ``length``, which therefore
    must itself be a multiple of ``multiple`` when ``length > tile``.
    """
    if length <= tile:
        return [0]
    if tile < 1 or overlap < 0 or overlap >= tile:
        raise ValueError(f"tile_starts: need tile >= 1 and 0 <= overlap < tile, got {tile}, {overlap}")
    if (length - tile) % multiple:
        raise ValueError(f"tile_starts: length - tile ({length - tile}) must be a multiple of {multiple}")
    last = length - tile
    n = int(np.ceil((length - overlap) / (tile - overlap)))
    while True:
        # evenly spread, rounded down to the grid; rounding can shrink an overlap, so add a
        # tile until every neighbouring pair overlaps by at least ``overlap``
        starts = sorted({int(round(last * i / (n - 1))) // multiple * multiple for i in range(n)})
        starts[-1] = last
        if all(b - a <= tile - overlap for a, b in zip(starts, starts[1:])):
            return starts
        n += 1


# ------------------------------------------------------------------------------------------
# augmentation


@dataclass
class AugmentParams:
    """Random affine ranges in Keras ImageDataGenerator units (degrees, fractions of the size)."""

    rotation_deg: float = 0.2
    width_shift: float = 0.05
    height_shift: float = 0.05
    shear_deg: float = 0.05
    zoom: float = 0.05
    horizontal_flip: bool = True
    vertical_flip: bool = False


def random_affine(
    image: np.ndarray, mask: np.ndarray, rng: np.random.Generator, params: AugmentParams
) -> Tuple[np.ndarray, np.ndarray]:
    """Warp ``image`` (H x W x C) and ``mask`` (H x W bool) by one random affine, jointly."""
    h, w = mask.shape
    theta = np.deg2rad(rng.uniform(-params.rotation_deg, params.rotation_deg))
    shear = np.deg2rad(rng.uniform(-params.shear_deg, params.shear_deg))
    zx, zy = rng.uniform(1 - params.zoom, 1 + params.zoom, 2)
    tx = rng.uniform(-params.width_shift, params.width_shift) * w
    ty = rng.uniform(-params.height_shift, params.height_shift) * h
    # Keras composes rotation, shift, shear and zoom about the image centre
    rot = np.array([[np.cos(theta), -np.sin(theta), 0], [np.sin(theta), np.cos(theta), 0], [0, 0, 1]])
    shr = np.array([[1, -np.sin(shear), 0], [0, np.cos(shear), 0], [0, 0, 1]])
    zm = np.array([[zx, 0, 0], [0, zy, 0], [0, 0, 1]])
    c = np.array([[1, 0, w / 2], [0, 1, h / 2], [0, 0, 1]])
    ci = np.array([[1, 0, -w / 2], [0, 1, -h / 2], [0, 0, 1]])
    sh = np.array([[1, 0, tx], [0, 1, ty], [0, 0, 1]])
    m = (c @ sh @ rot @ shr @ zm @ ci)[:2]
    image = cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    mask_u8 = cv2.warpAffine(
        mask.astype(np.uint8), m, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE
    )
    if params.horizontal_flip and rng.random() < 0.5:
        image, mask_u8 = image[:, ::-1], mask_u8[:, ::-1]
    if params.vertical_flip and rng.random() < 0.5:
        image, mask_u8 = image[::-1], mask_u8[::-1]
    return np.ascontiguousarray(image), np.ascontiguousarray(mask_u8) > 0


def random_crop(
    image: np.ndarray, mask: np.ndarray, size: int, rng: np.random.Generator
) -> Tuple[np.ndarray, np.ndarray]:
    """A random ``size`` x ``size`` window of image and mask (reflect-padded if the tile is smaller)."""
    h, w = mask.shape
    if h < size or w < size:
        ph, pw = max(0, size - h), max(0, size - w)
        image = cv2.copyMakeBorder(image, 0, ph, 0, pw, cv2.BORDER_REFLECT_101)
        mask = cv2.copyMakeBorder(mask.astype(np.uint8), 0, ph, 0, pw, cv2.BORDER_REFLECT_101) > 0
        h, w = mask.shape
    y, x = int(rng.integers(0, h - size + 1)), int(rng.integers(0, w - size + 1))
    return image[y : y + size, x : x + size], mask[y : y + size, x : x + size]


# ------------------------------------------------------------------------------------------
# datasets

_SPLIT_NAMES = {"train": ("train",), "val": ("val", "valid", "validation"), "test": ("test",)}


def find_pairs(root: str, split: str) -> List[Tuple[str, str]]:
    """(image, label) file pairs of one split of a local Massachusetts Roads copy, matched by stem."""
    if split not in _SPLIT_NAMES:
        raise ValueError(f"Massachusetts Roads: split must be one of {sorted(_SPLIT_NAMES)}, got {split!r}")
    tried = []
    for name in _SPLIT_NAMES[split]:
        for img_dir, lab_dir in (
            (os.path.join(root, name), os.path.join(root, name + "_labels")),
            (os.path.join(root, name, "sat"), os.path.join(root, name, "map")),
        ):
            tried.append(f"{img_dir} + {lab_dir}")
            if not (os.path.isdir(img_dir) and os.path.isdir(lab_dir)):
                continue
            labels = {
                os.path.splitext(f)[0]: os.path.join(lab_dir, f)
                for f in os.listdir(lab_dir) if f.lower().endswith((".tif", ".tiff", ".png"))
            }
            pairs = [
                (os.path.join(img_dir, f), labels[os.path.splitext(f)[0]])
                for f in sorted(os.listdir(img_dir))
                if f.lower().endswith((".tif", ".tiff", ".png")) and os.path.splitext(f)[0] in labels
            ]
            if pairs:
                return pairs
    raise FileNotFoundError(
        f"Massachusetts Roads: no image/label pairs for split {split!r} under {root!r}; looked in "
        + "; ".join(tried)
        + " (images *.tiff, labels *.tif with the same stem; see docs/unet.md)"
    )


def read_pair(image_path: str, label_path: str) -> Tuple[np.ndarray, np.ndarray]:
    """Read one tile (BGR uint8) and its label (bool, road where the label is > 127)."""
    image = cv2.imread(image_path, cv2.IMREAD_COLOR)
    label = cv2.imread(label_path, cv2.IMREAD_GRAYSCALE)
    if image is None:
        raise OSError(f"cannot read image {image_path!r}")
    if label is None:
        raise OSError(f"cannot read label {label_path!r}")
    if image.shape[:2] != label.shape:
        raise ValueError(f"{image_path!r} is {image.shape[:2]} but its label is {label.shape}")
    return image, label > 127


def blank_fraction(image: np.ndarray) -> float:
    """Fraction of no-data pixels (pure white in all planes), common in some Massachusetts tiles."""
    return float(np.count_nonzero((image >= 250).all(axis=2))) / max(1, image.shape[0] * image.shape[1])


class _Base(Dataset):
    def __init__(self, seed: int, augment: Optional[AugmentParams]) -> None:
        self.seed = int(seed)
        self.augment = augment
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Change the random crops and warps for a new epoch (deterministic per epoch and index)."""
        self.epoch = int(epoch)

    def _rng(self, index: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, self.epoch, int(index)])

    def _finish(self, image: np.ndarray, mask: np.ndarray, rng) -> Tuple[torch.Tensor, torch.Tensor]:
        if self.augment is not None:
            image, mask = random_affine(image, mask, rng, self.augment)
        return image_to_tensor(image), mask_to_tensor(mask)


class MassachusettsRoads(_Base):
    """A split of a local Massachusetts Roads copy.

    Args:
        root: folder holding the split folders (see the module docstring).
        split: ``"train"``, ``"val"`` or ``"test"``.
        mode: ``"crop"``: ``crops_per_tile`` random ``size`` crops per tile per epoch (training);
            ``"tile"``: every tile cut into a fixed overlapping grid of ``size`` windows
            (evaluation; 1500 px with size 512 gives 3 x 3 windows).
        size: crop / window side (the paper: 512).
        augment: the joint random affine (None disables it).
        max_blank: crops with more no-data (white) than this fraction are re-drawn (up to 10
            times); the usual practice is to drop tiles with > 25 % missing.
    """

    def __init__(
        self,
        root: str,
        split: str = "train",
        mode: str = "crop",
        size: int = 512,
        crops_per_tile: int = 1,
        augment: Optional[AugmentParams] = None,
        max_blank: float = 0.25,
        overlap: int = 0,
        seed: int = 0,
    ) -> None:
        super().__init__(seed, augment)
        if mode not in ("crop", "tile"):
            raise ValueError(f"MassachusettsRoads: mode must be 'crop' or 'tile', got {mode!r}")
        self.pairs = find_pairs(root, split)
        self.mode, self.size, self.crops_per_tile, self.max_blank = mode, int(size), int(crops_per_tile), max_blank
        self.windows: List[Tuple[int, int, int]] = []
        if mode == "tile":
            for i, (img_path, _) in enumerate(self.pairs):
                h, w = _image_size(img_path)
                for y in tile_starts(h, size, overlap):
                    for x in tile_starts(w, size, overlap):
                        self.windows.append((i, y, x))

    def __len__(self) -> int:
        return len(self.windows) if self.mode == "tile" else len(self.pairs) * self.crops_per_tile

    def __getitem__(self, index: int) -> Tuple[torch.Tensor, torch.Tensor]:
        rng = self._rng(index)
        if self.mode == "tile":
            i, y, x = self.windows[index]
            image, mask = read_pair(*self.pairs[i])
            s = self.size
            image, mask = random_crop(image[y : y + s, x : x + s], mask[y : y + s, x : x + s], s, rng)
            return self._finish(image, mask, rng)
        image, mask = read_pair(*self.pairs[index % len(self.pairs)])
        for _ in range(10):
            ci, cm = random_crop(image, mask, self.size, rng)
            if blank_fraction(ci) <= self.max_blank:
                break
        return self._finish(ci, cm, rng)


def _image_size(path: str) -> Tuple[int, int]:
    image = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise OSError(f"cannot read image {path!r}")
    return int(image.shape[0]), int(image.shape[1])


class SyntheticRoads(_Base):
    """Generated road scenes (:func:`nimblenav.scenes.roads.make_road_scene`), deterministic by index.

    Args:
        length: number of scenes; scene ``i`` uses seed ``seed * 1_000_003 + i``.
        size: scene side in pixels (1 m/px).
        label: ``"road"`` (road surface) or ``"centerline"`` (Mnih-style 7 px label).
        cache: keep generated scenes in memory (the generator is not free at 512 px).
    """

    def __init__(
        self,
        length: int,
        size: int = 256,
        seed: int = 0,
        label: str = "road",
        augment: Optional[AugmentParams] = None,
        cache: bool = True,
        scene_kwargs: Optional[dict] = None,
    ) -> None:
        super().__init__(seed, augment)
        if label not in ("road", "centerline"):
            raise ValueError(f"SyntheticRoads: label must be 'road' or 'centerline', got {label!r}")
        if length < 1:
            raise ValueError(f"SyntheticRoads: length must be >= 1, got {length}")
        self.length, self.size, self.label = int(length), int(size), label
        self.scene_kwargs = dict(scene_kwargs or {})
        self._cache: Optional[dict] = {} if cache else None

    def __len__(self) -> int:
        return self.length

    def scene(self, index: int):
        """The generated scene behind item ``index``."""
        if self._cache is not None and index in self._cache:
            return self._cache[index]
        sc = make_road_scene(self.size, self.size, seed=self.seed * 1_000_003 + int(index), **self.scene_kwargs)
        if self._cache is not None:
            self._cache[index] = sc
        return sc

    def __getitem__(self, index: int) -> Tuple[torch.Tensor, torch.Tensor]:
        if not 0 <= index < self.length:
            raise IndexError(index)
        sc = self.scene(index)
        return self._finish(sc.image, getattr(sc, self.label), self._rng(index))


def collate_pairs(batch: Sequence[Tuple[torch.Tensor, torch.Tensor]]) -> Tuple[torch.Tensor, torch.Tensor]:
    """Stack (image, mask) pairs into two batch tensors."""
    images, masks = zip(*batch)
    return torch.stack(images), torch.stack(masks)

