"""Tests of the metrics (nimblenav.segmentation.unet.metrics) on hand-computed small cases."""
from __future__ import annotations

import numpy as np
import pytest

from nimblenav.segmentation.unet.metrics import (
    Confusion,
    RelaxedBreakeven,
    confusion,
    dice_f1,
    mean_iou,
    pixel_accuracy,
    relaxed_breakeven,
    relaxed_precision_recall,
    road_iou,
)

# 4 x 4: truth has 4 road pixels, prediction 5, they share 3
T = np.zeros((4, 4), bool)
T[0, :] = True
P = np.zeros((4, 4), bool)
P[0, :3] = True
P[1, 0] = True
P[3, 3] = True


def test_confusion_and_pixel_metrics_hand_computed():
    c = confusion(P, T)
    assert (c.tp, c.fp, c.fn, c.tn) == (3, 2, 1, 10)
    assert road_iou(P, T) == pytest.approx(3 / 6)
    assert dice_f1(P, T) == pytest.approx(6 / 9)
    assert pixel_accuracy(P, T) == pytest.approx(13 / 16)
    bg_iou = 10 / 13
    assert mean_iou(P, T) == pytest.approx((0.5 + bg_iou) / 2)
    assert c.precision == pytest.approx(3 / 5) and c.recall == pytest.approx(3 / 4)
    # Dice = 2 IoU / (1 + IoU) for one class
    assert c.dice == pytest.approx(2 * c.iou / (1 + c.iou))


def test_confusion_pools_and_empty_conventions():
    pooled = confusion(P, T) + confusion(T, T)
    assert (pooled.tp, pooled.fp, pooled.fn, pooled.tn) == (7, 2, 1, 22)
    empty = np.zeros((3, 3), bool)
    assert road_iou(empty, empty) == 1.0 and dice_f1(empty, empty) == 1.0
    assert Confusion().accuracy == 1.0
    with pytest.raises(ValueError, match="differ"):
        confusion(P, T[:3])
    with pytest.raises(ValueError, match="2-D"):
        confusion(P[None], T[None])


def test_relaxed_precision_recall_hand_computed():
    # truth: a vertical line at x = 5 in a 11 x 11 image; prediction: a line at x = 8 (3 px off)
    # plus one pixel far away
    t = np.zeros((11, 11), bool)
    t[:, 5] = True
    p = np.zeros((11, 11), bool)
    p[2:9, 8] = True
    p[0, 0] = True
    prec, rec = relaxed_precision_recall(p, t, rho=3)
    assert prec == pytest.approx(7 / 8)  # the far pixel (5 px away) is wrong
    # truth rows within 3 px (Chebyshev) of a predicted pixel: rows 0..10 -> all 11 ...
    # prediction spans rows 2..8, so truth rows -1..11 are covered: all found
    assert rec == pytest.approx(11 / 11)
    prec2, rec2 = relaxed_precision_recall(p, t, rho=2)  # 3 px off is now too far
    assert prec2 == pytest.approx(0.0) and rec2 == pytest.approx(0.0)
    prec0, rec0 = relaxed_precision_recall(t, t, rho=0)
    assert prec0 == rec0 == 1.0


def test_relaxed_disk_vs_square():
    t = np.zeros((9, 9), bool)
    t[4, 4] = True
    p = np.zeros((9, 9), bool)
    p[7, 7] = True  # Chebyshev 3, Euclidean 4.24
    assert relaxed_precision_recall(p, t, 3, "square") == (1.0, 1.0)
    assert relaxed_precision_recall(p, t, 3, "disk") == (0.0, 0.0)


def test_breakeven_hand_computed():
    # truth: column 2 of a 5 x 8 image (5 px). prob: 0.9 on the true column, 0.6 on a column
    # 5 px away (false at rho=3), 0.3 on the rest of column 5 where truth is also ... none.
    t = np.zeros((5, 8), bool)
    t[:, 2] = True
    prob = np.zeros((5, 8), np.float32)
    prob[:, 2] = 0.9
    prob[:, 7] = 0.6
    be = relaxed_breakeven(prob, t, rho=3)
    # at thresholds in (0.6, 0.9]: P = 1, R = 1 -> breakeven 1
    assert be.value == pytest.approx(1.0)
    assert 0.6 < be.threshold <= 0.9
    # a map that only finds half the road with no false positives: P = 1, R at most 3/5 ... then
    # lowering the threshold adds false positives: sweep finds the crossing point
    prob2 = np.zeros((5, 8), np.float32)
    prob2[:2, 2] = 0.9  # rows 0-1: with rho 3, truth rows 0..4 all within 3 rows -> R = 1
    be2 = relaxed_breakeven(prob2, t, rho=3)
    assert be2.precision == pytest.approx(1.0) and be2.recall == pytest.approx(1.0)
    prob3 = np.zeros((10, 8), np.float32)
    t3 = np.zeros((10, 8), bool)
    t3[:, 2] = True
    prob3[:2, 2] = 0.9  # covers truth rows 0..4 of 10 -> R = 0.5, P = 1
    prob3[:, 7] = 0.4  # lower threshold: all 10 false pixels, R unchanged
    be3 = relaxed_breakeven(prob3, t3, rho=3)
    # levels above 0.4: P 1, R 0.5 (|d| 0.5); at <= 0.4: P 2/12, R 0.5 (|d| 0.33) -> the latter
    assert be3.recall == pytest.approx(0.5)
    assert be3.precision == pytest.approx(2 / 12)
    assert be3.value == pytest.approx((0.5 + 2 / 12) / 2)


def test_breakeven_histogram_matches_direct_sweep():
    rng = np.random.default_rng(0)
    t = np.zeros((40, 40), bool)
    t[10:13, :] = True
    t[:, 25:28] = True
    prob = np.clip(t * 0.6 + rng.random((40, 40)) * 0.5, 0, 1).astype(np.float32)
    acc = RelaxedBreakeven(rho=3, levels=64)
    acc.update(prob, t)
    th, p, r = acc.curve()
    for k in (5, 20, 40, 60):
        pred = prob >= th[k] if k < len(th) else None
        if pred is None:
            continue
        dp, dr = relaxed_precision_recall(pred, t, rho=3)
        assert p[k] == pytest.approx(dp) and r[k] == pytest.approx(dr)


def test_breakeven_pools_images_and_rejects_bad_input():
    t = np.zeros((6, 6), bool)
    t[:, 1] = True
    acc = RelaxedBreakeven()
    acc.update(t.astype(np.float32), t)
    acc.update(t.astype(np.float32), t)
    assert acc.truth == 12 and acc.result().value == pytest.approx(1.0)
    with pytest.raises(ValueError):
        RelaxedBreakeven().result()
    with pytest.raises(ValueError, match="NaN"):
        acc.update(np.full((6, 6), np.nan, np.float32), t)


def test_breakeven_skips_degenerate_zero_point():
    # the most confident pixels are wrong (P = R = 0 at high thresholds); the real crossing is lower
    t = np.zeros((20, 20), bool)
    t[:, 3] = True
    prob = np.zeros((20, 20), np.float32)
    prob[:, 15] = 0.9  # far from the truth
    prob[:, 3] = 0.5
    be = relaxed_breakeven(prob, t, rho=3)
    # thresholds <= 0.5: P = 20 / 40, R = 1 -> |d| 0.5 is the only non-degenerate choice
    assert be.precision == pytest.approx(0.5) and be.recall == pytest.approx(1.0)
    assert be.value == pytest.approx(0.75)
