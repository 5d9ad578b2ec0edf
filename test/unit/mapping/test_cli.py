"""The generate_map command line."""
from __future__ import annotations

import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from nimblenav.mapping import cli
from nimblenav.mapping.map_files import read_map, read_provenance
from nimblenav.mapping.scale import FREE
from nimblenav.scenes.arena import make_arena_scene
from nimblenav.segmentation.controlled import ControlledParams

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))


@pytest.fixture(scope="module")
def overhead(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cli")
    scene = make_arena_scene(640, 384, seed=2)
    cv2.imwrite(str(folder / "overhead.png"), scene.image)
    mask = np.zeros((100, 160), np.uint8)
    mask[10:90, 10:60] = 255  # an asymmetric free block
    cv2.imwrite(str(folder / "mask.png"), mask)
    return folder, scene


def test_controlled_auto_writes_pgm_and_yaml(overhead, capsys) -> None:
    folder, scene = overhead
    out = folder / "maps" / "arena"
    assert cli.main(["--image", str(folder / "overhead.png"), "--method", "controlled", "--scale", "auto",
                     "--out", str(out), "--debug", str(folder / "debug")]) == 0
    captured = capsys.readouterr()
    assert captured.out.count("\n") == 1 and "384x384 cells @ 0.050 m/cell" in captured.out
    assert "auto roi" in captured.err and "wrote" in captured.err
    back = read_map(str(out) + ".yaml")
    assert back.data.shape == (384, 384) and back.origin == pytest.approx((-9.6, -9.6, 0.0))
    with open(str(out) + ".yaml") as handle:
        assert handle.readline() == "image: arena.pgm\n"
    assert sorted(os.listdir(folder / "debug")) == ["arena_map.png", "arena_mask.png", "arena_overlay.png"]
    # Free area within 10 % of the ground truth's (the arena floor, in cells).
    truth_cells = scene.free.sum() * (scene.metres_per_pixel / 0.05) ** 2
    assert int((back.data == FREE).sum()) == pytest.approx(truth_cells, rel=0.1)


def test_options_yaw_canvas_origin_format(overhead, capsys) -> None:
    folder, _ = overhead
    common = ["--image", str(folder / "mask.png"), "--method", "mask", "--scale", "mpp:0.05",
              "--canvas", "200x180", "--origin", "1.5,-2"]
    assert cli.main(common + ["--out", str(folder / "flat")]) == 0
    assert cli.main(common + ["--yaw", "90", "--format", "png", "--out", str(folder / "turned")]) == 0
    flat, turned = read_map(str(folder / "flat.yaml")), read_map(str(folder / "turned.yaml"))
    assert flat.data.shape == (180, 200)
    assert flat.origin == pytest.approx((1.5, -2.0, 0.0))
    assert os.path.exists(folder / "turned.png")
    # Counter-clockwise seen from above: the free block's extent swaps axes.
    rows, cols = np.nonzero(flat.data == FREE)
    trows, tcols = np.nonzero(turned.data == FREE)
    assert (np.ptp(rows), np.ptp(cols)) == (np.ptp(tcols), np.ptp(trows))
    capsys.readouterr()


@pytest.mark.parametrize(
    "argv",
    [
        ["--method", "sam"],
        ["--scale", "metres:3"],
        ["--canvas", "0"],
        ["--origin", "somewhere"],
        ["--map-rule", "otsu"],
        ["--sigma-rule", "matlab"],
        ["--relative-threshold", "2"],
        ["--blur-ksize", "54"],
        ["--method", "mask", "--map-rule", "paper"],
    ],
)
def test_bad_arguments_exit_2(overhead, argv, capsys) -> None:
    folder, _ = overhead
    with pytest.raises(SystemExit) as info:
        cli.main(["--image", str(folder / "overhead.png"), "--out", str(folder / "x")] + argv)
    assert info.value.code == 2
    assert "error" in capsys.readouterr().err


def test_failures_exit_1_with_reason(overhead, capsys) -> None:
    folder, _ = overhead
    assert cli.main(["--image", str(folder / "missing.png"), "--out", str(folder / "x")]) == 1
    assert "does not exist" in capsys.readouterr().err
    # A binary mask has no robot in it: auto scale cannot work, and says what to do instead.
    assert cli.main(["--image", str(folder / "mask.png"), "--method", "mask", "--out", str(folder / "x")]) == 1
    assert "roi:X,Y,W,H" in capsys.readouterr().err
    assert cli.main(["--image", str(folder / "mask.png"), "--method", "mask", "--scale", "mpp:1",
                     "--out", str(folder / "x")]) == 1
    assert "--fit grow" in capsys.readouterr().err
    assert not os.path.exists(str(folder / "x.yaml"))


def test_script_entry_point(overhead) -> None:
    folder, _ = overhead
    proc = subprocess.run([sys.executable, os.path.join(REPO, "scripts", "generate_map"), "--image",
                           str(folder / "mask.png"), "--method", "mask", "--scale", "mpp:0.01", "-q",
                           "--out", str(folder / "script")], capture_output=True, text=True, timeout=60, check=False,
                          env=dict(os.environ, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", "")))
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == "" and "map 384x384" in proc.stdout
    assert os.path.exists(folder / "script.pgm")


def test_controlled_options_reach_the_config_under_their_own_names() -> None:
    parser = cli.build_parser()
    base = ["--image", "x.png", "--out", "y"]
    default = cli.config_from_args(parser.parse_args(base)).controlled
    assert default == ControlledParams()
    args = parser.parse_args(base + ["--map-rule", "paper", "--sigma-rule", "paper", "--sigma", "3.5",
                                     "--roi-point", "40", "30", "--relative-threshold", "0.3",
                                     "--fill-holes-px", "0", "--no-roi-hull", "--dilate-ksize", "3",
                                     "--blur-ksize", "31", "--second-blur-ksize", "41"])
    got = cli.config_from_args(args).controlled
    assert got == ControlledParams(map_rule="paper", sigma_rule="paper", sigma=3.5, roi_mode="point",
                                   roi_point=(40, 30), relative_threshold=0.3, fill_holes_px=0,
                                   roi_hull=False, dilate_ksize=3, blur_ksize=31, second_blur_ksize=41)


def test_bad_rule_message_names_the_choices(overhead, capsys) -> None:
    folder, _ = overhead
    with pytest.raises(SystemExit):
        cli.main(["--image", str(folder / "overhead.png"), "--out", str(folder / "x"), "--method", "mask",
                  "--sigma-rule", "paper"])
    assert "controlled options (sigma_rule) apply to method 'controlled' only" in capsys.readouterr().err


def test_yaml_records_the_rules_that_made_the_map(overhead, capsys) -> None:
    folder, scene = overhead
    x, y, w, h = scene.marker_box
    out = str(folder / "paper")
    assert cli.main(["--image", str(folder / "overhead.png"), "--scale", f"roi:{x},{y},{w},{h}", "--map-rule",
                     "paper", "--sigma-rule", "paper", "-q", "--out", out]) == 0
    capsys.readouterr()
    record = read_provenance(out + ".yaml")
    assert (record["method"], record["map_rule"], record["sigma_rule"]) == ("controlled", "paper", "paper")
    assert record["scale"].startswith("roi ") and read_map(out + ".yaml").data.shape == (384, 384)
