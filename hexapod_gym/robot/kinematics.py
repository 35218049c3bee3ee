"""Forward and inverse kinematics of the six PhantomX legs, vectorised (numpy, no PyBullet).

Joint angles follow the hexapod_ros IK convention described in :mod:`hexapod_gym.robot.geometry`.
Arrays of joint angles have shape ``(..., 6, 3)`` [rad] (coxa, femur, tibia per leg); foot
positions have shape ``(..., 6, 3)`` [m] in the body frame {B}. The "foot" is the tibia tip,
``TIBIA_LENGTH_M`` from the knee (Appendix C), where hexapod_ros places its foot target.

In each leg's vertical plane (r outwards from the coxa axis, z up, both from the coxa joint):

    r = L_c + L_f cos q_f - L_t sin(q_f + q_t)
    z = -L_f sin q_f - L_t cos(q_f + q_t)

which is the hexapod_ros law-of-cosines IK (``ik.cpp``) run backwards.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hexapod_gym.robot import geometry
from hexapod_gym.robot.servo_map import radians_to_ticks

#: Margin kept from the fully stretched / fully folded leg when clamping targets [m].
REACH_MARGIN_M = 1e-4
_MAX_REACH = geometry.FEMUR_LENGTH_M + geometry.TIBIA_LENGTH_M - REACH_MARGIN_M
_MIN_REACH = abs(geometry.TIBIA_LENGTH_M - geometry.FEMUR_LENGTH_M) + REACH_MARGIN_M
#: Smallest horizontal distance of the femur joint to the foot allowed [m]; a target closer to
#: (or behind) the coxa axis is pushed out to this radius.
MIN_HORIZONTAL_REACH_M = 0.0


class IKResult(NamedTuple):
    """Result of :func:`inverse_kinematics`.

    joint_angles_rad: (..., 6, 3) joint angles reaching ``foot_positions_m``.
    foot_positions_m: (..., 6, 3) the targets after clamping to the workspace (equal to the
        request where it was reachable).
    reachable: (..., 6) bool, False where a target had to be clamped.
    """

    joint_angles_rad: np.ndarray
    foot_positions_m: np.ndarray
    reachable: np.ndarray


def _mount_z() -> float:
    return -geometry.IMU_ABOVE_COXA_PLANE_M


_COS_YAW = np.cos(geometry.MOUNT_YAW_RAD)
_SIN_YAW = np.sin(geometry.MOUNT_YAW_RAD)
_NEG_SIN_YAW = -_SIN_YAW  # (exact: a sign flip)


def leg_plane_positions(joint_angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Foot position in each leg's vertical plane: (r, z) from the coxa joint [m], (..., 6) each."""
    q = np.asarray(joint_angles_rad, dtype=float)
    qf, qt = q[..., 1], q[..., 2]
    knee = qf + qt
    r = (geometry.COXA_LENGTH_M + geometry.FEMUR_LENGTH_M * np.cos(qf)
         - geometry.TIBIA_LENGTH_M * np.sin(knee))
    z = -geometry.FEMUR_LENGTH_M * np.sin(qf) - geometry.TIBIA_LENGTH_M * np.cos(knee)
    return r, z


def forward_kinematics(joint_angles_rad: np.ndarray) -> np.ndarray:
    """Foot (tibia tip) positions in {B} [m], shape (..., 6, 3), from joint angles (..., 6, 3)."""
    return _forward_kinematics(_check_leg_array(joint_angles_rad, "joint_angles_rad"))


def _forward_kinematics(q: np.ndarray) -> np.ndarray:
    """:func:`forward_kinematics` of a float array (..., 6, 3) already checked finite."""
    r, z = leg_plane_positions(q)
    # angle from the mount's neutral direction, CCW about z
    azimuth = geometry.SIDE_SIGN * q[..., 0]
    u = r * np.cos(azimuth)
    v = r * np.sin(azimuth)
    out = np.empty(q.shape)
    out[..., 0] = geometry.COXA_MOUNT_XY_M[:, 0] + _COS_YAW * u - _SIN_YAW * v
    out[..., 1] = geometry.COXA_MOUNT_XY_M[:, 1] + _SIN_YAW * u + _COS_YAW * v
    out[..., 2] = _mount_z() + z
    return out


def inverse_kinematics(foot_positions_m: np.ndarray) -> IKResult:
    """Joint angles (hexapod_ros convention) that put each foot at the given point of {B}.

    Targets out of reach (further than femur + tibia from the femur joint, closer than
    |tibia - femur|, or inside the coxa axis) are moved to the nearest point of the workspace
    along the same direction and flagged in ``reachable``; the result is never NaN.
    Raises ValueError for a wrong shape or non-finite input.
    """
    p = _check_leg_array(foot_positions_m, "foot_positions_m")
    dx = p[..., 0] - geometry.COXA_MOUNT_XY_M[:, 0]
    dy = p[..., 1] - geometry.COXA_MOUNT_XY_M[:, 1]
    dz = p[..., 2] - _mount_z()
    # Rotate into the leg's mount frame (u along the neutral direction, v CCW-perpendicular).
    u = _COS_YAW * dx + _SIN_YAW * dy
    v = _NEG_SIN_YAW * dx + _COS_YAW * dy
    azimuth = np.arctan2(v, u)
    horizontal = np.hypot(u, v)
    # femur joint to foot, horizontal (hexapod_ros femur_to_tarsus)
    r = horizontal - geometry.COXA_LENGTH_M
    down = -dz  # foot below the coxa plane (hexapod_ros feet_pos_z)

    # A foot behind the femur joint cannot be handled by the planar law; push it out.
    too_close = r < MIN_HORIZONTAL_REACH_M
    c = np.hypot(r, down)
    all_reachable = not (too_close.any() or (c > _MAX_REACH).any() or (c < _MIN_REACH).any())
    if all_reachable:
        # every target in reach: the clamping would leave r, down and c as they are
        # (r * 1.0, down * 1.0 and the same hypot), so skip it (the same floats)
        reachable = np.ones(r.shape, dtype=bool)
    else:
        r, down, c, reachable = _clamp_to_workspace(r, down, too_close)

    F, T = geometry.FEMUR_LENGTH_M, geometry.TIBIA_LENGTH_M
    # np.clip(x, -1, 1) as maximum then minimum: the same floats (NaN too), less overhead
    cc = c * c
    angle_b = np.arccos(np.minimum(np.maximum((F * F - T * T + cc) / (2.0 * F * c), -1.0), 1.0))
    angle_c = np.arccos(np.minimum(np.maximum((F * F + T * T - cc) / (2.0 * F * T), -1.0), 1.0))
    theta = np.arctan2(r, down)
    q = np.empty(p.shape)
    q[..., 0] = geometry.SIDE_SIGN * azimuth
    q[..., 1] = np.pi / 2 - (theta + angle_b)
    q[..., 2] = np.pi / 2 - angle_c

    if all_reachable or reachable.all():
        clamped = p.copy()
    else:
        clamped = forward_kinematics(q)
    return IKResult(q, clamped, reachable)


def _clamp_to_workspace(r: np.ndarray, down: np.ndarray, too_close: np.ndarray):
    """(r, down, c, reachable) of :func:`inverse_kinematics` with out-of-reach targets moved to
    the nearest point of the workspace along the same direction."""
    reachable = ~too_close
    r = np.where(too_close, MIN_HORIZONTAL_REACH_M, r)
    c = np.hypot(r, down)
    scale = np.ones_like(c)
    far = c > _MAX_REACH
    near = c < _MIN_REACH
    scale = np.where(far, _MAX_REACH / np.maximum(c, 1e-12), scale)
    # For a degenerate direction (c == 0) point the leg straight down.
    near_down = np.where(c > 1e-12, down, 1.0)
    near_r = np.where(c > 1e-12, r, 0.0)
    c_near = np.maximum(np.hypot(near_r, near_down), 1e-12)
    r = np.where(near, near_r * _MIN_REACH / c_near, r * scale)
    down = np.where(near, near_down * _MIN_REACH / c_near, down * scale)
    reachable &= ~(far | near)
    c = np.hypot(r, down)
    return r, down, c, reachable


def hexapod_ros_local_to_body(local_m: np.ndarray) -> np.ndarray:
    """Convert foot positions in hexapod_ros' per-leg local frames to {B} [m], (..., 6, 3).

    hexapod_ros (ik.cpp) expresses each foot relative to its coxa joint as
    ``(feet_pos_x, feet_pos_y, feet_pos_z)`` with x pointing backwards (it negates
    INIT_FOOT_POS_X), y outwards (mirrored on the right side) and z downwards.
    """
    loc = _check_leg_array(local_m, "local_m")
    out = np.empty(loc.shape)
    out[..., 0] = geometry.COXA_MOUNT_XY_M[:, 0] - loc[..., 0]
    out[..., 1] = geometry.COXA_MOUNT_XY_M[:, 1] + geometry.SIDE_SIGN * loc[..., 1]
    out[..., 2] = _mount_z() - loc[..., 2]
    return out


def _check_leg_array(x: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape[-2:] != (geometry.N_LEGS, 3):
        raise ValueError(f"{name} must have shape (..., 6, 3), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or inf: {a}")
    return a


def goal_ticks_for_feet(foot_positions_m: np.ndarray) -> np.ndarray:
    """(18,) int64 goal ticks that put the feet at ``foot_positions_m`` (6, 3) in {B} [m]:
    :func:`inverse_kinematics` then the tick mapping (targets out of reach are clamped, as the
    IK does)."""
    return radians_to_ticks(inverse_kinematics(foot_positions_m).joint_angles_rad).goal_ticks


# ------------------------------------------------------------------ differential kinematics
#: |cos q_tibia| below which a leg counts as straight (femur and tibia in line, the planar
#: Jacobian's determinant side r L_f L_t cos q_t vanishes): within ~2.9 deg of fully stretched.
SINGULAR_COS_TIBIA = 0.05
#: Horizontal reach of the foot from the coxa axis [m] below which the coxa column of the
#: Jacobian vanishes (foot on the coxa axis).
SINGULAR_REACH_M = 0.01


def leg_jacobians(joint_angles_rad: np.ndarray) -> np.ndarray:
    """Analytic Jacobians d(foot position in {B}) / d(joint angles), shape (..., 6, 3, 3) [m/rad].

    ``J[..., leg, i, j] = d p_i / d q_j`` of :func:`forward_kinematics` (i: x, y, z of {B};
    j: coxa, femur, tibia). With psi = mount yaw + side * q_c the azimuth of the leg plane and
    (r, z) of :func:`leg_plane_positions`:

        dp/dq_c = side r (-sin psi, cos psi, 0)
        dp/dq_f = (dr/dq_f cos psi, dr/dq_f sin psi, dz/dq_f)
        dp/dq_t = (dr/dq_t cos psi, dr/dq_t sin psi, dz/dq_t)

    with dr/dq_f = -L_f sin q_f - L_t cos(q_f + q_t), dz/dq_f = -L_f cos q_f + L_t sin(q_f + q_t),
    dr/dq_t = -L_t cos(q_f + q_t), dz/dq_t = L_t sin(q_f + q_t). Its determinant is
    ``side r L_f L_t cos q_t``: singular for a straight leg or a foot on the coxa axis
    (:func:`singular_legs`).
    """
    q = _check_leg_array(joint_angles_rad, "joint_angles_rad")
    F, T = geometry.FEMUR_LENGTH_M, geometry.TIBIA_LENGTH_M
    qf, qt = q[..., 1], q[..., 2]
    knee = qf + qt
    r, _ = leg_plane_positions(q)
    psi = geometry.MOUNT_YAW_RAD + geometry.SIDE_SIGN * q[..., 0]
    c, s = np.cos(psi), np.sin(psi)
    dr_f = -F * np.sin(qf) - T * np.cos(knee)
    dz_f = -F * np.cos(qf) + T * np.sin(knee)
    dr_t = -T * np.cos(knee)
    dz_t = T * np.sin(knee)
    J = np.zeros(q.shape + (3,))
    J[..., 0, 0] = -geometry.SIDE_SIGN * r * s
    J[..., 1, 0] = geometry.SIDE_SIGN * r * c
    J[..., 0, 1], J[..., 1, 1], J[..., 2, 1] = dr_f * c, dr_f * s, dz_f
    J[..., 0, 2], J[..., 1, 2], J[..., 2, 2] = dr_t * c, dr_t * s, dz_t
    return J


def singular_legs(joint_angles_rad: np.ndarray) -> np.ndarray:
    """(..., 6) bool: legs whose Jacobian is (near) singular - a straight knee
    (|cos q_t| < SINGULAR_COS_TIBIA) or the foot within SINGULAR_REACH_M of the coxa axis."""
    q = _check_leg_array(joint_angles_rad, "joint_angles_rad")
    r, _ = leg_plane_positions(q)
    return (np.abs(np.cos(q[..., 2])) < SINGULAR_COS_TIBIA) | (np.abs(r) < SINGULAR_REACH_M)


def _rot_z(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(np.shape(a) + (3, 3))
    out[..., 0, 0], out[..., 0, 1], out[..., 1, 0], out[..., 1, 1] = c, -s, s, c
    out[..., 2, 2] = 1.0
    return out


def _rot_y(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(np.shape(a) + (3, 3))
    out[..., 0, 0], out[..., 0, 2], out[..., 2, 0], out[..., 2, 2] = c, s, -s, c
    out[..., 1, 1] = 1.0
    return out


def link_rotations(joint_angles_rad: np.ndarray) -> dict[str, np.ndarray]:
    """Orientations in {B} of each leg's link frames (the URDF's, :mod:`hexapod_gym.robot.urdf`),
    (..., 6, 3, 3) each: "coxa" = Rz(psi), "femur" = Rz(psi) Ry(q_f), "tibia" =
    Rz(psi) Ry(q_f + q_t), with psi = mount yaw + side q_c (columns: the link axes in {B})."""
    q = _check_leg_array(joint_angles_rad, "joint_angles_rad")
    rz = _rot_z(geometry.MOUNT_YAW_RAD + geometry.SIDE_SIGN * q[..., 0])
    return {"coxa": rz, "femur": rz @ _rot_y(q[..., 1]), "tibia": rz @ _rot_y(q[..., 1] + q[..., 2])}


def joint_origins_m(joint_angles_rad: np.ndarray,
                    rotations: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Origins in {B} of the coxa, femur and tibia (knee) joints [m], shape (..., 6, 3, 3)
    (axis -2: the joint, axis -1: x, y, z). ``rotations``: :func:`link_rotations` of the same
    angles if already computed."""
    q = _check_leg_array(joint_angles_rad, "joint_angles_rad")
    rot = link_rotations(q) if rotations is None else rotations
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, :2] = geometry.COXA_MOUNT_XY_M
    out[..., 0, 2] = _mount_z()
    out[..., 1, :] = out[..., 0, :] + geometry.COXA_LENGTH_M * rot["coxa"][..., :, 0]
    out[..., 2, :] = out[..., 1, :] + geometry.FEMUR_LENGTH_M * rot["femur"][..., :, 0]
    return out


def joint_axes_body(joint_angles_rad: np.ndarray,
                    rotations: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Unit joint axes in {B}, (..., 6, 3, 3) (axis -2: coxa, femur, tibia), oriented as the
    URDF's (0, 0, side) coxa axis and (0, 1, 0) femur and tibia axes, so that a positive joint
    torque about them is positive in the joint-angle direction. ``rotations``: as
    :func:`joint_origins_m`."""
    q = _check_leg_array(joint_angles_rad, "joint_angles_rad")
    rz = (link_rotations(q) if rotations is None else rotations)["coxa"]
    out = np.empty(q.shape[:-1] + (3, 3))
    out[..., 0, :] = 0.0
    out[..., 0, 2] = geometry.SIDE_SIGN
    out[..., 1, :] = rz[..., :, 1]
    out[..., 2, :] = rz[..., :, 1]
    return out
