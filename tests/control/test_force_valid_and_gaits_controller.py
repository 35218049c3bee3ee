"""The controller with the issue 18 options: force_valid masking and the degraded flag, the
general distribution on a tripod walk, phase gaits; the batch for N = 1 equals it bit for bit."""

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control import PostureController
from hexapod_gym.control.force_distribution import general_distribution
from hexapod_gym.control.leg_force import WalkingLegForceController
from hexapod_gym.control.params import replace_nested, walking_params
from hexapod_gym.control.posture_controller import BatchPostureController
from hexapod_gym.core import controller as kern

sys.path.insert(0, str(Path(__file__).parent))
from test_batch_controller import _diag_equal, _readings

LEVEL = ImuReading(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), 0.0)


def _params(gait="tripod", method="dissertation"):
    return replace_nested(walking_params(), gait__gait=gait, distribution__method=method)


def _loaded_forces(ctrl, load_n=8.0):
    """Foot forces of the legs the gait has in stance (the last step's z command)."""
    f = np.zeros((6, 3))
    d = ctrl.diagnostics
    if d is None:
        f[:, 2] = load_n
    else:
        f[~d.gait_swing, 2] = load_n
    return f


def _closed_loop(ctrl, steps, command=(0.082, 0.0, 0.0), force_valid=None, hook=None):
    """Kinematic closed loop: present ticks = last goals, stance feet loaded."""
    ticks = ctrl.standing_goal_ticks().astype(float)
    diags = []
    for k in range(steps):
        goal = ctrl.step(ticks, LEVEL, _loaded_forces(ctrl), command,
                         force_valid=None if force_valid is None else force_valid(k))
        diags.append(ctrl.diagnostics)
        if hook is not None:
            hook(ctrl, k)
        ticks = goal.astype(float)
    return diags


def test_force_valid_none_and_all_true_are_the_default_bit_for_bit():
    a, b = PostureController("walking"), PostureController("walking")
    da = _closed_loop(a, 150)
    db = _closed_loop(b, 150, force_valid=lambda k: np.ones(6, dtype=bool))
    for x, y in zip(da, db, strict=True):
        _diag_equal(x, y)
    assert not any(d.degraded for d in da)


def test_invalid_leg_holds_its_delta_z_and_is_left_out():
    ctrl = PostureController("walking")
    valid = np.ones(6, dtype=bool)
    valid[4] = False  # LM (tripod A) reads wrong from step 60 on
    diags = _closed_loop(ctrl, 200, force_valid=lambda k: valid if k >= 60 else None)
    held = np.array([d.delta_z_m[4] for d in diags[60:]])
    assert np.all(held == diags[59].delta_z_m[4])
    others = np.array([d.delta_z_m[[0, 1, 2, 3, 5]] for d in diags[60:]])
    assert np.ptp(others, axis=0).max() > 1e-5  # the valid legs go on
    upd = [d for d in diags[61:] if d.vmc_updated]
    assert upd and all(not d.distribution_legs[4] and d.force_setpoints_n[4] == 0 for d in upd)
    assert all(d.force_valid.tolist() == valid.tolist() for d in diags[60:])
    # tripod A in stance with LM invalid: 2 valid stance legs -> degraded
    deg = [d.degraded for d in diags[60:]]
    stance_a = [not d.gait_swing[4] and d.gait_swing[1] for d in diags[60:]]
    assert deg == [sa or (int((~d.gait_swing & valid).sum()) < 3)
                   for sa, d in zip(stance_a, diags[60:], strict=True)]
    assert any(deg) and not all(deg)


def test_leg_controller_hold():
    p = walking_params().leg
    c = WalkingLegForceController(p, -0.153)
    z = np.full(6, -0.153)
    swing = np.zeros(6, dtype=bool)
    c.update(0.01, np.full(6, 10.0), np.full(6, 2.0), z, swing)
    out1 = c.update(0.01, np.full(6, 10.0), np.full(6, 2.0), z, swing)
    valid = np.array([True, False, True, True, True, True])
    i1 = c.integral_m
    out2 = c.update(0.01, np.full(6, 10.0), np.full(6, 40.0), z + 0.01, swing, valid)
    assert out2.delta_z_m[1] == out1.delta_z_m[1]
    assert out2.z_ref_m[1] == z[1] + 0.01 + out1.delta_z_m[1]
    assert c.integral_m[1] == i1[1] and c.integral_m[0] != i1[0]
    with pytest.raises(ValueError, match="force_valid"):
        c.update(0.01, np.zeros(6), np.zeros(6), z, swing, np.ones(3, dtype=bool))


def test_degraded_when_fewer_than_three_valid_stance_legs_standing():
    ctrl = PostureController("walking")
    valid = np.array([True, True, False, False, False, False])
    _closed_loop(ctrl, 3, command=None)
    assert not ctrl.diagnostics.degraded
    ctrl.step(ctrl.standing_goal_ticks(), LEVEL, _loaded_forces(ctrl), None, force_valid=valid)
    assert ctrl.diagnostics.degraded
    with pytest.raises(ValueError, match="force_valid"):
        ctrl.step(ctrl.standing_goal_ticks(), LEVEL, _loaded_forces(ctrl), None,
                  force_valid=np.ones(4, dtype=bool))


def test_general_distribution_on_a_tripod_walk_reduces_to_eq_7_2():
    """Along a tripod walk, every update with three stance legs and no limit active gives the
    dissertation's setpoints (1e-9 N); the n = 6 instants at the tripod swaps differ (the general
    rule makes the wrench exact on the measured, unsymmetric feet)."""
    ctrl = PostureController("walking")
    gen = _params(method="general").distribution
    checked = [0]

    def hook(c, k):
        d = c.diagnostics
        if d.vmc_updated and d.distribution_case == "tripod":
            off, size = kern.FS["base_f"]  # the dissertation's, before the limits
            base = c.batch._fs[0, off:off + size]
            if base.min() > -5 and base.max() < 45:
                g = general_distribution(d.vmc_output, d.posture.foot_positions_m[:, :2],
                                         d.distribution_legs, gen)
                np.testing.assert_allclose(g, base, atol=1e-9)
                checked[0] += 1

    _closed_loop(ctrl, 400, hook=hook)
    assert checked[0] > 20
    # closed-loop: same gait, same phases; setpoints differ only by the n = 6 corrections
    a = _closed_loop(PostureController(_params()), 300)
    b = _closed_loop(PostureController(_params(method="general")), 300)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x.gait_swing, y.gait_swing)
    fa = np.array([d.force_setpoints_n for d in a])
    fb = np.array([d.force_setpoints_n for d in b])
    assert np.abs(fa - fb).max() < 10.0


@pytest.mark.parametrize("gait", ["ripple", "wave", "tetrapod"])
def test_phase_gait_controller_uses_the_stance_set(gait):
    ctrl = PostureController(_params(gait, "general"))
    assert ctrl.batch.phase_gait
    diags = _closed_loop(ctrl, 300)
    upd = [d for d in diags if d.vmc_updated and d.gait_active]
    assert upd
    for d in upd:
        assert d.distribution_case == "general"
        np.testing.assert_array_equal(d.distribution_legs, ~d.gait_swing)
        assert d.force_setpoints_n.min() >= -5 and d.force_setpoints_n.max() <= 45
        # the compliance switching follows the stance set of the update
        np.testing.assert_array_equal(d.leg_swing, d.gait_swing)
    # with the dissertation rule, 4-5 stance legs use all six (§7.2.3.2)
    dd = _closed_loop(PostureController(_params(gait)), 300)
    assert {d.distribution_case for d in dd if d.vmc_updated and d.gait_active} == {"all_six"}


@pytest.mark.parametrize("gait", ["tripod", "ripple", "wave"])
def test_batch_one_robot_equals_scalar_with_gait_general_and_force_valid(gait):
    params = _params(gait, "general")
    rng = np.random.default_rng(5)
    batch = BatchPostureController(params, "compensated", 0.01, 1)
    scalar = PostureController(params, "compensated", 0.01)
    stand = scalar.standing_goal_ticks()
    for t in range(120):
        ticks, imus, forces = _readings(rng, 1, stand, t * 0.01)
        fv = None if t % 7 < 3 else rng.uniform(size=6) > 0.3
        goals = batch.step(ticks, imus, forces, [(0.082, 0.0, 0.0)], force_valid=[fv])
        goal = scalar.step(ticks[0], imus[0], forces[0], (0.082, 0.0, 0.0), force_valid=fv)
        np.testing.assert_array_equal(goals[0], goal)
        _diag_equal(batch.robot(0).diagnostics, scalar.diagnostics)


def test_batch_many_robots_with_force_valid_equal_scalars():
    params = _params("tetrapod", "general")
    n = 3
    rng = np.random.default_rng(6)
    batch = BatchPostureController(params, "compensated", 0.01, n)
    scalars = [PostureController(params, "compensated", 0.01) for _ in range(n)]
    stand = scalars[0].standing_goal_ticks()
    for t in range(60):
        ticks, imus, forces = _readings(rng, n, stand, t * 0.01)
        fv = [None, rng.uniform(size=6) > 0.2, np.ones(6, dtype=bool)]
        goals = batch.step(ticks, imus, forces, [(0.05, 0.0, 0.0)] * n, force_valid=fv)
        for k in range(n):
            goal = scalars[k].step(ticks[k], imus[k], forces[k], (0.05, 0.0, 0.0),
                                   force_valid=fv[k])
            np.testing.assert_array_equal(goals[k], goal)
            _diag_equal(batch.robot(k).diagnostics, scalars[k].diagnostics)


def test_diagnostics_fields_default():
    fields = {f.name for f in dataclasses.fields(PostureController("walking").diagnostics
                                                  or _closed_loop(PostureController("walking"),
                                                                  1)[0])}
    assert {"force_valid", "degraded"} <= fields
