"""Posture calculation: roll/pitch signs from known quaternions, height from FK (eq 5.19)."""

import numpy as np
import pytest

from hexapod_gym.control.params import PostureCalcParams
from hexapod_gym.control.posture import (
    PostureEstimator,
    body_height,
    contact_mask,
    foot_positions_from_ticks,
    roll_pitch_from_quaternion,
)
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import inverse_kinematics
from hexapod_gym.robot.servo_map import radians_to_ticks


def quat_axis_angle(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis])


def rotmat(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_positive_pitch_is_nose_down():
    q = quat_axis_angle([0, 1, 0], 0.1)
    roll, pitch = roll_pitch_from_quaternion(q)
    assert pitch == pytest.approx(0.1) and roll == pytest.approx(0.0)
    assert (rotmat(q) @ [1, 0, 0])[2] < 0  # the nose (x axis of {B}) points down


def test_positive_roll_is_left_side_up():
    q = quat_axis_angle([1, 0, 0], 0.1)
    roll, pitch = roll_pitch_from_quaternion(q)
    assert roll == pytest.approx(0.1) and pitch == pytest.approx(0.0)
    assert (rotmat(q) @ [0, 1, 0])[2] > 0  # the left side (y axis of {B}) goes up


def test_zyx_composition_and_yaw_independence():
    # R = Rz(yaw) Ry(pitch) Rx(roll): the composite quaternion gives back roll and pitch
    def qmul(a, b):
        w1, x1, y1, z1 = a
        w2, x2, y2, z2 = b
        return np.array(
            [
                w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            ]
        )

    for yaw in (0.0, 1.0, -2.5):
        q = qmul(
            quat_axis_angle([0, 0, 1], yaw),
            qmul(quat_axis_angle([0, 1, 0], -0.2), quat_axis_angle([1, 0, 0], 0.3)),
        )
        roll, pitch = roll_pitch_from_quaternion(3.0 * q)  # not normalised on purpose
        assert roll == pytest.approx(0.3) and pitch == pytest.approx(-0.2)


def test_quaternion_validation():
    with pytest.raises(ValueError, match="shape"):
        roll_pitch_from_quaternion(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        roll_pitch_from_quaternion([np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="zero norm"):
        roll_pitch_from_quaternion(np.zeros(4))


def ticks_for(feet):
    return radians_to_ticks(inverse_kinematics(feet).joint_angles_rad).goal_ticks


def test_height_from_fk_of_measured_ticks():
    feet = geometry.initial_foot_positions_body(0.042)
    feet[[0, 3], 2] += 0.02  # two feet 2 cm higher
    ticks = ticks_for(feet)
    fk = foot_positions_from_ticks(ticks)
    np.testing.assert_allclose(fk, feet, atol=1.5e-3)  # tick quantisation
    assert body_height(fk) == pytest.approx(-np.mean(fk[:, 2]))
    forces = np.zeros((6, 3))
    forces[:, 2] = [0.4, 3.0, 3.0, 0.6, 3.0, 3.0]  # leg 0 below, leg 3 above 0.5 N
    est = PostureEstimator(PostureCalcParams(0.5, height_from_contact_feet=True))
    out = est.update(ticks, np.array([1.0, 0, 0, 0]), forces)
    np.testing.assert_array_equal(out.contact, [0, 1, 1, 1, 1, 1])
    assert out.n_height_feet == 5
    assert out.height_m == pytest.approx(-np.mean(fk[1:, 2]))  # eq 7.1 over the contact feet
    # eq 6.1: all six
    est6 = PostureEstimator(PostureCalcParams(0.5, height_from_contact_feet=False))
    assert est6.update(ticks, [1.0, 0, 0, 0], forces).height_m == pytest.approx(-fk[:, 2].mean())


def test_no_contact_holds_previous_height():
    ticks = ticks_for(geometry.initial_foot_positions_body(0.042))
    est = PostureEstimator(PostureCalcParams())
    f = np.zeros((6, 3))
    f[:, 2] = 5.0
    h0 = est.update(ticks, [1.0, 0, 0, 0], f).height_m
    assert h0 == pytest.approx(0.123, abs=1.5e-3)
    ticks2 = ticks_for(geometry.initial_foot_positions_body(0.06))
    out = est.update(ticks2, [1.0, 0, 0, 0], np.zeros((6, 3)))
    assert out.n_height_feet == 0 and out.height_m == h0


def test_contact_threshold():
    np.testing.assert_array_equal(contact_mask([0.5, 0.51, -1, 10, 0, 0.49]), [0, 1, 0, 1, 0, 0])
