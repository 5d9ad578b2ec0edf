"""Inference engines for the U-Net, and the per-machine choice of the fastest one that keeps the masks.

Engines (each a callable: float32 N x 3 x H x W batch -> float32 N x 1 x H x W logits):

- ``torch-fp32``: :class:`~nimblenav.segmentation.unet.fast.FastUNet` in fp32 (folded BN, channels_last);
- ``torch-bf16``: the same with bf16 autocast, only where oneDNN has native bf16 kernels;
- ``onnxruntime-fp32``: the folded network exported to ONNX and run by ONNX Runtime's CPU provider;
- ``onnxruntime-int8``: the same, statically quantised (QDQ, per-channel int8 weights, uint8
  activations) after calibration on generated road scenes;
- ``openvino-fp32``: the same fp32 ONNX export compiled by OpenVINO's CPU plugin (latency hint).
  OpenVINO on the int8 QDQ file is not offered: on an AVX2 CPU it was within 5 % of OpenVINO
  fp32, with the int8 file's masks (below the bound at 512 px; docs/unet.md).

:func:`choose_engine` with ``"auto"`` measures every engine that loads on a generated road scene
once per machine, model and thread count, keeps those whose masks stay within
:data:`MIN_MASK_IOU` of fp32 torch eager, picks the fastest and caches the choice in
``$ROS_HOME/nimblenav/unet_engines.json`` (``NIMBLENAV_UNET_ENGINE_CACHE`` overrides the path).
An engine that fails to load (no onnxruntime, openvino or onnx, an export, session or compile
error) is logged on one line and torch is used instead.
"""
from __future__ import annotations

import hashlib
import io
import json
import logging
import os
import statistics
import threading
import time
import warnings
from dataclasses import asdict, dataclass
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np
import torch

from nimblenav.io_utils import atomic_write_bytes, atomic_write_text
from nimblenav.machine import cpu_model_and_flags, ros_home
from nimblenav.segmentation.unet.fast import FastUNet, bf16_supported, fold_batchnorm
from nimblenav.segmentation.unet.model import UNet

LOG = logging.getLogger("nimblenav.unet")

ENGINES = ("torch-fp32", "torch-bf16", "onnxruntime-fp32", "onnxruntime-int8", "openvino-fp32")
#: the issue's bound: an engine is usable only if its road mask keeps this IoU against fp32 torch
MIN_MASK_IOU = 0.99
#: side of the generated road scene the choice is measured on (px)
MEASURE_SIZE = 256
CACHE_VERSION = 1

Engine = Callable[[torch.Tensor], torch.Tensor]


class EngineError(RuntimeError):
    """An engine cannot be built on this machine (missing package, export or session failure)."""


def cache_path() -> str:
    """Where engine choices are cached: ``NIMBLENAV_UNET_ENGINE_CACHE`` or ``$ROS_HOME/nimblenav/unet_engines.json``."""
    explicit = os.environ.get("NIMBLENAV_UNET_ENGINE_CACHE")
    if explicit:
        return explicit
    return os.path.join(ros_home(), "nimblenav", "unet_engines.json")


def machine_key() -> str:
    """This machine as far as engine speed goes: CPU model and flags, library versions, torch threads."""
    model, flag_set = cpu_model_and_flags()
    flags = " ".join(sorted(flag_set))
    versions = [f"torch {torch.__version__}"]
    try:
        import onnxruntime  # type: ignore[import-untyped]

        versions.append(f"onnxruntime {onnxruntime.__version__}")
    except ImportError:
        versions.append("no onnxruntime")
    try:
        import openvino  # type: ignore[import-untyped]

        versions.append(f"openvino {openvino.__version__.split('-')[0]}")
    except ImportError:
        versions.append("no openvino")
    digest = hashlib.sha1(flags.encode()).hexdigest()[:12]
    return f"{model or 'unknown cpu'} flags:{digest} {', '.join(versions)} threads:{torch.get_num_threads()}"


def model_digest(model: UNet) -> str:
    """A short hash of the model's config and weights (the cached choice belongs to these weights)."""
    h = hashlib.sha1(json.dumps(model.config, sort_keys=True).encode())
    for name, value in model.state_dict().items():
        h.update(name.encode())
        h.update(value.detach().cpu().contiguous().numpy().tobytes())
    return h.hexdigest()[:16]


# ------------------------------------------------------------------------------------------
# ONNX


def export_onnx(model: UNet) -> bytes:
    """The BN-folded network as an ONNX model with dynamic batch, height and width (needs ``onnx``)."""
    folded = fold_batchnorm(model)
    x = torch.zeros(1, 3, 4 * model.multiple, 4 * model.multiple)
    buf = io.BytesIO()
    axes = {0: "n", 2: "h", 3: "w"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracer's and the legacy exporter's deprecation notes
        # the TorchScript exporter: it needs only ``onnx``, not onnxscript
        torch.onnx.export(folded, x, buf, input_names=["image"], output_names=["logits"],
                          dynamic_axes={"image": axes, "logits": axes}, opset_version=17, dynamo=False)
    return buf.getvalue()


def calibration_batches(count: int = 4, size: int = 128, seed: int = 4242) -> List[np.ndarray]:
    """Generated road scenes as network inputs (1 x 3 x size x size float32), for int8 calibration."""
    from nimblenav.scenes.roads import make_road_scene
    from nimblenav.segmentation.unet.data import image_to_tensor

    return [image_to_tensor(make_road_scene(size, size, seed=seed + i).image)[None].numpy() for i in range(count)]


def quantize_int8(onnx_fp32: bytes, batches: Sequence[np.ndarray]) -> bytes:
    """Static int8 quantisation (QDQ, per-channel weights) calibrated on ``batches``."""
    import tempfile

    from onnxruntime.quantization import (  # type: ignore[import-untyped]
        CalibrationDataReader,
        QuantFormat,
        QuantType,
        quantize_static,
    )
    from onnxruntime.quantization.shape_inference import quant_pre_process  # type: ignore[import-untyped]

    class _Reader(CalibrationDataReader):
        def __init__(self) -> None:
            self._it = iter([{"image": b} for b in batches])

        def get_next(self) -> Optional[Dict[str, np.ndarray]]:
            return next(self._it, None)

    with tempfile.TemporaryDirectory(prefix="nimblenav_int8_") as tmp:
        src, pre, dst = (os.path.join(tmp, n) for n in ("fp32.onnx", "pre.onnx", "int8.onnx"))
        with open(src, "wb") as out:
            out.write(onnx_fp32)
        # shape inference + constant folding first: the quantiser needs every bias as an initializer
        quant_pre_process(src, pre, skip_symbolic_shape=True)
        quantize_static(pre, dst, _Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8)
        with open(dst, "rb") as f:
            return f.read()


def _onnx_file(model: UNet, int8: bool) -> bytes:
    """The model's ONNX bytes, cached beside the engine cache (exporting and calibrating take seconds)."""
    folder = os.path.join(os.path.dirname(cache_path()), "onnx")
    path = os.path.join(folder, f"unet_{model_digest(model)}_{'int8' if int8 else 'fp32'}.onnx")
    if os.path.isfile(path):
        with open(path, "rb") as f:
            return f.read()
    data = export_onnx(model)
    if int8:
        data = quantize_int8(data, calibration_batches())
    try:
        os.makedirs(folder, exist_ok=True)
        atomic_write_bytes(path, data)
    except OSError as exc:  # a read-only home only costs the export next time
        LOG.debug("U-Net: cannot cache %s: %s", path, exc)
    return data


class OrtEngine:
    """The U-Net through ONNX Runtime's CPU provider, with torch's thread count."""

    def __init__(self, model: UNet, int8: bool = False, threads: Optional[int] = None) -> None:
        try:
            import onnxruntime as ort
        except ImportError as exc:
            raise EngineError(f"onnxruntime is not installed ({exc})") from exc
        try:
            data = _onnx_file(model, int8)
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = int(threads or torch.get_num_threads())
            opts.inter_op_num_threads = 1
            opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            opts.log_severity_level = 3  # errors only: its warnings about unused initializers are noise
            self.session = ort.InferenceSession(data, opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # ImportError (onnx), export, quantisation and session errors alike
            raise EngineError(f"{type(exc).__name__}: {exc}") from exc
        self.name = "onnxruntime-int8" if int8 else "onnxruntime-fp32"
        self.multiple = model.multiple

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        out = self.session.run(None, {"image": np.ascontiguousarray(x.detach().cpu().numpy(), np.float32)})[0]
        return torch.from_numpy(out)

    def describe(self) -> str:
        return self.name


class OpenVinoEngine:
    """The U-Net through OpenVINO's CPU plugin (read from the ONNX export), with torch's thread count."""

    def __init__(self, model: UNet, threads: Optional[int] = None) -> None:
        try:
            import openvino as ov
        except ImportError as exc:
            raise EngineError(f"openvino is not installed ({exc})") from exc
        try:
            data = _onnx_file(model, int8=False)
            core = ov.Core()
            config = {"INFERENCE_NUM_THREADS": int(threads or torch.get_num_threads()),
                      "PERFORMANCE_HINT": "LATENCY"}
            self.compiled = core.compile_model(core.read_model(data), "CPU", config)
            self.request = self.compiled.create_infer_request()
        except Exception as exc:  # ImportError (onnx), export, read and compile errors alike
            raise EngineError(f"{type(exc).__name__}: {exc}") from exc
        self.name = "openvino-fp32"
        self.multiple = model.multiple
        self._lock = threading.Lock()  # one infer request, and a shared Segmenter may be called from threads

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        batch = np.ascontiguousarray(x.detach().cpu().numpy(), np.float32)
        with self._lock:
            out = self.request.infer([batch])
            return torch.from_numpy(np.array(out[self.compiled.output(0)], np.float32))  # a copy we own

    def describe(self) -> str:
        return self.name


class TorchEngine:
    """:class:`FastUNet` under an engine name (``torch-fp32`` / ``torch-bf16``)."""

    def __init__(self, model: UNet, precision: str) -> None:
        try:
            self.net = FastUNet(model, precision=precision)
        except RuntimeError as exc:  # bf16 asked for on a CPU without it
            raise EngineError(str(exc)) from exc
        self.name = f"torch-{self.net.precision}"

    def __call__(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def describe(self) -> str:
        return f"{self.name} ({self.net.describe()})"


def make_engine(name: str, model: UNet) -> Any:
    """Build engine ``name`` for ``model``; :class:`EngineError` if it cannot run here."""
    if name == "torch-fp32":
        return TorchEngine(model, "fp32")
    if name == "torch-bf16":
        if not bf16_supported():
            raise EngineError("torch-bf16: this CPU has no native bf16 kernels")
        return TorchEngine(model, "bf16")
    if name in ("onnxruntime-fp32", "onnxruntime-int8"):
        return OrtEngine(model, int8=name.endswith("int8"))
    if name == "openvino-fp32":
        return OpenVinoEngine(model)
    raise ValueError(f"engine must be 'auto' or one of {', '.join(ENGINES)}, got {name!r}")


def fallback_engine(model: UNet, name: str, exc: BaseException) -> TorchEngine:
    """The torch fast path after engine ``name`` failed to load, said on one log line."""
    LOG.warning("U-Net engine %s failed to load (%s); using torch instead", name, exc)
    return TorchEngine(model, "auto")


# ------------------------------------------------------------------------------------------
# measuring and choosing


@dataclass
class Measurement:
    """One engine on the measuring scene: median ms, mask IoU against fp32 torch eager, or why not."""

    engine: str
    ms: Optional[float] = None
    mask_iou: Optional[float] = None
    error: Optional[str] = None

    @property
    def usable(self) -> bool:
        return self.error is None and self.mask_iou is not None and self.mask_iou >= MIN_MASK_IOU


def _mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.count_nonzero(a | b)
    return float(np.count_nonzero(a & b)) / union if union else 1.0


def measure_engines(model: UNet, names: Sequence[str] = ENGINES, size: int = MEASURE_SIZE,
                    repeats: int = 3) -> List[Measurement]:
    """Time every engine in ``names`` on one generated road scene; its mask IoU against fp32 eager.

    The IoU is the worse of that scene's and a second one twice the size: an int8 engine kept
    IoU 0.994 at 256 px and fell to 0.987 at 512 px, and a choice must hold on large frames too.
    """
    from nimblenav.scenes.roads import make_road_scene
    from nimblenav.segmentation.unet.data import image_to_tensor

    scenes = [image_to_tensor(make_road_scene(side, side, seed=20 + k).image)[None]
              for k, side in enumerate((size, 2 * size))]
    x = scenes[0]
    model = model.eval()
    with torch.inference_mode():
        refs = [model(scene)[0, 0].numpy() > 0 for scene in scenes]
    out: List[Measurement] = []
    for name in names:
        try:
            engine = make_engine(name, model)
            iou = min(_mask_iou(engine(scene)[0, 0].numpy() > 0, ref)  # also the warm-up
                      for scene, ref in zip(scenes, refs))
            times = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                engine(x)
                times.append(time.perf_counter() - t0)
            out.append(Measurement(name, statistics.median(times) * 1000, iou))
        except (EngineError, RuntimeError) as exc:
            out.append(Measurement(name, error=str(exc)))
    return out


def best_engine(measured: Sequence[Measurement]) -> str:
    """The fastest usable engine (``torch-fp32`` when none is)."""
    usable = [m for m in measured if m.usable and m.ms is not None]
    return min(usable, key=lambda m: m.ms or 0.0).engine if usable else "torch-fp32"


def _read_cache(path: str) -> Dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        return doc if isinstance(doc, dict) and doc.get("version") == CACHE_VERSION else {}
    except (OSError, ValueError):
        return {}


def cached_choice(model: UNet, measure: Optional[Callable[[UNet], List[Measurement]]] = None) -> str:
    """The engine chosen for ``model`` on this machine: from the cache, else measured once
    (``measure``, :func:`measure_engines` by default) and cached."""
    path = cache_path()
    key = f"{machine_key()} | model {model_digest(model)}"
    doc = _read_cache(path)
    entry = doc.get("choices", {}).get(key)
    if isinstance(entry, dict) and entry.get("engine") in ENGINES:
        return str(entry["engine"])
    measured = (measure or measure_engines)(model)
    choice = best_engine(measured)
    LOG.info("U-Net engines measured on this machine (%s): %s -> %s", key, "; ".join(
        f"{m.engine} {m.ms:.0f} ms IoU {m.mask_iou:.4f}" if m.error is None and m.ms is not None and
        m.mask_iou is not None else f"{m.engine} unavailable ({m.error})" for m in measured), choice)
    doc = {"version": CACHE_VERSION, "choices": dict(doc.get("choices", {}))}
    doc["choices"][key] = {"engine": choice, "measured": [asdict(m) for m in measured],
                           "when": time.strftime("%Y-%m-%dT%H:%M:%S")}
    try:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        atomic_write_text(path, json.dumps(doc, indent=1))
    except OSError as exc:  # measured again next time; not worth failing the map for
        LOG.warning("U-Net: cannot write the engine cache %s: %s", path, exc)
    return choice


def choose_engine(model: UNet, engine: str = "auto") -> Any:
    """An engine for ``model``: ``"auto"`` (the cached per-machine choice) or a name from :data:`ENGINES`.

    Whatever fails to load falls back to torch with one log line; a bad name is a ValueError.
    """
    if engine != "auto" and engine not in ENGINES:
        raise ValueError(f"engine must be 'auto' or one of {', '.join(ENGINES)}, got {engine!r}")
    name = cached_choice(model) if engine == "auto" else engine
    try:
        return make_engine(name, model)
    except EngineError as exc:
        return fallback_engine(model, name, exc)
