"""§8.3.3 stretch options, off by default: stance/swing gain scheduling of the leg force
controllers and a VMC integral term."""

import sys
from pathlib import Path

import numpy as np
import pytest

from hexapod_gym.control import PostureController
from hexapod_gym.control.leg_force import WalkingLegForceController, integrate
from hexapod_gym.control.params import (
    LegForceParams,
    Setpoints,
    VmcParams,
    replace_nested,
    walking_params,
)
from hexapod_gym.control.posture_controller import BatchPostureController
from hexapod_gym.control.vmc import VirtualModelController

sys.path.insert(0, str(Path(__file__).parent))
from test_batch_controller import _diag_equal, _readings


def test_vmc_integral_accumulates_and_is_clamped():
    base = walking_params().vmc
    on = replace_nested(base, integral_gains=(200.0, 20.0, 20.0))
    a, b = VirtualModelController(base), VirtualModelController(on)
    sp = Setpoints(height_m=0.153)
    for k in range(3):
        ua = a.update(sp, 0.150, 0.01, -0.02).as_array()
        ub = b.update(sp, 0.150, 0.01, -0.02).as_array()
        e = np.array([0.003, -0.01, 0.02])
        np.testing.assert_allclose(ub - ua, 200 * 0 + np.array([200, 20, 20]) * e * 0.05
                                   * (k + 1), atol=1e-12)
    for _ in range(2000):
        b.update(sp, 0.100, 0.3, -0.3)
    np.testing.assert_allclose(np.abs(b.integral), on.integral_limits)
    b.reset()
    assert not b.integral.any()
    with pytest.raises(ValueError, match="integral_gains"):
        VmcParams(base.height, base.roll, base.pitch, integral_gains=(1.0, -1.0, 0.0))


def test_swing_gains_apply_to_swing_legs_only():
    p = walking_params().leg
    sched = replace_nested(p, k_p_swing=1e-3, k_i_swing=5e-2)
    z = np.full(6, -0.153)
    swing = np.array([True, False, True, False, True, False])
    f_set, f_m = np.full(6, 10.0), np.full(6, 4.0)
    a, b = WalkingLegForceController(p, -0.153), WalkingLegForceController(sched, -0.153)
    oa = a.update(0.01, f_set, f_m, z, swing)
    ob = b.update(0.01, f_set, f_m, z, swing)
    np.testing.assert_array_equal(oa.delta_p_m[~swing], ob.delta_p_m[~swing])
    np.testing.assert_allclose(ob.delta_p_m[swing], -1e-3 * 6.0)
    oa = a.update(0.01, f_set, f_m, z, swing)
    ob = b.update(0.01, f_set, f_m, z, swing)
    np.testing.assert_array_equal(ob.integral_m[~swing], oa.integral_m[~swing])
    assert np.all(ob.integral_m[swing] < oa.integral_m[swing])  # 5x K_I pushes harder
    # unset = the unchanged law
    i0 = np.zeros(6)
    np.testing.assert_array_equal(integrate(p, 0.01, i0, f_m, i0, i0, swing),
                                  integrate(p, 0.01, i0, f_m, i0, i0))
    with pytest.raises(ValueError, match="k_i_swing"):
        LegForceParams(1e-4, 1e-2, 0.3, 0.1, 0.08, -0.02, k_i_swing=-1.0)


def test_batch_one_robot_equals_scalar_with_scheduling_and_integral():
    params = replace_nested(walking_params(), gait__gait="tetrapod",
                            distribution__method="general", leg__k_p_swing=1e-3,
                            leg__k_i_swing=3e-2, vmc__integral_gains=(100.0, 10.0, 10.0))
    rng = np.random.default_rng(9)
    batch = BatchPostureController(params, "compensated", 0.01, 1)
    scalar = PostureController(params, "compensated", 0.01)
    stand = scalar.standing_goal_ticks()
    for t in range(100):
        ticks, imus, forces = _readings(rng, 1, stand, t * 0.01)
        goals = batch.step(ticks, imus, forces, [(0.082, 0.0, 0.0)])
        goal = scalar.step(ticks[0], imus[0], forces[0], (0.082, 0.0, 0.0))
        np.testing.assert_array_equal(goals[0], goal)
        _diag_equal(batch.robot(0).diagnostics, scalar.diagnostics)
