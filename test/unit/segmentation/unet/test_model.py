"""Tests of the U-Net architecture (nimblenav.segmentation.unet.model)."""
from __future__ import annotations

import pytest
import torch
from torch import nn

from nimblenav.segmentation.unet.model import UNet, count_parameters


@pytest.mark.parametrize(
    ("base", "depth", "size"),
    [(4, 1, (32, 32)), (4, 2, (48, 40)), (8, 3, (64, 64)), (4, 4, (37, 53)), (2, 4, (5, 7))],
)
def test_output_shape_any_input(base, depth, size):
    torch.manual_seed(0)
    m = UNet(base=base, depth=depth).eval()
    x = torch.rand(2, 3, *size)
    with torch.no_grad():
        y = m(x)
    assert y.shape == (2, 1, *size)
    assert torch.isfinite(y).all()


def test_paper_network_size():
    # 64 -> 1024, depth 4: about 31 M parameters (the paper's network)
    with torch.device("meta"):  # count without allocating or initialising 31 M weights
        n = count_parameters(UNet(base=64, depth=4))
        n32 = count_parameters(UNet(base=32, depth=4))
    assert 30.9e6 < n < 31.2e6
    assert n32 == pytest.approx(n / 4, rel=0.01)


def test_structure_follows_paper():
    m = UNet(base=8, depth=3, dropout=0.2)
    convs = [mod for mod in m.modules() if isinstance(mod, nn.Conv2d)]
    assert all(c.kernel_size in ((3, 3), (1, 1)) for c in convs)
    assert m.head.kernel_size == (1, 1)
    ups = [mod for mod in m.modules() if isinstance(mod, nn.ConvTranspose2d)]
    assert len(ups) == 3 and all(u.kernel_size == (2, 2) and u.stride == (2, 2) for u in ups)
    assert sum(isinstance(mod, nn.BatchNorm2d) for mod in m.modules()) == 2 * (2 * 3 + 1)
    assert sum(isinstance(mod, nn.Dropout2d) for mod in m.modules()) == 2 * 3 + 1
    assert m.bottleneck[0].out_channels == 8 * 2**3


def test_he_initialisation_variance():
    torch.manual_seed(0)
    m = UNet(base=16, depth=2)
    w = m.bottleneck[3].weight  # 3x3 conv, fan_in = 64 * 9
    fan_in = w.shape[1] * 9
    assert float(w.detach().std()) == pytest.approx((2.0 / fan_in) ** 0.5, rel=0.05)


def test_logits_and_sigmoid_output():
    torch.manual_seed(0)
    m = UNet(base=4, depth=2)
    x = torch.rand(1, 3, 16, 16)
    m.eval()
    with torch.no_grad():
        logits = m(x)
    p = m.predict_proba(x)
    assert torch.allclose(p, torch.sigmoid(logits))
    assert m.training is False
    m.train()
    m.predict_proba(x)
    assert m.training is True  # predict_proba restores the mode


def test_trains_backward():
    m = UNet(base=4, depth=2)
    y = m(torch.rand(2, 3, 16, 16))
    y.mean().backward()
    assert all(p.grad is not None for p in m.parameters())


@pytest.mark.parametrize("kwargs", [{"base": 0}, {"depth": 0}, {"dropout": 1.0}])
def test_bad_config(kwargs):
    with pytest.raises(ValueError):
        UNet(**kwargs)
