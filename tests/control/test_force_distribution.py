"""Foot force distribution: eq 6.35-6.36 (standing), eq 7.2 and §7.2.3.2 fallbacks (walking)."""

import itertools

import numpy as np
import pytest

from hexapod_gym.control.force_distribution import (
    ForceDistributor,
    equilibrium_matrix,
    resultant,
    standing_distribution,
    tripod_distribution,
)
from hexapod_gym.control.params import DistributionParams, walking_params
from hexapod_gym.robot import geometry

RNG = np.random.default_rng(0)  # test data only; the controller has no randomness


def symmetric_layout(a, b, c):
    """Corners at (+-a, +-b), middles at (0, +-c), in our leg order RR RM RF LR LM LF."""
    return np.array([[-a, -b], [0, -c], [a, -b], [-a, b], [0, c], [a, b]], dtype=float)


def test_standing_reproduces_vmc_exactly_on_symmetric_layouts():
    layouts = [geometry.initial_foot_positions_body(0.042)[:, :2]]
    layouts += [
        symmetric_layout(*RNG.uniform([0.1, 0.08, 0.15], [0.3, 0.2, 0.3])) for _ in range(20)
    ]
    for xy in layouts:
        for _ in range(10):
            vmc = RNG.uniform([-10, -5, -5], [60, 5, 5])
            f = standing_distribution(vmc, xy)
            np.testing.assert_allclose(resultant(f, xy), vmc, atol=1e-9)
            # the same check written out (eq 6.30): sum f, sum f*y, -sum f*x
            assert f.sum() == pytest.approx(vmc[0])
            assert (f * xy[:, 1]).sum() == pytest.approx(vmc[1])
            assert -(f * xy[:, 0]).sum() == pytest.approx(vmc[2])


def test_standing_middle_legs_take_no_pitch_moment():
    xy = geometry.initial_foot_positions_body(0.042)[:, :2]
    f = standing_distribution([0.0, 0.0, 4.0], xy)
    mid = list(geometry.MIDDLE_LEGS)
    np.testing.assert_allclose(f[mid], 0.0)
    # positive pitch moment (nose down) loads the rear feet: -sum f x > 0
    rear = xy[:, 0] < 0
    assert np.all(f[rear] > 0) and np.all(f[~rear & (xy[:, 0] > 0)] < 0)
    # eq 6.35 form: -(M/4)/x for the corners
    corners = [i for i in range(6) if i not in mid]
    np.testing.assert_allclose(f[corners], -(4.0 / 4) / xy[corners, 0])
    # roll moment: (M/6)/y on every leg, positive on the left
    f = standing_distribution([0.0, 3.0, 0.0], xy)
    np.testing.assert_allclose(f, (3.0 / 6) / xy[:, 1])


def test_tripod_matches_numpy_solve():
    xy = geometry.initial_foot_positions_body(0.072)[:, :2] + RNG.uniform(-0.04, 0.04, (6, 2))
    for legs in (geometry.TRIPOD_A, geometry.TRIPOD_B):
        sel = np.zeros(6, bool)
        sel[list(legs)] = True
        for _ in range(10):
            vmc = RNG.uniform([0, -5, -5], [60, 5, 5])
            f = tripod_distribution(vmc, xy, sel)
            expected = np.linalg.solve(equilibrium_matrix(xy[sel]), vmc)
            np.testing.assert_allclose(f[sel], expected, rtol=1e-12)
            np.testing.assert_array_equal(f[~sel], 0.0)  # swing legs get zero
            np.testing.assert_allclose(resultant(f, xy), vmc, atol=1e-9)


def test_tripod_collinear_feet_do_not_crash():
    xy = np.array([[0.0, -0.2], [0, 0], [0.0, 0.2], [0, 0], [0, 0], [0, 0]])
    sel = np.array([1, 0, 1, 0, 0, 0], bool)
    sel[1] = True
    xy[1] = [0.0, 0.0]
    f = tripod_distribution([21.0, 0.0, 0.0], xy, sel)
    assert np.all(np.isfinite(f))
    assert f.sum() == pytest.approx(21.0)


def stance_mask(legs):
    m = np.zeros(6, bool)
    m[list(legs)] = True
    return m


def test_walking_fallbacks_pick_the_sets_of_7_2_3_2():
    p = walking_params().distribution
    d = ForceDistributor(p, "walking")
    xy = geometry.initial_foot_positions_body(0.072)[:, :2]
    vmc = np.array([20.9, 0.3, -0.2])

    # n = 6 (start/stop): all six with the standing rule
    r = d.distribute(vmc, xy, np.ones(6, bool))
    assert r.case == "all_six" and r.legs.all()
    np.testing.assert_allclose(r.setpoints_n, standing_distribution(vmc, xy))

    # n = 3: the stance tripod, eq 7.2
    r = d.distribute(vmc, xy, stance_mask(geometry.TRIPOD_B))
    assert r.case == "tripod"
    np.testing.assert_array_equal(r.legs, stance_mask(geometry.TRIPOD_B))
    np.testing.assert_allclose(r.setpoints_n, tripod_distribution(vmc, xy,
                                                                  stance_mask(geometry.TRIPOD_B)))

    # n < 3: the previous set (tripod B) once more, with the current F_VMC
    vmc2 = np.array([25.0, -0.1, 0.4])
    for n_stance in (2, 1, 0):
        r = d.distribute(vmc2, xy, stance_mask(list(geometry.TRIPOD_A)[:n_stance]))
        assert r.case == "reuse_previous"
        np.testing.assert_array_equal(r.legs, stance_mask(geometry.TRIPOD_B))
        np.testing.assert_allclose(
            r.setpoints_n, tripod_distribution(vmc2, xy, stance_mask(geometry.TRIPOD_B))
        )

    # 3 < n < 6: all six legs, standing rule, including the leg the gait has in swing
    for n_stance in (4, 5):
        for legs in itertools.combinations(range(6), n_stance):
            r = d.distribute(vmc, xy, stance_mask(legs))
            assert r.case == "all_six" and r.legs.all()
            np.testing.assert_allclose(r.setpoints_n, standing_distribution(vmc, xy))
    # ... and after an all-six sample, n < 3 reuses all six
    r = d.distribute(vmc, xy, np.zeros(6, bool))
    assert r.case == "reuse_previous" and r.legs.all()

    # fresh distributor: n < 3 before any set -> all six
    d.reset()
    assert d.distribute(vmc, xy, np.zeros(6, bool)).legs.all()


def test_non_tripod_three_legs_are_solved_directly():
    d = ForceDistributor(walking_params().distribution, "walking")
    xy = geometry.initial_foot_positions_body(0.072)[:, :2]
    sel = stance_mask((0, 1, 5))  # RR, RM, LF: not a gait tripod, but n = 3
    r = d.distribute([20.9, 0, 0], xy, sel)
    assert r.case == "tripod"
    np.testing.assert_allclose(resultant(r.setpoints_n, xy), [20.9, 0, 0], atol=1e-9)


def test_setpoint_limits_table_7_3():
    d = ForceDistributor(walking_params().distribution, "walking")
    xy = geometry.initial_foot_positions_body(0.072)[:, :2]
    r = d.distribute([200.0, 30.0, 0.0], xy, stance_mask(geometry.TRIPOD_A))
    assert r.unlimited_n.max() > 45 or r.unlimited_n.min() < -5
    assert r.setpoints_n.max() <= 45.0 and r.setpoints_n.min() >= -5.0
    np.testing.assert_allclose(r.setpoints_n, np.clip(r.unlimited_n, -5, 45))
    # standing parameters: no limits
    ds = ForceDistributor(DistributionParams(), "standing")
    r = ds.distribute([200.0, 30.0, 0.0], xy, np.zeros(6, bool))
    assert r.case == "standing"
    np.testing.assert_allclose(r.setpoints_n, r.unlimited_n)
