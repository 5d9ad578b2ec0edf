"""Atomic writes: all or nothing, and ordinary file permissions."""
from __future__ import annotations

import os
import stat

import pytest

from nimblenav.io_utils import atomic_write, atomic_write_text


def test_new_file_gets_umask_permissions_and_existing_file_keeps_its_mode(tmp_path):
    old = os.umask(0o022)
    try:
        path = tmp_path / "a.txt"
        atomic_write_text(path, "one")
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o644
        os.chmod(path, 0o600)
        atomic_write_text(path, "two")
        assert stat.S_IMODE(os.stat(path).st_mode) == 0o600 and path.read_text() == "two"
    finally:
        os.umask(old)


def test_exception_leaves_previous_content_and_no_temp_file(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "kept")
    with pytest.raises(RuntimeError), atomic_write(path, "w") as handle:
        handle.write("partial")
        raise RuntimeError("crash mid-write")
    assert path.read_text() == "kept" and os.listdir(tmp_path) == ["a.txt"]
