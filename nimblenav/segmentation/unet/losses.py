"""Training losses on logits: plain Dice loss and the paper's BCE + Dice mix.

The paper (eqs. 16-18) writes its loss as ``BCE - alpha * Dice`` with BCE printed without its
minus sign. Its intent is clear: minimise the cross-entropy and *reward* overlap. The standard
minimising form used here is

    L = BCE + alpha * (1 - Dice)

which differs from ``BCE - alpha * Dice`` by the constant ``alpha``: same minimiser, same
gradients (the tests check both). ``alpha`` defaults to the paper's 0.0005.

Dice is the soft Dice coefficient on sigmoid probabilities, pooled over the whole batch (as
segmentation_models_pytorch does), so a batch of crops that happen to hold no road gives a finite
loss instead of 0/0; ``smooth`` keeps it defined when the batch has no positives at all.
"""
from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812  (the usual torch alias)

PAPER_ALPHA = 0.0005


def _check(logits: torch.Tensor, target: torch.Tensor) -> None:
    if logits.shape != target.shape:
        raise ValueError(
            f"loss: logits {tuple(logits.shape)} and target {tuple(target.shape)} must have the same shape"
        )


def soft_dice_coefficient(logits: torch.Tensor, target: torch.Tensor, smooth: float = 1.0) -> torch.Tensor:
    """Soft Dice ``(2 sum(p t) + s) / (sum p + sum t + s)`` with ``p = sigmoid(logits)``, batch-pooled."""
    _check(logits, target)
    p = torch.sigmoid(logits.float())
    t = target.float()
    inter = (p * t).sum()
    return (2.0 * inter + smooth) / (p.sum() + t.sum() + smooth)


class DiceLoss(nn.Module):
    """``1 - soft Dice`` on logits."""

    def __init__(self, smooth: float = 1.0) -> None:
        super().__init__()
        if smooth < 0:
            raise ValueError(f"DiceLoss: smooth must be >= 0, got {smooth}")
        self.smooth = smooth

    def forward(self, logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        return 1.0 - soft_dice_coefficient(logits, target, self.smooth)


class BCEDiceLoss(nn.Module):
    """``BCE(logits, target) + alpha * (1 - soft Dice)``: the paper's loss in minimising form.

    Args:
        alpha: weight of the Dice term (the paper: 0.0005).
        smooth: Dice smoothing constant.
        pos_weight: optional BCE weight of the road class (Massachusetts is ~5 % road).
    """

    def __init__(self, alpha: float = PAPER_ALPHA, smooth: float = 1.0, pos_weight: float | None = None) -> None:
        super().__init__()
        if alpha < 0:
            raise ValueError(f"BCEDiceLoss: alpha must be >= 0, got {alpha}")
        self.alpha = float(alpha)
        self.dice = DiceLoss(smooth)
        self.register_buffer(
            "pos_weight", None if pos_weight is None else torch.tensor([float(pos_weight)]), persistent=False
        )

    def forward(self, logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        _check(logits, target)
        bce = F.binary_cross_entropy_with_logits(
            logits.float(), target.float(), pos_weight=self.pos_weight
        )
        return bce + self.alpha * self.dice(logits, target)


def paper_loss(logits: torch.Tensor, target: torch.Tensor, alpha: float = PAPER_ALPHA) -> torch.Tensor:
    """The paper's printed intent, ``BCE - alpha * Dice`` (BCE with its sign restored).

    Kept for the equivalence check: it equals ``BCEDiceLoss(alpha)`` minus ``alpha``.
    """
    bce = F.binary_cross_entropy_with_logits(logits.float(), target.float())
    return bce - alpha * soft_dice_coefficient(logits, target)
