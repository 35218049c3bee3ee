"""Parameter sets match the dissertation's tables (Tables 6.1-6.3, 7.1-7.4, Appendix C)."""

import dataclasses
import math

import pytest

from hexapod_gym.control.params import (
    AxisGains,
    params_for,
    replace_nested,
    standing_params,
    walking_params,
)


def test_standing_values_tables_6_1_to_6_3():
    p = standing_params()
    assert p.mode == "standing"
    assert (p.vmc.height.stiffness, p.vmc.height.damping, p.vmc.height.filter_n) == (1500, 15, 2)
    for ax in (p.vmc.roll, p.vmc.pitch):
        assert (ax.stiffness, ax.damping, ax.filter_n) == (90, 1.5, 2)
    assert p.vmc.static_force_n == 20.9 and p.vmc.period_s == 0.05
    assert (p.leg.k_p, p.leg.k_i, p.leg.tracking_time_s) == (5e-3, 7e-3, 1.0)
    assert (p.leg.z_lower_m, p.leg.z_upper_m) == (-0.05, 0.05)
    assert p.setpoints.height_m == 0.123 and p.setpoints.roll_rad == 0 == p.setpoints.pitch_rad
    assert (p.gait.body_height_m, p.gait.leg_lift_m) == (0.042, 0.038)
    assert not p.posture.height_from_contact_feet  # eq 6.1
    # h_d equals the height of {B} above the nominal feet (Table 6.3 = 0.042 + 0.055 + 0.026)
    assert p.gait.nominal_foot_z_m == pytest.approx(-p.setpoints.height_m)


def test_walking_values_tables_7_1_to_7_4():
    p = walking_params()
    assert p.mode == "walking"
    assert (p.vmc.height.stiffness, p.vmc.height.damping, p.vmc.height.filter_n) == (1000, 30, 7.5)
    for ax in (p.vmc.roll, p.vmc.pitch):
        assert (ax.stiffness, ax.damping, ax.filter_n) == (90, 1.5, 4.5)
    # Table 7.1's cut-off column follows from eq 7.25
    assert p.vmc.height.filter_cutoff_hz == pytest.approx(39.79, abs=0.01)
    assert p.vmc.roll.filter_cutoff_hz == pytest.approx(42.97, abs=0.01)
    assert (p.leg.k_p, p.leg.k_i, p.leg.k_c, p.leg.tracking_time_s) == (2e-4, 1e-2, 0.3, 0.1)
    assert (p.leg.z_lower_m, p.leg.z_upper_m) == (-0.02, 0.08)
    assert p.leg.tracking_error_limit_m == 0.015
    assert (p.distribution.setpoint_min_n, p.distribution.setpoint_max_n) == (-5, 45)
    assert p.distribution.stance_threshold_m == 0.001
    assert p.posture.contact_threshold_n == 0.5 and p.posture.height_from_contact_feet
    assert p.setpoints.height_m == 0.153
    assert (p.gait.body_height_m, p.gait.leg_lift_m) == (0.072, 0.075)
    assert p.gait.nominal_foot_z_m == pytest.approx(-p.setpoints.height_m)
    assert p.gait.half_cycle_s == pytest.approx(0.8)


def test_every_field_overridable():
    p = walking_params()
    q = dataclasses.replace(p, leg=dataclasses.replace(p.leg, k_c=0.5))
    assert q.leg.k_c == 0.5 and p.leg.k_c == 0.3
    r = replace_nested(p, leg__k_c=0.7, setpoints__height_m=0.14, vmc__roll__stiffness=50.0)
    assert (r.leg.k_c, r.setpoints.height_m, r.vmc.roll.stiffness) == (0.7, 0.14, 50.0)
    assert r.vmc.pitch.stiffness == 90.0
    assert params_for("standing") == standing_params()


def test_invalid_values_raise():
    with pytest.raises(ValueError, match="stiffness"):
        AxisGains(0.0, 1.0, 2.0)
    with pytest.raises(ValueError, match="T_t"):
        replace_nested(standing_params(), leg__tracking_time_s=0.0)
    with pytest.raises(ValueError, match="mode"):
        params_for("running")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="finite"):
        replace_nested(standing_params(), setpoints__height_m=math.nan)


def test_servo_driver_interpolation_defaults():
    assert standing_params().servo.interpolation_ticks_per_s == 550.0
    assert walking_params().servo.interpolation_ticks_per_s is None
    with pytest.raises(ValueError, match="interpolation"):
        replace_nested(standing_params(), servo__interpolation_ticks_per_s=0.0)


def test_scale_force_loop_scales_the_gains_of_the_params_mode_only():
    import dataclasses

    from hexapod_gym.control.params import scale_force_loop, standing_params, walking_params

    scales = {"standing_k_p": 0.25, "standing_k_i": 1.5, "walking_k_i": 2.0}
    stand, walk = standing_params(), walking_params()
    s = scale_force_loop(stand, scales)
    assert s.leg.k_p == stand.leg.k_p * 0.25 and s.leg.k_i == stand.leg.k_i * 1.5
    assert dataclasses.replace(s, leg=stand.leg) == stand  # nothing else moved
    w = scale_force_loop(walk, scales)
    assert w.leg.k_p == walk.leg.k_p and w.leg.k_i == walk.leg.k_i * 2.0
    # scales of 1 (or none) give the very same object back
    assert scale_force_loop(walk, {"walking_k_p": 1.0}) is walk
    assert scale_force_loop(stand, {}) is stand
    # the swing gains of §8.3.3, where set, scale with the stance ones
    swung = dataclasses.replace(walk, leg=dataclasses.replace(walk.leg, k_p_swing=1e-4))
    assert scale_force_loop(swung, {"walking_k_p": 3.0}).leg.k_p_swing == pytest.approx(3e-4)
    for bad, match in (({"standing_kp": 2.0}, "unknown force-loop gain"),
                       ({"walking_k_i": 0.0}, "finite number > 0"),
                       ({"walking_k_i": float("nan")}, "finite number > 0"),
                       ({"walking_k_i": True}, "finite number > 0")):
        with pytest.raises(ValueError, match=match):
            scale_force_loop(walk, bad)
