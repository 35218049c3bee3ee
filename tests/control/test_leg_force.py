"""Single leg force controllers: eq 6.37-6.48 (standing), eq 7.3-7.21 (walking)."""

import numpy as np
import pytest

from hexapod_gym.control.leg_force import StandingLegForceController, WalkingLegForceController
from hexapod_gym.control.params import replace_nested, standing_params, walking_params

DT = 0.01


def test_standing_pi_law_uses_k_p_on_the_error():
    p = standing_params().leg
    c = StandingLegForceController(p)
    f_set = np.full(6, 5.0)
    f_m = np.array([5.0, 4.0, 6.0, 5.0, 3.0, 7.0])
    z_d = np.full(6, -0.123)
    out = c.update(DT, f_set, f_m, z_d)  # I_1 = 0 (errors of t_0 are zero)
    e = f_set - f_m
    np.testing.assert_allclose(out.delta_p_m, -p.k_p * e)  # control law eq 6.37, not -K_I e
    np.testing.assert_allclose(out.z_ref_m, z_d - p.k_p * e)
    out2 = c.update(DT, f_set, f_m, z_d)
    np.testing.assert_allclose(out2.integral_m, -p.k_i * e * DT)  # forward difference, eq 6.47
    np.testing.assert_allclose(out2.delta_p_m, -p.k_p * e - p.k_i * e * DT)
    # more force wanted (e > 0) -> foot pushed down (negative Δz)
    assert out2.delta_z_m[1] < 0 and out2.delta_z_m[2] > 0


@pytest.mark.parametrize("e_f", [-3.0, 4.0])
def test_standing_saturation_settles_at_eq_6_41(e_f):
    p = standing_params().leg
    c = StandingLegForceController(p)
    f_m = np.full(6, 10.0)
    f_set = f_m + e_f  # a constant force error that the saturated leg cannot remove
    for _ in range(3000):  # 30 s >> T_t = 1 s
        out = c.update(DT, f_set, f_m, np.full(6, -0.123))
    lim = p.z_upper_m if e_f < 0 else p.z_lower_m
    np.testing.assert_allclose(out.delta_z_m, lim)
    np.testing.assert_allclose(out.delta_p_m, lim - p.k_i * p.tracking_time_s * e_f, rtol=1e-6)
    assert out.saturated.all()
    # once the error changes sign the output leaves saturation quickly (no wind-up)
    for k in range(30):
        out = c.update(DT, f_m - e_f, f_m, np.full(6, -0.123))
        if not out.saturated.any():
            break
    assert not out.saturated.any() and k < 10


def test_swing_leg_compliance_settles_at_eq_7_10():
    p = walking_params().leg
    z_nom = -0.153
    c = WalkingLegForceController(p, z_nom)
    f = np.array([0.0, 0.3, 0.6, 1.0, 1.5, 2.0])  # pressed swing legs, setpoint 0
    swing = np.ones(6, bool)
    for _ in range(6000):  # 60 s >> 1/K_C = 3.3 s
        out = c.update(DT, np.zeros(6), f, np.full(6, z_nom), swing)
    np.testing.assert_allclose(out.delta_p_m, p.k_i / p.k_c * f, rtol=1e-6, atol=1e-12)
    assert not out.saturated.any()  # (K_I/K_C) * 2 N = 0.067 m < +0.08 m


def test_swing_wind_down_and_stance_has_no_compliance():
    p = walking_params().leg
    c = WalkingLegForceController(p, -0.153)
    f_m = np.zeros(6)
    # stance: integrate a force error (leg pushed down), then switch legs 0..2 to swing
    for _ in range(100):
        c.update(DT, np.full(6, 2.0), f_m, np.full(6, -0.153), np.zeros(6, bool))
    dp0 = c.update(DT, np.zeros(6), f_m, np.full(6, -0.153), np.zeros(6, bool)).delta_p_m
    assert np.all(dp0 < 0)
    swing = np.array([1, 1, 1, 0, 0, 0], bool)
    for _ in range(500):  # 5 s
        out = c.update(DT, np.zeros(6), f_m, np.full(6, -0.153), swing)
    # swing legs wind down as exp(-K_C t); stance legs (K_S = 0) hold their output
    np.testing.assert_allclose(out.delta_p_m[:3], dp0[:3] * np.exp(-p.k_c * 5.0), rtol=0.02)
    np.testing.assert_allclose(out.delta_p_m[3:], dp0[3:])


def test_walking_saturation_is_relative_to_nominal_and_downstream_of_gait():
    p = walking_params().leg
    z_nom = -0.153
    c = WalkingLegForceController(p, z_nom)
    # gait lifts the foot 7.5 cm; a large upward Δp saturates at z_nom + 0.08
    z_d = np.full(6, z_nom + 0.075)
    out = None
    for _ in range(2000):
        out = c.update(DT, np.zeros(6), np.full(6, 20.0), z_d, np.zeros(6, bool))
    np.testing.assert_allclose(out.z_ref_m, z_nom + 0.08)
    np.testing.assert_allclose(out.delta_z_m, 0.005)
    # tracking error bounded to 0.015 m (Table 7.3) whatever the excess
    assert np.all(np.abs(out.tracking_error_m) <= 0.015 + 1e-15)
    # steady state under saturation: -K_I e_f + e_s / T_t = 0, with |e_s| capped
    e_s_free = p.k_i * p.tracking_time_s * (0 - 20.0)
    np.testing.assert_allclose(out.tracking_error_m, max(e_s_free, -0.015))
    # lower limit: z_nom - 0.02
    c.reset()
    for _ in range(2000):
        out = c.update(DT, np.full(6, 40.0), np.zeros(6), np.full(6, z_nom), np.zeros(6, bool))
    np.testing.assert_allclose(out.z_ref_m, z_nom - 0.02)


def test_gait_command_beyond_limit_winds_down_in_swing():
    # §7.2.4.1.1: z_d above the limit with Δp = 0 makes the tracking feedback build a Δp;
    # in swing the K_C feedback then returns it towards zero once z_d is back inside.
    p = replace_nested(walking_params(), leg__z_upper_m=0.05).leg
    c = WalkingLegForceController(p, -0.153)
    swing = np.ones(6, bool)
    for _ in range(100):
        out = c.update(DT, np.zeros(6), np.zeros(6), np.full(6, -0.153 + 0.07), swing)
    assert np.all(out.delta_p_m < -0.005)
    for _ in range(1500):
        out = c.update(DT, np.zeros(6), np.zeros(6), np.full(6, -0.153), swing)
    assert np.all(np.abs(out.delta_p_m) < 0.1 * 0.02)


def test_bad_inputs_raise():
    c = WalkingLegForceController(walking_params().leg, -0.153)
    with pytest.raises(ValueError, match="NaN"):
        c.update(DT, np.full(6, np.nan), np.zeros(6), np.zeros(6), np.zeros(6, bool))
    with pytest.raises(ValueError, match="dt_s"):
        c.update(0.0, np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(6, bool))
    with pytest.raises(ValueError, match="swing"):
        c.update(DT, np.zeros(6), np.zeros(6), np.zeros(6), np.zeros(5, bool))
