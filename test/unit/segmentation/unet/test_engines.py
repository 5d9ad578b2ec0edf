"""Tests of the inference engines and their per-machine choice (nimblenav.segmentation.unet.engines)."""
from __future__ import annotations

import json
import logging
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
import torch

from nimblenav.scenes.roads import make_road_scene
from nimblenav.segmentation.unet import SHIPPED_CHECKPOINT, engines
from nimblenav.segmentation.unet.checkpoint import load_model
from nimblenav.segmentation.unet.data import image_to_tensor
from nimblenav.segmentation.unet.engines import (
    MIN_MASK_IOU,
    EngineError,
    Measurement,
    best_engine,
    choose_engine,
    make_engine,
)
from nimblenav.segmentation.unet.infer import Segmenter
from nimblenav.segmentation.unet.model import UNet


def _model() -> UNet:
    torch.manual_seed(0)
    return UNet(base=4, depth=2, dropout=0.0).eval()


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def test_fp32_engines_agree_with_torch_eager():
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    model = _model()
    x = image_to_tensor(make_road_scene(96, 96, seed=3).image)[None]
    with torch.inference_mode():
        ref = model(x).numpy()
    for name in ("torch-fp32", "onnxruntime-fp32"):
        out = make_engine(name, model)(x).numpy()
        assert out.shape == ref.shape and out.dtype == np.float32
        assert np.abs(out - ref).max() < 1e-3, name
        assert _iou(out > 0, ref > 0) >= MIN_MASK_IOU, name


def test_openvino_engine_agrees_with_torch_eager():
    pytest.importorskip("openvino")
    pytest.importorskip("onnx")
    model = _model()
    x = image_to_tensor(make_road_scene(96, 80, seed=3).image)[None]
    with torch.inference_mode():
        ref = model(x).numpy()
    engine = make_engine("openvino-fp32", model)
    assert engine.name == "openvino-fp32"
    out = engine(x).numpy()
    assert out.shape == ref.shape and out.dtype == np.float32
    assert np.abs(out - ref).max() < 1e-3
    assert _iou(out > 0, ref > 0) >= MIN_MASK_IOU
    # another shape through the same compiled model; the first call's output is not overwritten
    kept = out.copy()
    assert tuple(engine(torch.rand(2, 3, 32, 48)).shape) == (2, 1, 32, 48)
    assert np.array_equal(out, kept)
    # one infer request behind a lock: threads sharing the engine each get their own batch's output
    batches = [torch.rand(1, 3, 32 + 16 * i, 32) for i in range(4)]
    with ThreadPoolExecutor(4) as pool:
        outs = list(pool.map(engine, batches * 2))
    for b, o in zip(batches * 2, outs):
        with torch.inference_mode():
            assert np.abs(o.numpy() - model(b).numpy()).max() < 1e-3


def test_openvino_that_fails_to_load_falls_back_to_torch(monkeypatch, caplog):
    model = _model()
    x = torch.rand(1, 3, 32, 32)
    with torch.inference_mode():
        ref = model(x).numpy() > 0
    monkeypatch.setitem(sys.modules, "openvino", None)  # import openvino now raises ImportError
    with pytest.raises(EngineError, match="openvino is not installed"):
        make_engine("openvino-fp32", model)
    with caplog.at_level(logging.WARNING, logger="nimblenav.unet"):
        engine = choose_engine(model, "openvino-fp32")
    assert engine.name.startswith("torch-")
    assert "openvino-fp32 failed to load" in caplog.text and "using torch instead" in caplog.text
    with torch.inference_mode():
        assert _iou(engine(x).numpy() > 0, ref) >= MIN_MASK_IOU


def test_openvino_that_cannot_read_its_model_falls_back_to_torch(monkeypatch, caplog):
    pytest.importorskip("openvino")
    model = _model()
    monkeypatch.setattr(engines, "_onnx_file", lambda m, int8: b"not an onnx model")
    with pytest.raises(EngineError, match="RuntimeError"):
        make_engine("openvino-fp32", model)
    with caplog.at_level(logging.WARNING, logger="nimblenav.unet"):
        engine = choose_engine(model, "openvino-fp32")
    assert engine.name.startswith("torch-")
    assert "openvino-fp32 failed to load" in caplog.text and "using torch instead" in caplog.text
    measured = engines.measure_engines(model, ("torch-fp32", "openvino-fp32"), size=64, repeats=1)
    assert measured[1].error is not None and not measured[1].usable
    assert best_engine(measured) == "torch-fp32"


def test_int8_engine_runs_and_is_judged_by_its_masks():
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    model = _model()
    measured = engines.measure_engines(model, ("torch-fp32", "onnxruntime-int8"), size=64, repeats=1)
    by_name = {m.engine: m for m in measured}
    assert by_name["torch-fp32"].usable and by_name["torch-fp32"].mask_iou == 1.0
    int8 = by_name["onnxruntime-int8"]
    assert int8.error is None and int8.ms is not None and 0.0 <= (int8.mask_iou or 0.0) <= 1.0
    # whatever its speed, an engine below the mask bound is never picked
    slow_ok, fast_bad = Measurement("torch-fp32", 100.0, 1.0), Measurement("onnxruntime-int8", 10.0, 0.95)
    assert best_engine([slow_ok, fast_bad]) == "torch-fp32"
    assert best_engine([slow_ok, Measurement("onnxruntime-fp32", 50.0, 0.995)]) == "onnxruntime-fp32"
    assert best_engine([Measurement("onnxruntime-fp32", error="no")]) == "torch-fp32"


def test_engine_that_fails_to_load_falls_back_to_torch(monkeypatch, caplog):
    monkeypatch.setitem(sys.modules, "onnxruntime", None)  # import onnxruntime now raises ImportError
    model = _model()
    with pytest.raises(EngineError, match="onnxruntime is not installed"):
        make_engine("onnxruntime-fp32", model)
    with caplog.at_level(logging.WARNING, logger="nimblenav.unet"):
        engine = choose_engine(model, "onnxruntime-fp32")
    assert engine.name.startswith("torch-")
    assert "onnxruntime-fp32 failed to load" in caplog.text and "using torch instead" in caplog.text
    x = torch.rand(1, 3, 32, 32)
    with torch.inference_mode():
        assert _iou(engine(x).numpy() > 0, model(x).numpy() > 0) >= MIN_MASK_IOU
    with pytest.raises(ValueError, match="engine must be"):
        choose_engine(model, "tensorrt")


def test_auto_measures_once_and_caches_the_choice(monkeypatch, tmp_path):
    model = _model()
    calls = []

    def fake_measure(m):
        calls.append(1)
        return [Measurement("torch-fp32", 20.0, 1.0), Measurement("onnxruntime-fp32", error="not here")]

    monkeypatch.setattr(engines, "measure_engines", fake_measure)
    first = choose_engine(model, "auto")
    second = choose_engine(model, "auto")
    assert first.name == second.name == "torch-fp32"
    assert len(calls) == 1  # the second came from the cache file
    with open(engines.cache_path(), encoding="utf-8") as f:
        doc = json.load(f)
    (entry,) = doc["choices"].values()
    assert entry["engine"] == "torch-fp32" and entry["measured"][1]["error"] == "not here"



def test_segmenter_with_an_engine_matches_eager():
    model = _model()
    image = make_road_scene(80, 72, seed=5).image
    eager = Segmenter(model, tile=64, overlap=32, margin=8, fast=False).predict(image)
    seg = Segmenter(model, tile=64, overlap=32, margin=8, engine="torch-fp32")
    assert seg.description.startswith("torch-fp32")
    assert _iou(seg.predict(image), eager) >= MIN_MASK_IOU


def test_every_engine_keeps_the_shipped_models_masks():
    pytest.importorskip("onnxruntime")
    pytest.importorskip("onnx")
    measured = engines.measure_engines(load_model(SHIPPED_CHECKPOINT), size=128, repeats=1)
    loaded = [m for m in measured if m.error is None]
    expected = {"torch-fp32", "onnxruntime-fp32", "onnxruntime-int8"}
    try:
        import openvino  # noqa: F401
    except ImportError:
        pass
    else:
        expected.add("openvino-fp32")
    assert {m.engine for m in loaded} >= expected
    for m in loaded:  # road IoU against fp32 torch eager on a generated road scene
        assert m.mask_iou is not None
        if not m.engine.endswith("int8"):
            assert m.mask_iou >= MIN_MASK_IOU, m
    # int8 may fall below the bound (0.97 on this 128 px scene, 0.996 at 256 px): then it is never picked
    for int8 in (m for m in loaded if m.engine.endswith("int8")):
        if not int8.usable:
            assert engines.best_engine(measured) != int8.engine
