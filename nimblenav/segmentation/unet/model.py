"""The paper's U-Net (its §III-B): 3x3 convs, batch norm, ReLU, dropout, 2x2 max-pool, 2x2
transposed-conv upsampling with skip connections, a 1x1 conv head; He initialisation.

``base=64, depth=4`` is the paper's 64 -> 1024 network (about 31 M parameters, ~193 GMAC on a
512 x 512 input). ``forward`` returns **logits**: the sigmoid is applied at the output by
:meth:`UNet.predict_proba` and the inference code, and the losses take logits, which is the
numerically stable form of the same model (paper eq. 15; the paper prints the sigmoid as
1/(1 - e^-x), a typo for 1/(1 + e^-x)).
"""
from __future__ import annotations

from typing import Any, Dict, List

import torch
from torch import nn
from torch.nn import functional as F  # noqa: N812  (the usual torch alias)


class DoubleConv(nn.Sequential):
    """(3x3 conv -> batch norm -> ReLU) x 2, then dropout.

    The convs carry no bias when batch norm follows (the norm's shift replaces it); the
    fast path folds each norm back into its conv.
    """

    def __init__(self, in_ch: int, out_ch: int, dropout: float = 0.0, batch_norm: bool = True) -> None:
        layers: List[nn.Module] = []
        for c_in in (in_ch, out_ch):
            layers.append(nn.Conv2d(c_in, out_ch, 3, padding=1, bias=not batch_norm))
            if batch_norm:
                layers.append(nn.BatchNorm2d(out_ch))
            layers.append(nn.ReLU(inplace=True))
        if dropout > 0:
            layers.append(nn.Dropout2d(dropout))
        super().__init__(*layers)


class UNet(nn.Module):
    """U-Net for binary segmentation.

    Args:
        in_channels: input planes (3 for RGB/BGR).
        out_channels: output planes (1: road logit).
        base: filters of the first level; level ``i`` has ``base * 2**i`` (the paper: 64).
        depth: number of 2x2 poolings (the paper: 4, so the bottleneck has ``base * 16``).
        dropout: Dropout2d probability after each double conv (0 disables it).
        batch_norm: batch norm after every 3x3 conv (the paper: yes).

    Any input size works: the input is padded (reflect) to a multiple of ``2**depth`` and the
    output cropped back, so H x W in gives H x W out.
    """

    def __init__(
        self,
        in_channels: int = 3,
        out_channels: int = 1,
        base: int = 64,
        depth: int = 4,
        dropout: float = 0.1,
        batch_norm: bool = True,
    ) -> None:
        super().__init__()
        if base < 1 or depth < 1 or in_channels < 1 or out_channels < 1:
            raise ValueError(
                f"UNet: base, depth, in_channels and out_channels must be >= 1 "
                f"(got base={base}, depth={depth}, in={in_channels}, out={out_channels})"
            )
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"UNet: dropout must be in [0, 1), got {dropout}")
        self.config: Dict[str, Any] = {
            "in_channels": in_channels, "out_channels": out_channels, "base": base,
            "depth": depth, "dropout": dropout, "batch_norm": batch_norm,
        }
        widths = [base * 2**i for i in range(depth + 1)]
        self.down = nn.ModuleList()
        c_in = in_channels
        for wdt in widths[:-1]:
            self.down.append(DoubleConv(c_in, wdt, dropout, batch_norm))
            c_in = wdt
        self.pool = nn.MaxPool2d(2)
        self.bottleneck = DoubleConv(widths[-2], widths[-1], dropout, batch_norm)
        self.up = nn.ModuleList()
        self.up_conv = nn.ModuleList()
        for i in range(depth - 1, -1, -1):
            self.up.append(nn.ConvTranspose2d(widths[i + 1], widths[i], 2, stride=2))
            self.up_conv.append(DoubleConv(2 * widths[i], widths[i], dropout, batch_norm))
        self.head = nn.Conv2d(widths[0], out_channels, 1)
        self.reset_parameters()

    @property
    def multiple(self) -> int:
        """Input sizes that need no padding are multiples of this (``2**depth``)."""
        return 2 ** int(self.config["depth"])

    def reset_parameters(self) -> None:
        """He (Kaiming) normal initialisation for every conv, as the paper says; unit norms."""
        for m in self.modules():
            if isinstance(m, (nn.Conv2d, nn.ConvTranspose2d)):
                nn.init.kaiming_normal_(m.weight, mode="fan_in", nonlinearity="relu")
                if m.bias is not None:
                    nn.init.zeros_(m.bias)
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """N x C x H x W image batch -> N x out_channels x H x W logits."""
        h, w = x.shape[-2], x.shape[-1]
        k = self.multiple
        ph, pw = (-h) % k, (-w) % k
        if ph or pw:
            # reflect needs the pad smaller than the side; replicate covers tiny inputs
            mode = "reflect" if ph < h and pw < w else "replicate"
            x = F.pad(x, (0, pw, 0, ph), mode=mode)
        skips = []
        for block in self.down:
            x = block(x)
            skips.append(x)
            x = self.pool(x)
        x = self.bottleneck(x)
        for up, conv, skip in zip(self.up, self.up_conv, reversed(skips)):
            x = conv(torch.cat([skip, up(x)], dim=1))
        x = self.head(x)
        if ph or pw:
            x = x[..., :h, :w]
        return x

    @torch.no_grad()
    def predict_proba(self, x: torch.Tensor) -> torch.Tensor:
        """Sigmoid of the logits (the paper's output layer), in eval mode without gradients."""
        was_training = self.training
        self.eval()
        try:
            return torch.sigmoid(self(x))
        finally:
            self.train(was_training)


def count_parameters(model: nn.Module) -> int:
    """Number of trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
