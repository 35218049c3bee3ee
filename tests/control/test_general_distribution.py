"""General foot force distribution (§8.3.3, issue 18): reductions to eq 6.35 / eq 7.2, limits
inside the solution, the F_z-first priority, infeasible support sets, force_valid masking."""

import itertools

import numpy as np
import pytest
from scipy.optimize import minimize

from hexapod_gym.control.force_distribution import (
    ForceDistributor,
    equilibrium_matrix,
    general_distribution,
    restricted_rule,
    resultant,
    standing_distribution,
    tripod_distribution,
)
from hexapod_gym.control.params import (
    DistributionParams,
    replace_nested,
    walking_params,
)
from hexapod_gym.robot import geometry

WALK = walking_params().distribution  # [-5, 45] N, Table 7.3
GENERAL = replace_nested(walking_params(), distribution__method="general").distribution
UNLIMITED = DistributionParams(method="general")


def _feet(height=geometry.WALKING_BODY_HEIGHT_M):
    return geometry.initial_foot_positions_body(height)[:, :2]


def _mask(legs):
    m = np.zeros(6, dtype=bool)
    m[list(legs)] = True
    return m


def _wrenches(rng, n, f=(10, 40), m=1.0):
    return [np.array([rng.uniform(*f), rng.uniform(-m, m), rng.uniform(-m, m)])
            for _ in range(n)]


@pytest.mark.parametrize("height", [geometry.STANDING_BODY_HEIGHT_M,
                                    geometry.WALKING_BODY_HEIGHT_M])
def test_six_legs_standing_layout_is_eq_6_35(height):
    rng = np.random.default_rng(0)
    feet = _feet(height)
    for w in _wrenches(rng, 50, (5, 60), 2.0):
        np.testing.assert_allclose(general_distribution(w, feet, np.ones(6, bool), UNLIMITED),
                                   standing_distribution(w, feet), atol=1e-9)


def test_six_legs_within_limits_is_eq_6_35():
    rng = np.random.default_rng(1)
    feet = _feet()
    for w in _wrenches(rng, 50, (15, 40), 1.0):
        ref = standing_distribution(w, feet)
        assert ref.min() > -5 and ref.max() < 45
        np.testing.assert_allclose(general_distribution(w, feet, np.ones(6, bool), GENERAL),
                                   ref, atol=1e-9)


@pytest.mark.parametrize("tripod", [geometry.TRIPOD_A, geometry.TRIPOD_B, (0, 1, 5), (2, 3, 4)])
def test_three_legs_is_eq_7_2_where_no_limit_active(tripod):
    rng = np.random.default_rng(2)
    feet = _feet() + rng.normal(0, 0.01, (6, 2))  # measured feet, not the nominal layout
    legs = _mask(tripod)
    checked = 0
    for w in _wrenches(rng, 60, (10, 40), 1.5):
        ref = tripod_distribution(w, feet, legs)
        if ref.min() <= -5 or ref.max() >= 45:
            continue
        checked += 1
        np.testing.assert_allclose(general_distribution(w, feet, legs, GENERAL), ref, atol=1e-9)
    assert checked > 20


def test_four_and_five_legs_realise_the_wrench_and_prefer_the_rule():
    rng = np.random.default_rng(3)
    feet = _feet() + rng.normal(0, 0.01, (6, 2))
    for legs in [(0, 2, 3, 5), (0, 1, 2, 4), (0, 1, 2, 3, 4), (1, 2, 3, 4, 5)]:
        sel = _mask(legs)
        for w in _wrenches(rng, 10, (15, 35), 0.8):
            f = general_distribution(w, feet, sel, GENERAL)
            assert np.all(f[~sel] == 0)
            np.testing.assert_allclose(resultant(f, feet), w, atol=1e-9)
            # the minimum change of the restricted rule: f - f_rule in the row space of P
            p = equilibrium_matrix(feet[sel])
            d = (f - restricted_rule(w, feet, sel))[sel]
            coef = np.linalg.lstsq(p.T, d, rcond=None)[0]
            np.testing.assert_allclose(p.T @ coef, d, atol=1e-9)


def test_limits_enforced_inside_the_solution_wrench_exact_when_feasible():
    feet = _feet()
    sel = np.ones(6, dtype=bool)
    w = np.array([40.0, 8.0, -6.0])  # eq 6.35 would ask for -11.8 N on one leg
    assert standing_distribution(w, feet).min() < -5
    f = general_distribution(w, feet, sel, GENERAL)
    assert f.min() >= -5 - 1e-12 and f.max() <= 45 + 1e-12
    assert np.isclose(f.min(), -5)  # a limit is active
    np.testing.assert_allclose(resultant(f, feet), w, atol=1e-6)  # still realised
    clipped = np.clip(standing_distribution(w, feet), -5, 45)
    assert np.abs(resultant(clipped, feet) - w).max() > 0.5  # clipping afterwards is not


def _objective(p, w, f_rule, params):
    rw = np.array([params.force_priority, 1 / params.lever_ref_m, 1 / params.lever_ref_m])
    return lambda f: float(np.sum((rw * (p @ f - w)) ** 2) + 1e-6 * np.sum((f - f_rule) ** 2))


@pytest.mark.parametrize("legs,w", [
    ((0, 2, 4), (40.0, 8.0, -6.0)),  # moments out of reach of the tripod within the limits
    ((0, 2, 4), (20.0, 12.0, 0.0)),
    ((0, 2, 4), (140.0, 0.0, 0.0)),  # F above 3 x 45 N
    ((1, 3, 5), (30.0, -5.0, 4.0)),
    ((0, 1, 2, 3), (25.0, 6.0, 3.0)),
])
def test_infeasible_wrench_is_the_documented_optimum_f_first(legs, w):
    feet = _feet()
    sel = _mask(legs)
    w = np.asarray(w)
    f = general_distribution(w, feet, sel, GENERAL)
    assert f.min() >= -5 - 1e-12 and f.max() <= 45 + 1e-12
    p = equilibrium_matrix(feet[sel])
    obj = _objective(p, w, restricted_rule(w, feet, sel)[sel], GENERAL)
    best = min(minimize(obj, x0, bounds=[(-5, 45)] * len(legs), method="L-BFGS-B",
                         options={"ftol": 1e-15, "gtol": 1e-12}).fun
                for x0 in (np.full(len(legs), 10.0), np.full(len(legs), -4.0),
                           np.full(len(legs), 44.0)))
    assert obj(f[sel]) <= best * (1 + 1e-6) + 1e-9
    err = resultant(f, feet) - w
    f_ach = min(w[0], 45.0 * len(legs))
    assert abs(resultant(f, feet)[0] - f_ach) < 1e-3  # F_z kept as far as the limits allow
    assert abs(err[0]) <= 1e-3 + max(0.0, w[0] - 45.0 * len(legs))


def test_two_legs_and_collinear_feet_are_well_posed():
    feet = _feet()
    w = np.array([20.0, 0.5, -0.3])
    for legs in [(0, 5), (1, 4), (2, 3)]:
        f = general_distribution(w, feet, _mask(legs), GENERAL)
        assert np.all(np.isfinite(f))
        assert abs(f.sum() - 20.0) < 1e-6  # F_z first
    # three collinear feet (same y): P has rank 2, F and M_phi = y F conflict
    col = feet.copy()
    col[[0, 1, 2], 1] = -0.2
    f = general_distribution(w, col, _mask((0, 1, 2)), GENERAL)
    assert np.all(np.isfinite(f)) and abs(f.sum() - 20.0) < 1e-3  # F_z first
    assert abs(resultant(f, col)[2] - w[2]) < 1e-4  # M_theta is reachable: realised
    assert abs(resultant(f, col)[1] - (-0.2 * f.sum())) < 1e-9  # M_phi given up
    assert general_distribution(w, feet, np.zeros(6, bool), GENERAL).tolist() == [0.0] * 6


def test_every_support_set_stays_within_limits():
    rng = np.random.default_rng(4)
    feet = _feet()
    for n in range(1, 7):
        for legs in itertools.combinations(range(6), n):
            for w in _wrenches(rng, 3, (0, 150), 10.0):
                f = general_distribution(w, feet, _mask(legs), GENERAL)
                assert f.min() >= -5 - 1e-12 and f.max() <= 45 + 1e-12, (legs, w, f)


def test_distributor_general_mode_cases_and_default_unchanged():
    feet = _feet()
    w = np.array([25.0, 0.4, -0.2])
    stance = _mask((0, 2, 4))
    dflt = ForceDistributor(WALK, "walking")
    r = dflt.distribute(w, feet, stance)
    assert r.case == "tripod"
    np.testing.assert_array_equal(r.unlimited_n, tripod_distribution(w, feet, stance))
    gen = ForceDistributor(GENERAL, "walking")
    r = gen.distribute(w, feet, _mask((0, 1, 2, 4)))
    assert r.case == "general" and r.legs.tolist() == _mask((0, 1, 2, 4)).tolist()
    r = gen.distribute(w, feet, np.zeros(6, bool))
    assert r.case == "reuse_previous" and r.legs.tolist() == _mask((0, 1, 2, 4)).tolist()


def test_force_valid_masks_legs_out_of_the_set():
    feet = _feet()
    w = np.array([25.0, 0.4, -0.2])
    valid = np.ones(6, bool)
    valid[2] = False
    for params in (WALK, GENERAL):
        d = ForceDistributor(params, "walking")
        r = d.distribute(w, feet, np.ones(6, bool), valid)
        assert r.case == "general" and not r.legs[2] and r.setpoints_n[2] == 0
        np.testing.assert_allclose(resultant(r.setpoints_n, feet), w, atol=1e-9)
        r = d.distribute(w, feet, _mask((0, 2, 4)), valid)  # tripod with a bad leg: 2 legs
        assert r.legs.tolist() == _mask((0, 4)).tolist()
        assert abs(r.setpoints_n.sum() - 25.0) < 1e-3  # F_z first
    # all valid = None: the dissertation path bit for bit
    a = ForceDistributor(WALK, "walking").distribute(w, feet, _mask((0, 2, 4)), np.ones(6, bool))
    b = ForceDistributor(WALK, "walking").distribute(w, feet, _mask((0, 2, 4)))
    np.testing.assert_array_equal(a.setpoints_n, b.setpoints_n)
    assert a.case == b.case == "tripod"
    with pytest.raises(ValueError, match="force_valid"):
        ForceDistributor(WALK, "walking").distribute(w, feet, stance=np.ones(6, bool),
                                                     force_valid=np.ones(5, bool))


def test_bad_method_is_a_clear_error():
    with pytest.raises(ValueError, match="distribution method"):
        DistributionParams(method="optimal")
