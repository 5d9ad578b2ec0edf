"""Tests of the losses (nimblenav.segmentation.unet.losses) against hand-computed values."""
from __future__ import annotations

import math

import pytest
import torch

from nimblenav.segmentation.unet.losses import (
    PAPER_ALPHA,
    BCEDiceLoss,
    DiceLoss,
    paper_loss,
    soft_dice_coefficient,
)


def _logit(p: float) -> float:
    return math.log(p / (1 - p))


def test_soft_dice_hand_computed():
    # probabilities 0.8, 0.2, 0.6, 0.4 against target 1, 0, 1, 0
    logits = torch.tensor([_logit(0.8), _logit(0.2), _logit(0.6), _logit(0.4)]).view(1, 1, 2, 2)
    target = torch.tensor([1.0, 0.0, 1.0, 0.0]).view(1, 1, 2, 2)
    inter = 0.8 + 0.6
    expected = (2 * inter + 1) / (2.0 + 2.0 + 1)  # sum p = 2, sum t = 2, smooth 1
    assert float(soft_dice_coefficient(logits, target)) == pytest.approx(expected, rel=1e-5)
    assert float(DiceLoss()(logits, target)) == pytest.approx(1 - expected, rel=1e-5)
    # smooth 0: 2 * 1.4 / 4
    assert float(DiceLoss(smooth=0)(logits, target)) == pytest.approx(1 - 2.8 / 4, rel=1e-5)


def test_bce_dice_hand_computed():
    logits = torch.tensor([_logit(0.8), _logit(0.2), _logit(0.6), _logit(0.4)]).view(1, 1, 2, 2)
    target = torch.tensor([1.0, 0.0, 1.0, 0.0]).view(1, 1, 2, 2)
    bce = -(math.log(0.8) + math.log(0.8) + math.log(0.6) + math.log(0.6)) / 4
    dice = (2 * 1.4 + 1) / 5
    for alpha in (PAPER_ALPHA, 0.5, 1.0):
        got = float(BCEDiceLoss(alpha)(logits, target))
        assert got == pytest.approx(bce + alpha * (1 - dice), rel=1e-5)
    assert BCEDiceLoss().alpha == 0.0005


def test_standard_form_equals_paper_intent():
    # BCE + a(1 - Dice) == (BCE - a * Dice) + a: same value up to a constant, same gradients
    torch.manual_seed(0)
    target = (torch.rand(2, 1, 8, 8) > 0.7).float()
    a = 0.3
    x1 = torch.randn(2, 1, 8, 8, requires_grad=True)
    x2 = x1.detach().clone().requires_grad_(True)
    ours = BCEDiceLoss(a)(x1, target)
    theirs = paper_loss(x2, target, a)
    assert (ours - theirs).item() == pytest.approx(a, abs=1e-6)
    ours.backward()
    theirs.backward()
    assert torch.allclose(x1.grad, x2.grad, atol=1e-7)


def test_perfect_prediction_minimises_and_empty_batch_is_finite():
    target = torch.zeros(1, 1, 4, 4)
    target[..., 1:3, 1:3] = 1
    good = (target * 2 - 1) * 20
    bad = -good
    loss = BCEDiceLoss(1.0)
    assert float(loss(good, target)) < 1e-3 < float(loss(bad, target))
    empty = torch.zeros(1, 1, 4, 4)
    assert math.isfinite(float(DiceLoss()(torch.full((1, 1, 4, 4), -20.0), empty)))
    assert float(DiceLoss()(torch.full((1, 1, 4, 4), -20.0), empty)) == pytest.approx(0.0, abs=1e-6)


def test_pos_weight_raises_road_errors():
    target = torch.ones(1, 1, 2, 2)
    logits = torch.zeros(1, 1, 2, 2)
    plain = float(BCEDiceLoss(0.0)(logits, target))
    weighted = float(BCEDiceLoss(0.0, pos_weight=3.0)(logits, target))
    assert weighted == pytest.approx(3 * plain, rel=1e-6)


def test_shape_mismatch_and_bad_alpha():
    with pytest.raises(ValueError, match="same shape"):
        BCEDiceLoss()(torch.zeros(1, 1, 2, 2), torch.zeros(1, 1, 2, 3))
    with pytest.raises(ValueError):
        BCEDiceLoss(alpha=-1)
