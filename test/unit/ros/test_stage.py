"""nimblenav's ``stage`` node: which stageros command line, on which display."""
from __future__ import annotations

import pytest

pytest.importorskip("roslib")
from nimblenav.ros import stage  # noqa: E402


def test_headless_runs_the_gui_on_a_virtual_display() -> None:
    cmd, virtual = stage.stageros_command("/x/stageros", ["-g", "-u", "w.world", "__name:=stageros"])
    assert cmd == ["/x/stageros", "-u", "w.world", "__name:=stageros"] and virtual


def test_unpaced_keeps_stages_own_headless_loop() -> None:
    cmd, virtual = stage.stageros_command("/x/stageros", ["-g", "--unpaced", "-u", "w.world"])
    assert cmd == ["/x/stageros", "-g", "-u", "w.world"] and not virtual


def test_window_on_the_users_display(monkeypatch) -> None:
    monkeypatch.setenv("DISPLAY", ":7")
    assert stage.stageros_command("/x/stageros", ["-u", "w.world"]) == (["/x/stageros", "-u", "w.world"], False)
    monkeypatch.delenv("DISPLAY")
    assert stage.stageros_command("/x/stageros", ["-u", "w.world"])[1]  # no display: a virtual one


def test_missing_stage_ros_names_the_setup(monkeypatch, capsys) -> None:
    monkeypatch.setattr(stage, "find_stageros", lambda: None)
    assert stage.main(["-g", "w.world"]) == 1
    assert "./setup.sh --upstream" in capsys.readouterr().err
