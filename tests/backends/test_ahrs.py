"""The AHRS's tilt error under body acceleration (issue 29's IMU term) and the metrics read
from the IMU (``SimConfig.metrics_attitude``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sensors import GRAVITY_M_S2, AccelTiltError, ImuParams
from hexapod_gym.robot.rotations import rpy_from_wxyz

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


def _reading(t):
    return ImuReading(LEVEL.copy(), np.zeros(3), t)


def test_forward_acceleration_reads_as_nose_up_pitch_relaxing_with_the_time_constant():
    tau, dt, a = 0.5, 0.01, 1.0  # 1 m/s^2 forward: the accelerometer's vertical tilts by atan(a/g)
    ahrs = AccelTiltError(tau)
    pitches = []
    for k in range(301):
        out = ahrs.apply(_reading(k * dt), np.array([a * k * dt, 0.0, 0.0]))
        pitches.append(rpy_from_wxyz(*out.quaternion_wxyz)[1])
    final = math.atan(a / GRAVITY_M_S2)
    assert pitches[0] == 0.0  # no velocity before the first sample: no error yet
    # nose up is negative pitch (pitch turns x toward -z); first order with time constant tau
    assert pitches[-1] == pytest.approx(-final * (1 - math.exp(-3.0 / tau)), rel=1e-3)
    assert pitches[50] == pytest.approx(-final * (1 - math.exp(-0.5 / tau)), rel=1e-3)
    roll = rpy_from_wxyz(*out.quaternion_wxyz)[0]
    assert abs(roll) < 1e-12  # no lateral acceleration, no roll error


def test_lateral_acceleration_is_roll_and_rest_or_constant_speed_is_no_error():
    ahrs = AccelTiltError(0.1)
    for k in range(200):  # leftward (+y) acceleration: the AHRS reads the body rolled
        out = ahrs.apply(_reading(k * 0.01), np.array([0.0, 0.5 * k * 0.01, 0.0]))
    roll, pitch, _ = rpy_from_wxyz(*out.quaternion_wxyz)
    assert roll == pytest.approx(math.atan(0.5 / GRAVITY_M_S2), rel=1e-3) and abs(pitch) < 1e-12
    ahrs.reset()
    for k in range(200):  # constant velocity: the specific force is gravity's alone
        out = ahrs.apply(_reading(k * 0.01), np.array([0.3, -0.2, 0.0]))
    np.testing.assert_allclose(out.quaternion_wxyz, LEVEL, atol=1e-15)


def test_the_same_sample_read_twice_is_the_same_reading():
    ahrs = AccelTiltError(0.2)
    ahrs.apply(_reading(0.0), np.zeros(3))
    first = ahrs.apply(_reading(0.01), np.array([0.01, 0.0, 0.0]))
    again = ahrs.apply(_reading(0.01), np.array([5.0, 0.0, 0.0]))  # not differenced again
    assert again is first


@pytest.mark.parametrize("bad", [-0.1, math.nan, math.inf])
def test_bad_time_constants_are_refused(bad):
    with pytest.raises(ValueError, match="accel_tilt_time_constant_s"):
        ImuParams(accel_tilt_time_constant_s=bad)
    with pytest.raises(ValueError, match="metrics_attitude"):
        SimConfig(metrics_attitude="estimated")


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_walk_metrics_from_the_imu_and_the_ahrs_term_in_both_engines(engine):
    """Off by default (today's figures); reading the metrics from the IMU adds its noise; the
    AHRS term adds pitch error where the walk starts and stops, and the controller, which reads
    the IMU, reacts to it: the true compensated tilt grows too."""
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    from hexapod_gym.scenarios.runner import run_scenario

    def run(mode, **plant):
        r = run_scenario("walk_flat", mode, 0, engine=engine, plant=json.dumps(plant),
                         walk_s=2.0)
        return r.metrics["max_abs_pitch_deg"]

    true_unc = run("uncompensated")
    assert run("uncompensated", metrics_attitude="imu") != true_unc  # IMU noise
    ahrs = {"imu__accel_tilt_time_constant_s": 0.3}
    assert run("uncompensated", **ahrs) == true_unc  # the truth of an open loop is unchanged
    assert run("uncompensated", metrics_attitude="imu", **ahrs) > true_unc + 0.3
    assert run("compensated", **ahrs) > run("compensated") + 0.1
