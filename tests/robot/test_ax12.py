"""The AX-12A compliance-controller torque law."""

import numpy as np
import pytest

from hexapod_gym.robot import ax12

P = ax12.AX12AParams(punch=0.0)  # no punch: the pure margin/slope law
STALL = P.stall_torque_nm


def test_voltage_scaling_of_stall_and_speed():
    assert STALL == pytest.approx(1.5 * 11.1 / 12.0)  # 1.39 N m at 11.1 V
    assert P.no_load_speed_rad_s == pytest.approx(59 * 2 * np.pi / 60 * 11.1 / 12)


def test_zero_torque_inside_compliance_margin():
    e = np.array([-1.0, 0.0, 1.0])
    np.testing.assert_array_equal(ax12.servo_torque_nm(e, 0.0, 0.0, P), 0.0)


def test_linear_slope_then_saturation():
    e = np.array([1.0 + 8, 1.0 + 16, 1.0 + 32, 1.0 + 64, -(1.0 + 16)])
    tau = ax12.servo_torque_nm(e, 0.0, 0.0, P)
    np.testing.assert_allclose(tau, STALL * np.array([0.25, 0.5, 1.0, 1.0, -0.5]))


def test_punch_is_the_minimum_drive_past_the_margin():
    p = ax12.AX12AParams(punch=32.0)
    tau = ax12.servo_torque_nm(np.array([1.5, 2.0, 33.0]), 0.0, 0.0, p)
    punch = 32.0 / 1023.0
    np.testing.assert_allclose(tau[0], STALL * (punch + (1 - punch) * 0.5 / 32))
    assert tau[2] == pytest.approx(STALL)


def test_torque_limit_caps_output():
    p = ax12.AX12AParams(punch=0.0, torque_limit=512.0)
    assert ax12.servo_torque_nm(100.0, 0.0, 0.0, p) == pytest.approx(STALL * 512 / 1023)
    # Halfway up the slope the duty is half of the limit.
    assert ax12.servo_torque_nm(17.0, 0.0, 0.0, p) == pytest.approx(STALL * 0.5 * 512 / 1023)


def test_torque_speed_line():
    w0 = P.no_load_speed_rad_s
    speeds = np.array([0.0, 0.5 * w0, w0, -0.5 * w0])
    tau = ax12.servo_torque_nm(np.full(4, 100.0), 0.0, speeds, P)
    np.testing.assert_allclose(tau, STALL * np.array([1.0, 0.5, 0.0, 1.5]))
    # Back-EMF braking with the drive off (inside the margin).
    assert ax12.servo_torque_nm(0.0, 0.0, 1.0, P) == pytest.approx(-STALL / w0)


def test_moving_speed_slews_setpoint():
    p = ax12.AX12AParams(moving_speed=100.0)  # 11.1 rpm
    step = 100 * ax12.MOVING_SPEED_UNIT_RAD_S * ax12.TICKS_PER_RAD * 0.01
    s = ax12.slew_setpoint(np.array([500.0]), np.array([600.0]), 0.01, p)
    assert s[0] == pytest.approx(500.0 + step)
    assert ax12.slew_setpoint(np.array([500.0]), np.array([600.0]), 0.01, P)[0] == 600.0


def test_setpoint_time_constant_is_a_first_order_response():
    p = ax12.AX12AParams(setpoint_time_constant_s=0.02)
    s, dt = np.array([500.0]), 0.002
    for _ in range(10):  # one time constant
        s = ax12.slew_setpoint(s, np.array([600.0]), dt, p)
    assert s[0] == pytest.approx(500.0 + 100.0 * (1 - np.exp(-1.0)))
    # with a moving speed as well, the speed still bounds each step
    q = ax12.AX12AParams(setpoint_time_constant_s=0.001, moving_speed=100.0)
    step = 100 * ax12.MOVING_SPEED_UNIT_RAD_S * ax12.TICKS_PER_RAD * 0.01
    assert ax12.slew_setpoint(np.array([500.0]), np.array([600.0]), 0.01, q)[0] == pytest.approx(
        500.0 + step)


@pytest.mark.parametrize("field, value", [("compliance_slope_ticks", 0), ("torque_limit", 2000),
                                          ("supply_voltage_v", -1), ("punch", -3),
                                          ("load_friction_ratio", 1.0),
                                          ("setpoint_time_constant_s", -0.01)])
def test_bad_register_values_raise(field, value):
    with pytest.raises(ValueError, match=field):
        ax12.AX12AParams(**{field: value})


def test_servo_torque_fast_path_is_bit_identical_to_the_law():
    """ax12.ServoTorque (the physics step's buffers) gives the very floats of servo_torque_nm,
    over errors inside, across and beyond the margin and slope, both signs, NaN-free, for the
    factory registers and a changed set."""
    from hexapod_gym.robot.ax12 import AX12AParams, ServoTorque, servo_torque_nm

    rng = np.random.default_rng(0)
    for params in (AX12AParams(), AX12AParams(compliance_margin_ticks=3, compliance_slope_ticks=64,
                                              punch=100, torque_limit=700,
                                              viscous_friction_nm_s=0.02)):
        law = ServoTorque(params, 18)
        for _ in range(500):
            setpoint = rng.integers(0, 1024, 18).astype(float)
            present = setpoint + rng.integers(-80, 81, 18)
            present[:4] = setpoint[:4] + np.array([0.0, 1.0, -1.0, params.compliance_margin_ticks])
            speed = rng.normal(0.0, 3.0, 18)
            expected = servo_torque_nm(setpoint, present, speed, params)
            got = law(setpoint, present, speed)
            assert np.array_equal(got.view(np.int64), expected.view(np.int64))  # incl. sign of 0


@pytest.mark.parametrize("registers", [{}, {"compliance_slope_ticks": 49.0},
                                       {"compliance_margin_ticks": 0.0, "punch": 0.0},
                                       {"compliance_margin_ticks": 1.5, "torque_limit": 300.0}])
def test_servo_torque_table_lookup_equals_the_law_for_every_integer_error(registers):
    """ServoTorque.integer_error (the lookup the backend uses for whole-tick goals) gives the
    law's floats for every integer error, inside the table and far beyond it (saturation)."""
    from hexapod_gym.robot.ax12 import AX12AParams, ServoTorque

    params = AX12AParams(**registers)
    law = ServoTorque(params, 18)
    rng = np.random.default_rng(1)
    errors = np.concatenate([np.arange(-400, 401), [-5000, -1023, 1023, 5000]]).astype(float)
    for chunk in np.array_split(errors, len(errors) // 18 + 1):
        e = np.resize(chunk, 18)
        setpoint = np.full(18, 512.0) + e
        present = np.full(18, 512.0)
        speed = rng.normal(0.0, 3.0, 18)
        expected = law(setpoint, present, speed).copy()
        got = law.integer_error(setpoint, present, speed)
        assert np.array_equal(got.view(np.int64), expected.view(np.int64))
