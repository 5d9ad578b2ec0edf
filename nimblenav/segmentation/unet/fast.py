"""Fast CPU inference for the U-Net: the same function, fewer wasted cycles.

Steps, each measured by ``bench/unet_inference.py``:

1. eval mode and ``torch.inference_mode`` (no autograd bookkeeping);
2. batch norm folded into the preceding conv (``w' = w * g / sqrt(v + eps)``,
   ``b' = (b - m) * g / sqrt(v + eps) + beta``): one op instead of two, one pass over memory;
3. channels_last (NHWC) tensors and weights: oneDNN's native CPU layout, so no reorders
   between layers;
4. bfloat16 compute where the CPU has native bf16 dot products (AVX-512 BF16 / AMX; checked
   with oneDNN at run time) through ``torch.autocast``, falling back to fp32 elsewhere; the
   logits come back in fp32 and the sigmoid/threshold stay in fp32;
5. optionally TorchScript trace + freeze (constant weights, prepacked convs), cached per input
   shape because the trace fixes the shape.

bf16 keeps 8 mantissa bits, so probabilities move by ~1e-2 near 0.5; the masks agree with fp32
on all but a few boundary pixels (the tests and the benchmark report the mask IoU).
"""
from __future__ import annotations

import copy
import io
import os
import warnings
from typing import Dict, Tuple

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_conv_bn_eval

from nimblenav.io_utils import atomic_write_bytes
from nimblenav.segmentation.unet.model import DoubleConv, UNet

PRECISIONS = ("auto", "bf16", "fp32")


def bf16_supported() -> bool:
    """True when oneDNN has native bf16 kernels on this CPU (AVX-512 BF16, AMX).

    ``NIMBLENAV_UNET_NO_BF16=1`` forces the fp32 fallback (useful to test it on a bf16 CPU).
    """
    if os.environ.get("NIMBLENAV_UNET_NO_BF16", "") not in ("", "0"):
        return False
    try:
        return bool(torch.backends.mkldnn.is_available() and torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):  # older torch or a build without oneDNN
        return False


def resolve_precision(precision: str) -> str:
    """Map ``"auto"`` to ``"bf16"`` or ``"fp32"``; validate the others."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision must be one of {PRECISIONS}, got {precision!r}")
    if precision == "auto":
        return "bf16" if bf16_supported() else "fp32"
    if precision == "bf16" and not bf16_supported():
        raise RuntimeError(
            "precision='bf16' requested but this CPU/torch build has no native bf16 kernels; "
            "use precision='auto' to fall back to fp32"
        )
    return precision


def fold_batchnorm(model: UNet) -> UNet:
    """A copy of ``model`` in eval mode with every BatchNorm folded into its conv (dropout gone)."""
    model = copy.deepcopy(model).eval()
    for block in model.modules():
        if not isinstance(block, DoubleConv):
            continue
        for i in range(len(block) - 1):
            conv, bn = block[i], block[i + 1]
            if isinstance(conv, nn.Conv2d) and isinstance(bn, nn.BatchNorm2d):
                block[i] = fuse_conv_bn_eval(conv, bn)
                block[i + 1] = nn.Identity()
        for i in range(len(block)):
            if isinstance(block[i], nn.Dropout2d):
                block[i] = nn.Identity()  # a no-op in eval mode anyway; one call fewer
    return model


class FastUNet(nn.Module):
    """Inference-only wrapper: folded BN, channels_last, bf16 where supported, optional TorchScript.

    Call it like the model: float32 N x 3 x H x W in, float32 logits N x 1 x H x W out.
    """

    def __init__(self, model: UNet, precision: str = "auto", channels_last: bool = True, jit: bool = False):
        super().__init__()
        self.precision = resolve_precision(precision)
        self.channels_last = bool(channels_last)
        self.jit = bool(jit)
        self.multiple = model.multiple
        folded = fold_batchnorm(model)
        if self.channels_last:
            folded = folded.to(memory_format=torch.channels_last)
        for p in folded.parameters():
            p.requires_grad_(False)
        self.net = folded
        self._traced: Dict[Tuple[int, ...], torch.jit.ScriptModule] = {}

    def _prep(self, x: torch.Tensor) -> torch.Tensor:
        if self.channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        return x

    def _autocast(self):
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=self.precision == "bf16")

    def _run(self, x: torch.Tensor) -> torch.Tensor:
        if not self.jit:
            return self.net(x)
        key = tuple(x.shape)
        if key not in self._traced:
            # the trace records the padding branch for this shape, hence one trace per shape
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", torch.jit.TracerWarning)
                self._traced[key] = torch.jit.freeze(torch.jit.trace(self.net, x, check_trace=False))
        return self._traced[key](x)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        with torch.inference_mode(), self._autocast():
            return self._run(self._prep(x)).float()

    def describe(self) -> str:
        """Short human-readable description of the path in use."""
        parts = ["bn-folded", "channels_last" if self.channels_last else "nchw", self.precision]
        if self.jit:
            parts.append("torchscript")
        return "+".join(parts)


def export_torchscript(model: UNet, path: str, height: int = 512, width: int = 512, precision: str = "fp32") -> None:
    """Trace the folded model for a fixed ``height`` x ``width`` input and save it atomically.

    The file loads with ``torch.jit.load`` and no NimbleNav code; input float32 N x 3 x H x W
    BGR in [0, 1], output logits. ``precision='bf16'`` stores a bf16 graph (input cast inside).
    """
    fast = FastUNet(model, precision=precision, channels_last=False)
    net = fast.net
    x = torch.zeros(1, 3, height, width)

    class _Wrapped(nn.Module):
        def __init__(self, inner: nn.Module, bf16: bool) -> None:
            super().__init__()
            self.inner = inner.to(torch.bfloat16) if bf16 else inner
            self.bf16 = bf16

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            if self.bf16:
                return self.inner(x.to(torch.bfloat16)).float()
            return self.inner(x)

    with torch.inference_mode(), warnings.catch_warnings():
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        traced = torch.jit.trace(_Wrapped(net, fast.precision == "bf16").eval(), x, check_trace=False)
    buf = io.BytesIO()
    torch.jit.save(traced, buf)
    atomic_write_bytes(path, buf.getvalue())
