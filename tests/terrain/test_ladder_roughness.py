"""The terrain ladder (levels, determinism, curriculum) and the roughness figures."""

import itertools

import numpy as np
import pytest

from hexapod_gym.terrain import ladder
from hexapod_gym.terrain.blocks import TABLE_E1_CM, BlockField
from hexapod_gym.terrain.registry import LADDER_TERRAINS, make_terrain
from hexapod_gym.terrain.roughness import (
    LEG_LENGTH_M,
    describe,
    grid_statistics,
    radial_psd,
)


def test_ladder_fields_are_deterministic_per_level_and_seed():
    a = ladder.ladder_heights_cm(4, 20000)
    assert np.array_equal(a, ladder.ladder_heights_cm(4, 20000))
    assert not np.array_equal(a, ladder.ladder_heights_cm(4, 20001))
    assert not np.array_equal(a, ladder.ladder_heights_cm(5, 20000))
    assert np.array_equal(make_terrain("ladder_4", 20000).heights_cm, a)
    assert np.allclose(a, np.round(a, 1))  # whole mm


def test_ladder_difficulty_rises_with_level_for_every_seed():
    for seed in (0, 7, 20000):
        stats = [grid_statistics(ladder.ladder_field(lv, seed).block_top_m(), 0.075)
                 for lv in range(ladder.N_LEVELS)]
        rms = [s.rms_height_m for s in stats]
        rng = [s.height_range_m for s in stats]
        assert all(b > a for a, b in itertools.pairwise(rms)), rms
        assert all(b > a for a, b in itertools.pairwise(rng)), rng
    h0 = ladder.ladder_heights_cm(0, 3)
    h9 = ladder.ladder_heights_cm(ladder.N_LEVELS - 1, 3)
    assert np.ptp(h0) <= 0.5 + 1e-9 and h0.min() >= 0
    assert np.ptp(h9) > 15.0  # beyond the 7.5 cm walking leg lift
    # Table E.1 (range 8 cm, Appendix E-2 std 1.8 cm) is the 8 cm level
    assert ladder.height_range_m(6) == pytest.approx(0.08)
    assert np.std(ladder.ladder_heights_cm(6, 1)) == pytest.approx(np.std(TABLE_E1_CM), rel=0.25)


def test_ladder_scales_with_the_leg_length():
    small = ladder.ladder_field(5, 11)
    big = ladder.ladder_field(5, 11, leg_length_m=1.5 * LEG_LENGTH_M)
    assert big.block_size_m == pytest.approx(1.5 * small.block_size_m)
    assert small.block_size_m == pytest.approx(0.075)
    rel_small = grid_statistics(small.heights_cm / 100, small.block_size_m).relative()
    rel_big = grid_statistics(big.heights_cm / 100, big.block_size_m,
                              1.5 * LEG_LENGTH_M).relative()
    assert rel_big["rms_height"] == pytest.approx(rel_small["rms_height"], rel=0.02)


def test_ladder_rejects_bad_levels_and_seeds():
    with pytest.raises(ValueError, match="ladder level must be in 0..11"):
        ladder.ladder_field(12, 0)
    with pytest.raises(ValueError, match="ladder level"):
        ladder.ladder_field(-1, 0)
    with pytest.raises(ValueError, match="ladder seed"):
        ladder.ladder_heights_cm(2, -3)
    with pytest.raises(ValueError, match="levels"):
        ladder.parse_levels("3-1")
    with pytest.raises(ValueError, match="0..11"):
        ladder.parse_levels("0-12")
    assert ladder.parse_levels("0-2,5") == [0, 1, 2, 5]
    assert len(LADDER_TERRAINS) == ladder.N_LEVELS


def test_curriculum_moves_levels_up_on_success_and_down_on_failure():
    cur = ladder.TerrainCurriculum(4, max_init_level=0, seed=1)
    assert cur.levels.tolist() == [0, 0, 0, 0]
    cur.update(np.array([True, True, False, False]), np.array([False, False, True, False]))
    assert cur.levels.tolist() == [1, 1, 0, 0]
    cur.update(np.array([True]), np.array([False]), robots=np.array([0]))
    assert cur.levels.tolist() == [2, 1, 0, 0]
    cur.levels[:] = ladder.N_LEVELS - 1
    cur.update(np.ones(4, bool), np.zeros(4, bool))  # past the top: a random level
    assert np.all((cur.levels >= 0) & (cur.levels < ladder.N_LEVELS))
    again = ladder.TerrainCurriculum(4, max_init_level=0, seed=1)
    again.update(np.array([True, True, False, False]), np.array([False, False, True, False]))
    again.update(np.array([True]), np.array([False]), robots=np.array([0]))
    again.levels[:] = ladder.N_LEVELS - 1
    again.update(np.ones(4, bool), np.zeros(4, bool))
    assert np.array_equal(again.levels, cur.levels)  # seeded
    assert isinstance(cur.field(0, 20000), BlockField)
    with pytest.raises(ValueError, match="both succeed and fail"):
        cur.update(np.ones(4, bool), np.ones(4, bool))
    with pytest.raises(ValueError, match="one entry per robot"):
        cur.update(np.ones(3, bool), np.zeros(3, bool))


def test_roughness_of_a_flat_grid_is_zero():
    s = grid_statistics(np.full((20, 20), 0.3), 0.01)
    assert s.rms_height_m == pytest.approx(0, abs=1e-15)
    assert (s.height_range_m, s.max_step_m, s.rms_slope) == (0, 0, 0)
    _, psd = radial_psd(np.full((32, 32), 0.3), 0.01)
    assert np.all(psd < 1e-25)


def test_a_sinusoid_has_its_psd_peak_at_its_wavenumber():
    spacing, n, wavelength, amp = 0.01, 128, 0.16, 0.02
    x = spacing * np.arange(n)
    h = amp * np.sin(2 * np.pi * x / wavelength)[:, None] * np.ones((1, n))
    k, psd = radial_psd(h, spacing, length_scale_m=LEG_LENGTH_M)
    peak = k[np.argmax(psd)] / LEG_LENGTH_M  # back to cycles/m
    bin_width = 0.5 / spacing / (n // 2)
    assert abs(peak - 1 / wavelength) <= bin_width
    s = grid_statistics(h, spacing)
    assert s.rms_height_m == pytest.approx(amp / np.sqrt(2), rel=1e-6)
    assert s.height_range_m == pytest.approx(2 * amp, rel=0.01)
    # RMS slope of A sin(2 pi x / L): A 2 pi / L / sqrt(2) (forward differences: ~1 % low)
    assert s.rms_slope == pytest.approx(amp * 2 * np.pi / wavelength / np.sqrt(2), rel=0.02)
    # the same field scaled with the robot has the same relative spectrum
    k2, psd2 = radial_psd(2 * h, 2 * spacing, length_scale_m=2 * LEG_LENGTH_M)
    assert np.allclose(k2, k) and np.allclose(psd2, psd)


def test_describe_a_block_field_and_bad_grids():
    d = describe(make_terrain("table_e1"))
    assert d["statistics"]["height_range_m"] == pytest.approx(0.08)
    assert d["statistics"]["max_step_m"] == pytest.approx(0.07)
    assert len(d["psd"]["k_cycles_per_leg_length"]) == len(d["psd"]["psd_per_leg_length4"])
    with pytest.raises(ValueError, match="2-D grid"):
        grid_statistics(np.zeros(5), 0.01)
    with pytest.raises(ValueError, match="spacing_m"):
        radial_psd(np.zeros((4, 4)), 0.0)
    with pytest.raises(ValueError, match="non-finite"):
        grid_statistics(np.array([[0, np.nan], [0, 0]]), 0.01)
