"""The analytic leg Jacobian against finite differences of forward kinematics, its joint axes,
and the singular-leg flag."""

from __future__ import annotations

import numpy as np

from hexapod_gym.robot import geometry, kinematics


def _poses(n: int = 20) -> np.ndarray:
    rng = np.random.default_rng(3)
    q0 = kinematics.inverse_kinematics(geometry.initial_foot_positions_body()).joint_angles_rad
    return q0 + rng.uniform(-0.5, 0.5, size=(n, 6, 3))


def test_jacobian_matches_finite_differences():
    q = _poses()
    J = kinematics.leg_jacobians(q)
    assert J.shape == (20, 6, 3, 3)
    eps = 1e-6
    for j in range(3):
        dq = np.zeros_like(q)
        dq[..., j] = eps
        fd = (kinematics.forward_kinematics(q + dq) - kinematics.forward_kinematics(q - dq)) / (2 * eps)
        np.testing.assert_allclose(J[..., j], fd, atol=1e-8)


def test_jacobian_columns_are_axis_cross_lever():
    q = _poses(5)
    J = kinematics.leg_jacobians(q)
    foot = kinematics.forward_kinematics(q)
    origins = kinematics.joint_origins_m(q)
    axes = kinematics.joint_axes_body(q)
    for j in range(3):
        np.testing.assert_allclose(J[..., j], np.cross(axes[..., j, :], foot - origins[..., j, :]),
                                   atol=1e-12)


def test_determinant_and_singular_flag():
    q = _poses(5)
    J = kinematics.leg_jacobians(q)
    r, _ = kinematics.leg_plane_positions(q)
    det = geometry.SIDE_SIGN * r * geometry.FEMUR_LENGTH_M * geometry.TIBIA_LENGTH_M * np.cos(q[..., 2])
    np.testing.assert_allclose(np.linalg.det(J), det, atol=1e-12)
    assert not kinematics.singular_legs(q).any()
    straight = q[0].copy()
    straight[2, 2] = -np.pi / 2  # leg 2 stretched: femur and tibia in line
    flags = kinematics.singular_legs(straight)
    assert flags.tolist() == [False, False, True, False, False, False]
    assert abs(np.linalg.det(kinematics.leg_jacobians(straight)[2])) < 1e-12
