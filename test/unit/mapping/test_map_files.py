"""map_server / map_saver semantics on hand-computed pixels, and write -> read round trips."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from nimblenav.mapping import map_files as mf
from nimblenav.scenes import grids


def write_yaml(tmp_path, image_name: str, **overrides) -> str:
    fields = {"image": image_name, "resolution": 0.05, "origin": "[1.0, -2.0, 0.0]", "negate": 0,
              "occupied_thresh": 0.65, "free_thresh": 0.196}
    fields.update(overrides)
    path = tmp_path / "m.yaml"
    path.write_text("".join(f"{k}: {v}\n" for k, v in fields.items() if v is not None))
    return str(path)


def test_trinary_thresholds_on_grey_bytes(tmp_path):
    # occ = (255 - v)/255: 89 -> 0.651 occupied, 90 -> 0.647 unknown, 205 -> 0.196 unknown
    # (not < 0.196), 206 -> 0.192 free.
    row = np.array([[0, 89, 90, 205, 206, 255]], dtype=np.uint8)
    Image.fromarray(row).save(tmp_path / "g.png")
    occ = mf.read_map(write_yaml(tmp_path, "g.png"))
    assert occ.data.tolist() == [[100, 100, -1, -1, 0, 0]]
    assert occ.origin == (1.0, -2.0, 0.0) and occ.resolution == 0.05


def test_negate_inverts_before_thresholding(tmp_path):
    row = np.array([[0, 255]], dtype=np.uint8)
    Image.fromarray(row).save(tmp_path / "g.png")
    assert mf.read_map(write_yaml(tmp_path, "g.png", negate=1)).data.tolist() == [[0, 100]]


def test_rows_are_flipped_so_grid_row_zero_is_the_image_bottom(tmp_path):
    img = np.array([[0, 0], [255, 255]], dtype=np.uint8)  # top row black
    Image.fromarray(img).save(tmp_path / "g.png")
    grid = mf.read_map(write_yaml(tmp_path, "g.png")).data
    assert grid[0].tolist() == [0, 0] and grid[1].tolist() == [100, 100]


def test_scale_mode_values_and_alpha(tmp_path):
    # grey 128: occ = 127/255 = 0.49804; ratio = (0.49804-0.196)/(0.65-0.196) = 0.66528;
    # 1 + 98 * ratio = 66.197 -> 66.
    rgba = np.array([[[128, 128, 128, 255], [128, 128, 128, 0], [255, 255, 255, 0], [0, 0, 0, 0]]],
                    dtype=np.uint8)
    Image.fromarray(rgba).save(tmp_path / "a.png")
    grid = mf.read_map(write_yaml(tmp_path, "a.png", mode="scale")).data
    # Transparency only makes mid-band pixels unknown; a transparent white pixel stays free.
    assert grid.tolist() == [[66, -1, 0, 100]]


def test_trinary_mode_averages_alpha_in(tmp_path):
    # Trinary averages all four bytes: (255*3 + 0)/4 = 191.25 -> occ 0.25 -> unknown.
    rgba = np.array([[[255, 255, 255, 0], [255, 255, 255, 255]]], dtype=np.uint8)
    Image.fromarray(rgba).save(tmp_path / "a.png")
    assert mf.read_map(write_yaml(tmp_path, "a.png")).data.tolist() == [[-1, 0]]


def test_rgb_scale_mode_treats_blue_byte_as_alpha(tmp_path):
    rgb = np.array([[[150, 150, 0], [100, 100, 100]]], dtype=np.uint8)  # avg 100 / 100
    Image.fromarray(rgb).save(tmp_path / "c.png")
    grid = mf.read_map(write_yaml(tmp_path, "c.png", mode="scale")).data
    assert grid[0, 0] == -1 and grid[0, 1] > 0


def test_raw_mode_keeps_bytes_as_int8(tmp_path):
    row = np.array([[0, 100, 200]], dtype=np.uint8)
    Image.fromarray(row).save(tmp_path / "g.png")
    assert mf.read_map(write_yaml(tmp_path, "g.png", mode="raw")).data.tolist() == [[0, 100, 200 - 256]]


def test_relative_image_path_resolves_against_the_yaml_folder(tmp_path, monkeypatch):
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "g.png")
    yaml_path = write_yaml(tmp_path, "g.png")
    monkeypatch.chdir("/")
    assert mf.read_map(yaml_path).data.shape == (2, 2)


@pytest.mark.parametrize("field", ["image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"])
def test_missing_required_field_is_named(tmp_path, field):
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "g.png")
    with pytest.raises(mf.MapFileError, match=f"'{field}'"):
        mf.read_map(write_yaml(tmp_path, "g.png", **{field: None}))


def test_bad_values_and_files_are_explained(tmp_path):
    Image.fromarray(np.zeros((2, 2), np.uint8)).save(tmp_path / "g.png")
    with pytest.raises(mf.MapFileError, match="mode"):
        mf.read_map(write_yaml(tmp_path, "g.png", mode="fancy"))
    with pytest.raises(mf.MapFileError, match="origin"):
        mf.read_map(write_yaml(tmp_path, "g.png", origin="[1, 2]"))
    with pytest.raises(mf.MapFileError, match="does not exist"):
        mf.read_map(write_yaml(tmp_path, "missing.png"))
    (tmp_path / "text.png").write_text("not an image")
    with pytest.raises(mf.MapFileError, match="not a readable image"):
        mf.read_map(write_yaml(tmp_path, "text.png"))
    with pytest.raises(mf.MapFileError, match="does not exist"):
        mf.read_map(str(tmp_path / "nope.yaml"))


def test_written_files_are_byte_for_byte_map_saver(tmp_path):
    grid = np.array([[0, 25, 26, 64], [65, 100, -1, 0]], dtype=np.int8)  # row 0 = bottom
    image_path, yaml_path = mf.write_map(str(tmp_path / "arena"), grid, 0.05, (-1.5, 2.25, 0.0))
    header = b"P5\n# CREATOR: map_saver.cpp 0.050 m/pix\n4 2\n255\n"
    # Top image row is grid row 1; 0..free -> 254, >= occ -> 0, else 205.
    assert Path(image_path).read_bytes() == header + bytes([0, 0, 205, 254, 254, 254, 205, 205])
    assert Path(yaml_path).read_text() == ("image: arena.pgm\nresolution: 0.050000\n"
                                      "origin: [-1.500000, 2.250000, 0.000000]\nnegate: 0\n"
                                      "occupied_thresh: 0.65\nfree_thresh: 0.196\n\n")


@pytest.mark.parametrize("image_format", ["pgm", "png"])
def test_write_read_round_trip(tmp_path, image_format):
    rng = np.random.default_rng(3)
    grid = rng.choice(np.array([-1, 0, 100], dtype=np.int8), size=(37, 51))
    _, yaml_path = mf.write_map(str(tmp_path / "m"), grid, 0.1, (3.0, 4.0, 0.0), image_format=image_format)
    back = mf.read_map(yaml_path)
    np.testing.assert_array_equal(back.data, grid)
    assert back.resolution == pytest.approx(0.1) and back.origin == (3.0, 4.0, 0.0)


def test_grid_from_mask_flips_and_marks_unknown():
    free = np.array([[True, False], [True, True]])
    unknown = np.array([[False, False], [False, True]])
    assert mf.grid_from_mask(free, unknown).tolist() == [[0, -1], [0, 100]]


def test_failed_write_keeps_previous_map(tmp_path, monkeypatch):
    grid = np.zeros((3, 3), np.int8)
    _, yaml_path = mf.write_map(str(tmp_path / "m"), grid, 0.05)
    before = Path(yaml_path).read_text()

    def explode(*_args, **_kw):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", explode)
    with pytest.raises(OSError):
        mf.write_map(str(tmp_path / "m"), grid, 0.5)
    assert Path(yaml_path).read_text() == before
    assert sorted(os.listdir(tmp_path)) == ["m.pgm", "m.yaml"]  # no temp files left behind


def test_world_cell_conversions():
    occ = mf.OccupancyMap(np.zeros((10, 20), np.int8), 0.5, (-1.0, 2.0, 0.0))
    assert occ.world_to_cell(-1.0, 2.0) == (0, 0)
    assert occ.world_to_cell(8.9, 6.9) == (9, 19)
    assert occ.cell_to_world(0, 0) == (-0.75, 2.25)
    assert not occ.contains(-1.01, 2.0)


def test_shipped_test_maps_are_the_generator_output(tmp_path):
    maps_dir = os.path.join(os.path.dirname(__file__), "..", "..", "..", "maps", "test")
    for yaml_path in grids.write_all(str(tmp_path)):
        name = os.path.basename(yaml_path)
        for suffix in (".yaml", ".pgm"):
            fresh = Path(yaml_path[: -len(".yaml")] + suffix).read_bytes()
            shipped = Path(maps_dir, name[: -len(".yaml")] + suffix).read_bytes()
            assert fresh == shipped, f"maps/test/{name}: regenerate with python -m nimblenav.scenes.grids maps/test"


def test_provenance_is_recorded_and_the_file_still_loads(tmp_path):
    grid = np.array([[0, 100], [-1, 0]], dtype=np.int8)
    record = {"method": "controlled", "map_rule": "paper", "sigma_rule": "paper", "sigma": [7.8, 7.8],
              "scale": "roi 36x28px = 0.178 m"}
    _, yaml_path = mf.write_map(str(tmp_path / "m"), grid, 0.05, (1.0, 2.0, 0.0), provenance=record)
    text = Path(yaml_path).read_text()
    # map_saver's lines come first, unchanged; the record is one extra top-level mapping, which
    # map_server (it reads doc["image"], doc["resolution"] ... by name) never looks at.
    assert text.startswith("image: m.pgm\nresolution: 0.050000\norigin: [1.000000, 2.000000, 0.000000]\n"
                           "negate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n\n")
    assert "\nnimblenav:\n  method: controlled\n  map_rule: paper\n" in text
    back = mf.read_map(yaml_path)
    np.testing.assert_array_equal(back.data, grid)
    assert back.origin == (1.0, 2.0, 0.0) and back.spec.mode == "trinary"
    assert mf.read_provenance(yaml_path) == record
    # A map without one (map_saver's, the shipped test maps) has an empty record.
    _, plain = mf.write_map(str(tmp_path / "plain"), grid, 0.05)
    assert mf.read_provenance(plain) == {}


def test_a_malformed_provenance_is_named(tmp_path):
    (tmp_path / "m.pgm").write_bytes(b"P5\n1 1\n255\n\xfe")
    path = write_yaml(tmp_path, "m.pgm")
    with open(path, "a") as handle:
        handle.write("nimblenav: [1, 2]\n")
    assert mf.read_map(path).data.shape == (1, 1)  # map_server's fields are all that a reader needs
    with pytest.raises(mf.MapFileError, match="'nimblenav' must be a mapping"):
        mf.read_provenance(path)
