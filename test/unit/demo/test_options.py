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
    (["--checkpoint", "/nonexistent/unet.pt"], "--method unet"),
    (["--method", "unet", "--checkpoint", "/nonexistent/unet.pt"], "no such file"),
    (["--image", "/nonexistent/overhead.png"], "no such file"),
    (["--scale", "furlongs:3"], "--scale"),
    (["--map-rule", "otsu"], "--map-rule"),
    (["--sigma-rule", "matlab"], "--sigma-rule"),
])
def test_bad_options_exit_2_naming_the_problem(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        parse_options(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


def test_paper_rules_are_options_and_default_to_refined_opencv(tmp_path):
    opts = parse_options([])
    assert (opts.map_rule, opts.sigma_rule) == ("refined", "opencv")
    opts = parse_options(["--map-rule", "paper", "--sigma-rule", "paper"])
    assert (opts.map_rule, opts.sigma_rule) == ("paper", "paper")


def test_rules_with_the_unet_are_refused(tmp_path, capsys):
    weights = tmp_path / "unet.pt"
    weights.write_bytes(b"")
    parse_options(["--method", "unet", "--checkpoint", str(weights)])  # the defaults are fine
    with pytest.raises(SystemExit):
        parse_options(["--method", "unet", "--checkpoint", str(weights), "--map-rule", "paper"])
    assert "--map-rule and --sigma-rule choose the controlled pipeline's map" in capsys.readouterr().err


def test_unet_without_checkpoint_uses_the_shipped_one():
    opts = parse_options(["--method", "unet"])
    assert opts.method == "unet" and opts.checkpoint is None  # the generator resolves the shipped file


@pytest.mark.parametrize("argv, needle", [
    (["--hosts", "2", "--robots", "3"], "one robot on each host"),
    (["--hosts", "-1"], "--hosts must be"),
    (["--hosts", "2", "--rviz"], "not tried with --uav or --rviz"),
])
def test_bad_hosts_options_are_refused(argv, needle, capsys):
    with pytest.raises(SystemExit) as exc:
        parse_options(argv)
    assert exc.value.code == 2
    assert needle in capsys.readouterr().err


@pytest.mark.skipif(os.geteuid() != 0, reason="--hosts needs root")
def test_hosts_sets_one_robot_per_host():
    opts = parse_options(["--hosts", "3"])
    assert opts.hosts == 3 and opts.robots == 3
    assert parse_options([]).hosts == 0
