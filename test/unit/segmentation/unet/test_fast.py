"""Tests of the fast CPU path (nimblenav.segmentation.unet.fast)."""
from __future__ import annotations

import pytest
import torch
from torch import nn

from nimblenav.segmentation.unet.fast import (
    FastUNet,
    bf16_supported,
    export_torchscript,
    fold_batchnorm,
    resolve_precision,
)
from nimblenav.segmentation.unet.model import UNet


def _model(base=4, depth=2):
    torch.manual_seed(0)
    m = UNet(base=base, depth=depth, dropout=0.1)
    with torch.no_grad():
        for mod in m.modules():
            if isinstance(mod, nn.BatchNorm2d):
                mod.running_mean.uniform_(-0.3, 0.3)
                mod.running_var.uniform_(0.3, 2.0)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.uniform_(-0.2, 0.2)
    return m.eval()


def test_fold_batchnorm_same_function_no_bn_left():
    m = _model()
    f = fold_batchnorm(m)
    assert not any(isinstance(x, (nn.BatchNorm2d, nn.Dropout2d)) for x in f.modules())
    assert any(isinstance(x, nn.BatchNorm2d) for x in m.modules())  # original untouched
    x = torch.rand(2, 3, 40, 36)
    with torch.no_grad():
        assert torch.allclose(f(x), m(x), atol=1e-5)


def test_fast_fp32_channels_last_matches_and_jit_matches():
    m = _model()
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        ref = m(x)
    for jit in (False, True):
        fast = FastUNet(m, precision="fp32", jit=jit)
        out = fast(x)
        assert out.dtype == torch.float32 and out.shape == ref.shape
        assert torch.allclose(out, ref, atol=1e-4)
    assert "channels_last" in FastUNet(m, precision="fp32").describe()


@pytest.mark.skipif(not bf16_supported(), reason="no native bf16 on this CPU")
def test_bf16_close_to_fp32():
    m = _model(base=8, depth=3)
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        ref = m(x)
    out = FastUNet(m, precision="bf16")(x)
    assert out.dtype == torch.float32
    # bf16 keeps ~3 significant digits: errors are small relative to the logit spread
    assert float((out - ref).abs().max()) < 0.05 * float(ref.std()) + 0.05
    agree = ((out > 0) == (ref > 0)).float().mean()
    assert float(agree) > 0.98


def test_fallback_when_bf16_unavailable(monkeypatch):
    monkeypatch.setenv("NIMBLENAV_UNET_NO_BF16", "1")
    assert not bf16_supported()
    assert resolve_precision("auto") == "fp32"
    with pytest.raises(RuntimeError, match="auto"):
        resolve_precision("bf16")
    fast = FastUNet(_model(), precision="auto")
    assert fast.precision == "fp32"
    with pytest.raises(ValueError):
        resolve_precision("fp16")


def test_torchscript_export_round_trip(tmp_path):
    m = _model()
    path = tmp_path / "unet.ts"
    export_torchscript(m, str(path), 32, 48)
    loaded = torch.jit.load(str(path))
    x = torch.rand(1, 3, 32, 48)
    with torch.no_grad():
        assert torch.allclose(loaded(x), m(x), atol=1e-4)
