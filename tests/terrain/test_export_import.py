"""Rebuildable testbeds: STL export read back with trimesh, the cut list round trip, heightmap
images, and the ``hexapod-gym terrain`` command."""

import numpy as np
import pytest
import trimesh
from PIL import Image

from hexapod_gym.cli import main as cli_main
from hexapod_gym.terrain import export
from hexapod_gym.terrain.blocks import FRAME_DEPTH_M, BlockField
from hexapod_gym.terrain.heightfield import HeightfieldTerrain, read_heightmap_image
from hexapod_gym.terrain.ladder import ladder_field
from hexapod_gym.terrain.registry import make_terrain, terrain_from_spec


@pytest.mark.parametrize("ascii_", (False, True))
def test_block_field_stl_is_watertight_with_the_blocks_volume_and_bounds(tmp_path, ascii_):
    field = ladder_field(5, 20003)
    gap = export.DEFAULT_GAP_M
    path = export.write_stl(export.terrain_triangles(field, gap), tmp_path / "f.stl",
                            ascii=ascii_)
    mesh = trimesh.load(path)
    assert mesh.is_watertight and mesh.is_winding_consistent
    n_blocks = int((field.heights_cm > 0).sum())
    assert len(mesh.faces) == 12 * n_blocks
    side = field.block_size_m - gap
    expected = float((side ** 2 * field.heights_cm / 100).sum())
    assert mesh.volume == pytest.approx(expected, rel=1e-5)
    lo, hi = mesh.bounds
    tops = field.block_top_m()
    assert lo[2] == pytest.approx(-FRAME_DEPTH_M, abs=1e-6)
    assert hi[2] == pytest.approx(tops.max(), abs=1e-6)
    half = field.field_size_m[0] / 2 - gap / 2
    assert lo[0] == pytest.approx(-half, abs=1e-6) and hi[0] == pytest.approx(half, abs=1e-6)


def test_heightfield_and_step_stls_are_closed_solids(tmp_path):
    hf = make_terrain("smooth_random", seed=2)
    mesh = trimesh.load(export.write_stl(export.terrain_triangles(hf), tmp_path / "h.stl"))
    assert mesh.is_watertight and mesh.volume > 0
    assert mesh.bounds[1][2] == pytest.approx(hf.heights_m.max(), abs=1e-6)
    step = make_terrain("step_up")
    mesh = trimesh.load(export.write_stl(export.terrain_triangles(step), tmp_path / "s.stl"))
    assert mesh.volume == pytest.approx(3.0 * 3.0 * 0.03, rel=1e-5)
    with pytest.raises(ValueError, match="nothing to export"):
        export.terrain_triangles(make_terrain("flat"))
    with pytest.raises(ValueError, match="gap_m"):
        export.terrain_triangles(make_terrain("table_e1"), gap_m=0.1)


def test_cut_list_round_trips_through_the_csv_importer(tmp_path):
    for field in (make_terrain("table_e1"), ladder_field(7, 20001)):
        path = export.write_cut_list(field, tmp_path / "cut.csv")
        back = BlockField.from_csv(path)
        assert np.array_equal(back.heights_cm, field.heights_cm)
    text = (tmp_path / "cut.csv").read_text()
    assert "block top = height - 1.6 cm" in text
    assert export.sheet_stack_cm(9.0) == ([5.0, 3.0, 1.0], 0.0)
    assert export.sheet_stack_cm(2.4) == ([1.0, 1.0], 0.4)


def test_bad_block_field_files_give_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no block field file"):
        BlockField.from_csv(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2,x\n3,4,5\n")
    with pytest.raises(ValueError, match="not a CSV grid of heights in cm"):
        BlockField.from_csv(bad)
    neg = tmp_path / "neg.csv"
    neg.write_text("1,2\n-3,4\n")
    with pytest.raises(ValueError, match="non-negative"):
        BlockField.from_csv(neg)


def test_heightmap_image_import(tmp_path):
    grey = np.array([[0, 255, 128], [64, 32, 255]], dtype=np.uint8)
    Image.fromarray(grey).save(tmp_path / "m.png")
    h = read_heightmap_image(tmp_path / "m.png", 0.1)
    assert h.shape == (2, 3)
    assert h[0, 1] == pytest.approx(0.1) and h[1, 0] == pytest.approx(0.1 * 64 / 255)
    deep = (np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000)
    Image.fromarray(deep).save(tmp_path / "d.png")
    h16 = read_heightmap_image(tmp_path / "d.png", 1.0)
    assert h16[2, 3] == pytest.approx(55000 / 65535)
    t = HeightfieldTerrain.from_image(tmp_path / "m.png", 0.1, spacing_m=0.05,
                                      origin_xy_m=(0.0, 0.0))
    assert t.height_at(0.0, 0.05) == pytest.approx(0.1)
    assert isinstance(terrain_from_spec(str(tmp_path / "m.png"), height_scale_m=0.1),
                      HeightfieldTerrain)
    with pytest.raises(ValueError, match="needs a height scale"):
        terrain_from_spec(str(tmp_path / "m.png"))
    (tmp_path / "junk.png").write_text("not an image")
    with pytest.raises(ValueError, match="not an image"):
        read_heightmap_image(tmp_path / "junk.png", 0.1)
    with pytest.raises(FileNotFoundError, match="no heightmap image"):
        read_heightmap_image(tmp_path / "none.png", 0.1)


def test_terrain_cli_export_and_info(tmp_path, capsys):
    stl, cut = tmp_path / "l6.stl", tmp_path / "l6.csv"
    assert cli_main(["terrain", "export", "ladder:6", "--seed", "20000", "--stl", str(stl),
                     "--cut-list", str(cut), "--ascii"]) == 0
    assert trimesh.load(stl).is_watertight
    assert np.array_equal(BlockField.from_csv(cut).heights_cm, ladder_field(6, 20000).heights_cm)
    assert cli_main(["terrain", "info", str(cut), "--json", str(tmp_path / "i.json")]) == 0
    out = capsys.readouterr().out
    assert "RMS height" in out and "radial PSD" in out
    assert cli_main(["terrain", "info", "slope_up:15"]) == 0
    assert "RMS slope" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        cli_main(["terrain", "info", "ladder:12"])
    assert "ladder level must be in 0..11" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli_main(["terrain", "export", "slope_up", "--cut-list", str(cut)])
    assert "not a block field" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli_main(["terrain", "info", "nosuch"])
    assert "terrain must be one of" in capsys.readouterr().err
