"""hexapod_gym.robot.rotations against scipy's Rotation, and bit for bit against the arithmetic
the simulator's numbers were produced with."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hexapod_gym.robot import rotations as rot


def random_wxyz(rng, n, scale=(1.0, 1.0)):
    """n random quaternions (w, x, y, z), uniform on the sphere times a random norm in scale."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q * rng.uniform(*scale, (n, 1))


def scipy_rot(q_wxyz):
    return Rotation.from_quat(np.roll(q_wxyz, -1, axis=-1))  # scipy is scalar-last (x, y, z, w)


def test_matrix_from_quaternion_matches_scipy_for_any_norm():
    q = random_wxyz(np.random.default_rng(0), 500, scale=(0.2, 5.0))
    got = np.array([rot.matrix_from_quaternion_wxyz(x) for x in q])
    np.testing.assert_allclose(got, scipy_rot(q).as_matrix(), atol=1e-12)


def test_batched_xyzw_matrices_match_scipy_and_the_single_form():
    q = random_wxyz(np.random.default_rng(1), 500)
    xyzw = np.roll(q, -1, axis=1)
    got = rot.matrices_from_xyzw(xyzw)
    np.testing.assert_allclose(got, scipy_rot(q).as_matrix(), atol=1e-12)
    single = np.array([rot.matrix_from_quaternion_wxyz(x) for x in q])
    np.testing.assert_allclose(got, single, atol=1e-15)
    assert np.allclose(got @ got.transpose(0, 2, 1), np.eye(3), atol=1e-12)


def test_zyx_angles_match_scipy():
    q = random_wxyz(np.random.default_rng(2), 2000)
    yaw_s, pitch_s, roll_s = scipy_rot(q).as_euler("ZYX").T  # intrinsic Z-Y-X = R = Rz Ry Rx
    fast = np.array([rot.rpy_from_wxyz(*x) for x in q])
    checked = np.array([rot.roll_pitch_from_quaternion(x) for x in q])
    ok = np.abs(np.abs(pitch_s) - np.pi / 2) > 1e-3  # away from gimbal lock roll/yaw are defined
    np.testing.assert_allclose(fast[ok, 0], roll_s[ok], atol=1e-9)
    np.testing.assert_allclose(fast[:, 1], pitch_s, atol=1e-9)
    np.testing.assert_allclose(fast[ok, 2], yaw_s[ok], atol=1e-9)
    np.testing.assert_allclose(checked[ok], fast[ok, :2], atol=1e-12)


def test_sign_conventions_of_section_5_2_1():
    a = 0.3
    nose_down = Rotation.from_euler("y", a).as_quat()  # xyzw, +a about world y
    roll, pitch, yaw = rot.rpy_from_wxyz(nose_down[3], *nose_down[:3])
    assert pitch == pytest.approx(a) and roll == pytest.approx(0) and yaw == pytest.approx(0)
    # +pitch turns the body x axis (nose) below the horizon
    assert rot.matrix_from_quaternion_wxyz(np.roll(nose_down, 1))[:, 0][2] < 0
    left_up = np.roll(Rotation.from_euler("x", a).as_quat(), 1)
    assert rot.roll_pitch_from_quaternion(left_up) == pytest.approx((a, 0.0))
    assert rot.matrix_from_quaternion_wxyz(left_up)[:, 1][2] > 0  # the y axis (left side) up


def _old_inline_rpy(w, x, y, z):
    """The expressions the observation, SimTruth and RobotEstimate had inline before the
    rotations module (the reference for bit-identity)."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def test_fast_path_is_bit_identical_to_the_old_inline_arithmetic():
    q = random_wxyz(np.random.default_rng(3), 20000, scale=(0.999, 1.001))
    for row in q:
        w, x, y, z = (float(v) for v in row)
        ref = _old_inline_rpy(w, x, y, z)
        assert rot.rpy_from_wxyz(w, x, y, z) == ref
        assert rot.roll_pitch_wxyz(w, x, y, z) == ref[:2]
        # the observation passes numpy float64 scalars: the same floats come out
        assert rot.roll_pitch_wxyz(*row) == ref[:2]


def test_rotate_xyzw_equals_the_matrix_product():
    rng = np.random.default_rng(4)
    q = np.roll(random_wxyz(rng, 500), -1, axis=1)
    v = rng.normal(size=(500, 3))
    got = np.array([rot.rotate_xyzw(*qi, tuple(vi)) for qi, vi in zip(q, v)])
    want = np.einsum("nij,nj->ni", rot.matrices_from_xyzw(q), v)
    np.testing.assert_allclose(got, want, atol=1e-14)


def test_checked_form_normalises_and_rejects_bad_input_while_the_fast_path_does_not():
    q = random_wxyz(np.random.default_rng(5), 1)[0]
    assert rot.roll_pitch_from_quaternion(3.0 * q) == pytest.approx(rot.rpy_from_wxyz(*q)[:2])
    assert rot.rpy_from_wxyz(*(3.0 * q))[0] != pytest.approx(rot.rpy_from_wxyz(*q)[0])
    with pytest.raises(ValueError, match="shape"):
        rot.roll_pitch_from_quaternion(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        rot.roll_pitch_from_quaternion([np.nan, 0, 0, 0])
    with pytest.raises(ValueError, match="zero norm"):
        rot.roll_pitch_from_quaternion(np.zeros(4))


def test_pitch_is_clamped_at_gimbal_lock():
    s = math.sqrt(0.5) * (1 + 1e-12)  # 2(wy - zx) slightly above 1 by rounding
    assert rot.rpy_from_wxyz(s, 0.0, s, 0.0)[1] == math.pi / 2
    assert rot.roll_pitch_from_quaternion([s, 0.0, s, 0.0])[1] == pytest.approx(math.pi / 2)
