"""U-Net tests never touch the user's engine cache: each test gets its own under tmp_path."""
from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _private_engine_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NIMBLENAV_UNET_ENGINE_CACHE", str(tmp_path / "engine_cache" / "unet_engines.json"))
