"""The demo's options: the README run by default, bad values refused naming the problem."""
from __future__ import annotations

import os

import pytest

from nimblenav.demo.options import parse_options


def test_defaults_are_the_readme_run():
    opts = parse_options([])
    assert opts.image is None and opts.method == "controlled" and opts.scale == "auto"
    assert opts.robots == 2 and opts.rviz is False and opts.nav == "auto" and opts.sim == "lite"
    assert opts.out == os.path.abspath("out/demo")


@pytest.mark.parametrize("argv, needle", [
    (["--robots", "0"], "--robots"),
    (["--goals-per-robot", "0"], "--goals-per-robot"),
    (["--timeout", "-3"], "--timeout"),
    (["--goal-timeout", "inf"], "--goal-timeout"),
    (["--sim-speed", "nan"], "--sim-speed"),
    (["--method", "unet"], "--checkpoint"),
    (["--method", "unet", "--checkpoint", "/nonexistent/unet.pt"], "no such file"),
    (["--image", "/nonexistent/overhead.png"], "no such file"),
    (["--scale", "furlongs:3"], "--scale"),
])
def test_bad_options_exit_2_naming_the_problem(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        parse_options(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err
