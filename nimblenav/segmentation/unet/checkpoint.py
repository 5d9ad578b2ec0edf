"""U-Net checkpoints: one self-describing file (model config + weights + training state).

Saved atomically (temp file + rename) so a crash mid-save never destroys the previous
checkpoint; loaded with ``torch.load(weights_only=True)``, which refuses pickled code, and
checked against the model before use, with errors that say what does not match.

One checkpoint ships inside the package (:data:`SHIPPED_CHECKPOINT`, fp16 weights written by
:func:`save_compact`, see docs/unet.md): :func:`resolve_checkpoint` gives it when no path is named.
"""
from __future__ import annotations

import io
import os
from typing import Any, Dict, Optional

import torch

from nimblenav.io_utils import atomic_write_bytes
from nimblenav.segmentation.unet import SHIPPED_CHECKPOINT
from nimblenav.segmentation.unet.model import UNet

FORMAT = "nimblenav-unet"
VERSION = 1
#: what the network expects: OpenCV BGR order, uint8 scaled by 1/255
INPUT_CONVENTION = {"order": "bgr", "scale": 1.0 / 255.0}


class CheckpointError(ValueError):
    """The checkpoint file is not a NimbleNav U-Net checkpoint or does not fit the model."""


def save_checkpoint(path: str, model: UNet, **state: Any) -> None:
    """Write ``model`` (config + weights) and any extra training ``state`` atomically to ``path``."""
    payload: Dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "model_config": dict(model.config),
        "model_state": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "input": dict(INPUT_CONVENTION),
    }
    payload.update(state)
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(path, buf.getvalue())


def save_compact(path: str, model: UNet, **meta: Any) -> None:
    """Write ``model`` for shipping: fp16 floating-point weights, no optimiser state, plus ``meta``.

    Why fp16: half the size of fp32, and the network's masks do not change (the loader casts the
    weights back to fp32; tested against the fp32 checkpoint).
    """
    small = {k: (v.detach().cpu().half() if v.is_floating_point() else v.detach().cpu())
             for k, v in model.state_dict().items()}
    payload: Dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "model_config": dict(model.config), "model_state": small,
        "input": dict(INPUT_CONVENTION), "weights_dtype": "float16",
    }
    payload.update(meta)
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(path, buf.getvalue())


def resolve_checkpoint(path: Optional[str] = None) -> str:
    """``path``, or the shipped checkpoint when ``path`` is None or empty (FileNotFoundError if it is gone)."""
    if path:
        return os.fspath(path)
    if not os.path.isfile(SHIPPED_CHECKPOINT):
        raise FileNotFoundError(
            f"the shipped U-Net checkpoint {SHIPPED_CHECKPOINT!r} is missing (a broken install?): "
            "reinstall nimblenav, or name one with --checkpoint (scripts/train_unet writes them)"
        )
    return SHIPPED_CHECKPOINT


def load_checkpoint(path: str, map_location: str = "cpu") -> Dict[str, Any]:
    """Read and sanity-check a checkpoint file; see :class:`CheckpointError`."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(
            f"U-Net checkpoint {path!r} does not exist: train one with scripts/train_unet, or leave "
            "the checkpoint out to use the one that ships with NimbleNav (see docs/unet.md)"
        )
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises many types for corrupt or foreign files
        raise CheckpointError(f"U-Net checkpoint {path!r} cannot be read: {exc}") from exc
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(
            f"{path!r} is not a NimbleNav U-Net checkpoint (no format={FORMAT!r} entry); "
            "it must come from scripts/train_unet"
        )
    if int(payload.get("version", -1)) > VERSION:
        raise CheckpointError(f"{path!r} has checkpoint version {payload['version']}, newer than {VERSION}")
    for key in ("model_config", "model_state"):
        if key not in payload:
            raise CheckpointError(f"U-Net checkpoint {path!r} lacks {key!r}")
    return payload


def build_model(payload: Dict[str, Any], source: str = "checkpoint") -> UNet:
    """Construct the U-Net a checkpoint describes and load its weights strictly."""
    try:
        model = UNet(**payload["model_config"])
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{source}: bad model_config {payload['model_config']!r}: {exc}") from exc
    state = payload["model_state"]
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = [
        f"{k}: file {tuple(state[k].shape)} vs model {tuple(own[k].shape)}"
        for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)
    ]
    if missing or unexpected or shapes:
        raise CheckpointError(
            f"{source}: weights do not match U-Net{payload['model_config']}: "
            f"missing {missing[:5]}{'...' if len(missing) > 5 else ''}, "
            f"unexpected {unexpected[:5]}{'...' if len(unexpected) > 5 else ''}, "
            f"shape mismatches {shapes[:5]}"
        )
    try:  # load_state_dict casts fp16 (shipped) weights to the model's fp32
        model.load_state_dict(state)
    except RuntimeError as exc:
        raise CheckpointError(f"{source}: weights cannot be loaded: {exc}") from exc
    return model.eval()


def load_model(checkpoint_path: str, map_location: str = "cpu", expect: Optional[Dict[str, Any]] = None) -> UNet:
    """Load a trained U-Net in eval mode from ``checkpoint_path``.

    Args:
        checkpoint_path: file written by :func:`save_checkpoint` (``scripts/train_unet``).
        map_location: device for the weights.
        expect: optional model config entries the caller requires (e.g. ``{"base": 64}``);
            a differing entry raises :class:`CheckpointError`.

    Raises:
        FileNotFoundError: the file does not exist.
        CheckpointError: unreadable, foreign, or not matching the model / ``expect``.
    """
    payload = load_checkpoint(checkpoint_path, map_location)
    for key, value in (expect or {}).items():
        if payload["model_config"].get(key) != value:
            raise CheckpointError(
                f"{checkpoint_path!r}: model_config {key}={payload['model_config'].get(key)!r}, expected {value!r}"
            )
    return build_model(payload, source=repr(os.fspath(checkpoint_path)))
