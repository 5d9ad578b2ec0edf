"""Segmentation metrics, with the averaging stated (the paper mixes them up; see DESIGN errata).

- Pixel metrics from one confusion matrix (:class:`Confusion`): **road-class** IoU, Dice/F1,
  precision, recall, pixel accuracy and the **two-class mean IoU** (road and background
  averaged; the paper's "mean IoU 63.25 %" is most likely this one). Accumulating a
  :class:`Confusion` over many images gives micro-averaged (pooled-pixel) figures.
- Mnih's **relaxed precision/recall breakeven** (slack rho = 3 px, the dataset authors' metric;
  Mnih's best on Massachusetts Roads is 0.9006): a predicted road pixel counts as correct when
  a ground-truth road pixel lies within rho px, a ground-truth pixel counts as found when a
  predicted pixel lies within rho px; the threshold is swept and the point where precision and
  recall meet is reported. As in Saito's reimplementation (``mitmul/ssai-cnn``) the
  neighbourhood is a (2 rho + 1)^2 square (Chebyshev distance) by default, the threshold sweep
  has 1024 levels and the breakeven is taken at ``argmin |P - R|`` (skipping the degenerate
  P = R = 0 levels); counts are pooled over all images given.

Conventions for empty cases: IoU / Dice of two empty masks is 1 (nothing to find, nothing
wrongly found); precision with no positive prediction is 1; recall with no positive truth is 1.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Tuple

import cv2
import numpy as np

MNIH_RHO = 3
SAITO_LEVELS = 1024


def _as_bool(a: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(a)
    if a.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D H x W mask, got shape {a.shape}")
    return a.astype(bool, copy=False)


def _ratio(num: float, den: float, empty: float = 1.0) -> float:
    return float(num) / float(den) if den else empty


@dataclass
class Confusion:
    """Pixel counts of a binary segmentation (road = positive). Add them to pool images."""

    tp: int = 0
    fp: int = 0
    fn: int = 0
    tn: int = 0

    def __add__(self, other: Confusion) -> Confusion:
        return Confusion(self.tp + other.tp, self.fp + other.fp, self.fn + other.fn, self.tn + other.tn)

    @property
    def iou(self) -> float:
        """Road-class IoU (Jaccard) ``tp / (tp + fp + fn)``."""
        return _ratio(self.tp, self.tp + self.fp + self.fn)

    @property
    def background_iou(self) -> float:
        """Background-class IoU ``tn / (tn + fp + fn)``."""
        return _ratio(self.tn, self.tn + self.fp + self.fn)

    @property
    def mean_iou(self) -> float:
        """Mean of road and background IoU (two-class mIoU)."""
        return 0.5 * (self.iou + self.background_iou)

    @property
    def dice(self) -> float:
        """Road-class Dice = F1 ``2 tp / (2 tp + fp + fn)``."""
        return _ratio(2 * self.tp, 2 * self.tp + self.fp + self.fn)

    f1 = dice

    @property
    def precision(self) -> float:
        return _ratio(self.tp, self.tp + self.fp)

    @property
    def recall(self) -> float:
        return _ratio(self.tp, self.tp + self.fn)

    @property
    def accuracy(self) -> float:
        """Pixel accuracy over both classes."""
        return _ratio(self.tp + self.tn, self.tp + self.tn + self.fp + self.fn)


def confusion(pred: np.ndarray, target: np.ndarray) -> Confusion:
    """Confusion counts of a boolean prediction against a boolean ground truth (same H x W)."""
    p, t = _as_bool(pred, "pred"), _as_bool(target, "target")
    if p.shape != t.shape:
        raise ValueError(f"confusion: pred {p.shape} and target {t.shape} differ in shape")
    tp = int(np.count_nonzero(p & t))
    fp = int(np.count_nonzero(p)) - tp
    fn = int(np.count_nonzero(t)) - tp
    return Confusion(tp, fp, fn, p.size - tp - fp - fn)


def road_iou(pred: np.ndarray, target: np.ndarray) -> float:
    """Road-class IoU of one image."""
    return confusion(pred, target).iou


def dice_f1(pred: np.ndarray, target: np.ndarray) -> float:
    """Road-class Dice / F1 of one image."""
    return confusion(pred, target).dice


def pixel_accuracy(pred: np.ndarray, target: np.ndarray) -> float:
    """Fraction of pixels labelled correctly (both classes)."""
    return confusion(pred, target).accuracy


def mean_iou(pred: np.ndarray, target: np.ndarray) -> float:
    """Two-class mean IoU (road and background) of one image."""
    return confusion(pred, target).mean_iou


def _slack_kernel(rho: int, shape: str) -> np.ndarray:
    if rho < 0:
        raise ValueError(f"relaxed metrics: rho must be >= 0, got {rho}")
    size = 2 * int(rho) + 1
    if shape == "square":
        return np.ones((size, size), np.uint8)
    if shape == "disk":
        yy, xx = np.mgrid[-rho : rho + 1, -rho : rho + 1]
        return (xx * xx + yy * yy <= rho * rho).astype(np.uint8)
    raise ValueError(f"relaxed metrics: shape must be 'square' or 'disk', got {shape!r}")


def relaxed_precision_recall(
    pred: np.ndarray, target: np.ndarray, rho: int = MNIH_RHO, shape: str = "square"
) -> Tuple[float, float]:
    """Mnih's relaxed precision and recall of one boolean prediction (slack ``rho`` px)."""
    p, t = _as_bool(pred, "pred"), _as_bool(target, "target")
    if p.shape != t.shape:
        raise ValueError(f"relaxed_precision_recall: pred {p.shape} and target {t.shape} differ")
    k = _slack_kernel(rho, shape)
    t_near = cv2.dilate(t.astype(np.uint8), k) > 0
    p_near = cv2.dilate(p.astype(np.uint8), k) > 0
    return (
        _ratio(np.count_nonzero(p & t_near), np.count_nonzero(p)),
        _ratio(np.count_nonzero(t & p_near), np.count_nonzero(t)),
    )


@dataclass
class Breakeven:
    """Result of the relaxed breakeven: value ``(P + R) / 2`` where ``|P - R|`` is smallest."""

    value: float
    threshold: float
    precision: float
    recall: float


class RelaxedBreakeven:
    """Accumulates Mnih's relaxed P/R over images for every threshold at once.

    Why this is exact and fast: a probability map quantised to ``levels`` bins predicts road at
    level ``k`` where ``bin >= k``. Relaxed precision needs, per level, the predicted pixels
    that fall inside the dilated truth: a histogram of the bins inside it. Relaxed recall needs
    the truth pixels within rho of a prediction, and dilating a thresholded map equals
    thresholding the max-filtered map, so it is a histogram of the max-filtered bins over the
    truth. Reverse cumulative sums give every level in one pass.
    """

    def __init__(self, rho: int = MNIH_RHO, levels: int = SAITO_LEVELS, shape: str = "square") -> None:
        if not 2 <= levels <= 65535:
            raise ValueError(f"RelaxedBreakeven: levels must be in [2, 65535], got {levels}")
        self.kernel = _slack_kernel(rho, shape)
        self.levels = int(levels)
        self.pred = np.zeros(levels, np.int64)
        self.pred_near_truth = np.zeros(levels, np.int64)
        self.truth_found = np.zeros(levels, np.int64)
        self.truth = 0

    def update(self, prob: np.ndarray, target: np.ndarray) -> None:
        """Add one image: ``prob`` road probabilities in [0, 1] (H x W), ``target`` boolean truth."""
        prob = np.asarray(prob, dtype=np.float32)
        t = _as_bool(target, "target")
        if prob.shape != t.shape:
            raise ValueError(f"RelaxedBreakeven.update: prob {prob.shape} and target {t.shape} differ")
        if not np.isfinite(prob).all():
            raise ValueError("RelaxedBreakeven.update: prob contains NaN or inf")
        bins = np.clip((prob * self.levels).astype(np.int64), 0, self.levels - 1).astype(np.uint16)
        t_near = cv2.dilate(t.astype(np.uint8), self.kernel) > 0
        b_max = cv2.dilate(bins, self.kernel)
        n = self.levels
        self.pred += np.bincount(bins.ravel(), minlength=n)
        self.pred_near_truth += np.bincount(bins[t_near], minlength=n)
        self.truth_found += np.bincount(b_max[t], minlength=n)
        self.truth += int(np.count_nonzero(t))

    def curve(self) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Thresholds, relaxed precision and relaxed recall for levels whose prediction is non-empty."""
        rc = lambda a: np.cumsum(a[::-1])[::-1]  # noqa: E731  (count with bin >= k)
        pred, near, found = rc(self.pred), rc(self.pred_near_truth), rc(self.truth_found)
        keep = pred > 0
        keep[0] = False  # level 0 would be "everything is road", not a threshold of the map
        thresholds = np.arange(self.levels, dtype=np.float64)[keep] / self.levels
        precision = near[keep] / pred[keep]
        recall = found[keep] / self.truth if self.truth else np.ones(int(keep.sum()))
        return thresholds, precision, recall

    def result(self) -> Breakeven:
        """The breakeven point over everything added so far."""
        if not self.pred.any():
            raise ValueError("RelaxedBreakeven.result: no image was added")
        th, p, r = self.curve()
        if not len(th):  # every probability below 1 / levels: nothing is ever predicted
            return Breakeven(0.0, 1.0 / self.levels, 1.0, 0.0 if self.truth else 1.0)
        # P = R = 0 (only wrong pixels predicted) is a degenerate "meeting point" that
        # argmin |P - R| would pick at high thresholds of a poor model: skip it when any other
        # level exists; among equal gaps prefer the higher value
        hit = (p > 0) | (r > 0)
        if hit.any():
            th, p, r = th[hit], p[hit], r[hit]
        i = int(np.lexsort((-(p + r), np.abs(p - r)))[0])
        return Breakeven(float((p[i] + r[i]) / 2), float(th[i]), float(p[i]), float(r[i]))


def relaxed_breakeven(
    prob: np.ndarray, target: np.ndarray, rho: int = MNIH_RHO, levels: int = SAITO_LEVELS, shape: str = "square"
) -> Breakeven:
    """Relaxed precision/recall breakeven of one probability map (see :class:`RelaxedBreakeven`)."""
    acc = RelaxedBreakeven(rho, levels, shape)
    acc.update(prob, target)
    return acc.result()
