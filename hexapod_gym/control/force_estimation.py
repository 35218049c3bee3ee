"""Foot contact forces from the servos' own feedback, for a PhantomX without foot force sensors.

§8.3.2 of the dissertation: "methods of estimating contact forces, based on the joint current
feedback available from the Dynamixel servos, should also be investigated". An AX-12A offers two
such signals (numpy only, vectorised over the six legs):

* **Present Load** (register 40-41, :func:`hexapod_gym.robot.ax12.present_load`): the drive its
  compliance law puts on the motor, a signed fraction of full drive in 1/1023 steps. Joint torque
  ``tau = load x tau_stall`` (:func:`joint_torques_from_load`; stall torque 1.5 N m at 12 V,
  linear in the supply voltage, ROBOTIS e-manual / ``reference/platform.md``).
* **Present position vs goal** (registers 36 and 30): the same drive recomputed from the position
  error through the compliance law (margin, punch, slope; :func:`joint_torques_from_position`).

Both give the *motor* torque. Error sources, in the order they matter on the simulated servo
(``studies/force_estimation_error.py`` measures them): the gear train's Coulomb friction
(``AX12AParams.coulomb_friction_nm``, 0.03 N m, an estimate; it holds a joint still under any
drive within +-F_c, so the true joint torque is anywhere in ``tau +- F_c``); the back-EMF term
``-tau_stall omega / omega_0`` of a moving joint (not in the drive); the drive's quantisation (one
position tick of the compliance slope is ~1/32 of full drive, ~0.04 N m, ~0.4 N at the foot); and
the legs' own dynamics (swing accelerations). The legs' weight is compensated
(:func:`gravity_joint_torques`, with the URDF's link masses, :mod:`hexapod_gym.robot.urdf`).

The foot force follows from the leg's static equilibrium (virtual work),

    tau_motor + Q_gravity + J(q)^T f = 0   =>   f = -J(q)^-T (tau_motor + Q_gravity)

with J the analytic leg Jacobian (:func:`hexapod_gym.robot.kinematics.leg_jacobians`) at the
foot tip and f the force of the terrain on the foot in {B}. It is then expressed in each foot's
force-sensor frame (:func:`body_to_sensor_frame`: z along the sensor axis, up the leg), the frame
and sign of :meth:`~hexapod_gym.backends.base.ServoBackend.read_foot_forces_n`, so the controller
takes it unchanged. A (near) singular leg (straight knee, foot on the coxa axis) gets a zero
force and a True flag in :attr:`ForceEstimate.singular`, never inf.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from hexapod_gym.robot import ax12, geometry, kinematics
from hexapod_gym.robot.rotations import matrices_from_xyzw
from hexapod_gym.robot.servo_map import ticks_to_radians

#: Standard gravity [m/s^2].
GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class ForceEstimate:
    """Foot forces estimated from joint torques.

    foot_forces_body_n: (6, 3) force of the terrain on each foot in {B} [N].
    foot_forces_sensor_n: (6, 3) the same in each foot's sensor frame [N] (z up the leg), what
        ``read_foot_forces_n`` returns.
    joint_torques_nm: (6, 3) the motor torques used, joint-angle direction [N m].
    singular: (6,) True where the leg's Jacobian is (near) singular: its force is set to 0.
    """

    foot_forces_body_n: np.ndarray
    foot_forces_sensor_n: np.ndarray
    joint_torques_nm: np.ndarray
    singular: np.ndarray


def _back_emf_nm(speed_ticks_per_s: np.ndarray | None, params: ax12.AX12AParams) -> np.ndarray:
    """Torque the motor loses to its speed [N m] (tick direction): ``speed_damping x omega``
    (the torque-speed line of :func:`hexapod_gym.robot.ax12.motor_torque_nm`); 0 without a
    speed."""
    if speed_ticks_per_s is None:
        return np.zeros(geometry.N_SERVOS)
    w = np.asarray(speed_ticks_per_s, dtype=float)
    if w.shape != (geometry.N_SERVOS,) or not np.all(np.isfinite(w)):
        raise ValueError(f"speed_ticks_per_s must be 18 finite values, got {w!r}")
    return params.speed_damping * (w / ax12.TICKS_PER_RAD)


def joint_torques_from_load(load_fraction: np.ndarray,
                            params: ax12.AX12AParams | None = None,
                            speed_ticks_per_s: np.ndarray | None = None) -> np.ndarray:
    """Motor torques [N m] (18,) in the joint-angle direction from Present Load fractions (18,)
    in [-1, 1] (servo tick direction): ``side_sign x (load x tau_stall(V) - back-EMF)``.

    speed_ticks_per_s: (18,) servo speeds [ticks/s] (tick direction) for the back-EMF term
    ``tau_stall omega / omega_0``: the drive is not the torque of a moving motor (a swinging
    leg's drive is mostly spent on its speed); None = a still motor.
    """
    params = params or ax12.AX12AParams()
    load = np.asarray(load_fraction, dtype=float)
    if load.shape != (geometry.N_SERVOS,) or not np.all(np.isfinite(load)):
        raise ValueError(f"load_fraction must be 18 finite values, got {load!r}")
    return geometry.servo_side_sign() * (load * params.stall_torque_nm
                                         - _back_emf_nm(speed_ticks_per_s, params))


def joint_torques_from_position(goal_ticks: np.ndarray, present_ticks: np.ndarray,
                                params: ax12.AX12AParams | None = None,
                                speed_ticks_per_s: np.ndarray | None = None) -> np.ndarray:
    """Motor torques [N m] (18,) in the joint-angle direction from goal and present positions
    [ticks] (18,) through the compliance law (:func:`hexapod_gym.robot.ax12.compliance_duty`),
    less the back-EMF of ``speed_ticks_per_s`` as in :func:`joint_torques_from_load`."""
    params = params or ax12.AX12AParams()
    goal = np.asarray(goal_ticks, dtype=float)
    present = np.asarray(present_ticks, dtype=float)
    for name, a in (("goal_ticks", goal), ("present_ticks", present)):
        if a.shape != (geometry.N_SERVOS,) or not np.all(np.isfinite(a)):
            raise ValueError(f"{name} must be 18 finite values, got {a!r}")
    duty = ax12.compliance_duty(goal - present, params)
    return geometry.servo_side_sign() * (duty * params.stall_torque_nm
                                         - _back_emf_nm(speed_ticks_per_s, params))


@lru_cache(maxsize=1)
def _link_masses() -> tuple[tuple[float, np.ndarray], ...]:
    """(mass [kg], centre of mass in the link frame [m]) of coxa, femur, tibia and foot (URDF)."""
    from hexapod_gym.robot.urdf import mass_table

    t = mass_table()
    return tuple((float(t[n].mass_kg), np.asarray(t[n].com_m, dtype=float))
                 for n in ("coxa", "femur", "tibia", "foot"))


@lru_cache(maxsize=1)
def _foot_frame() -> tuple[np.ndarray, np.ndarray]:
    """(origin in the tibia frame [m], rotation tibia-from-foot) of the sensor frame (URDF)."""
    from hexapod_gym.robot.urdf import FOOT_RADIUS_M, sensor_tilt_rad

    beta = sensor_tilt_rad()
    centre = np.array([FOOT_RADIUS_M * np.sin(beta), 0.0,
                       -geometry.TIBIA_LENGTH_M + FOOT_RADIUS_M * np.cos(beta)])
    c, s = np.cos(beta), np.sin(beta)
    return centre, np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def sensor_rotations(joint_angles_rad: np.ndarray,
                     rotations: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Orientation of each foot's sensor frame in {B}, (..., 6, 3, 3) (columns: its axes).
    ``rotations``: :func:`~hexapod_gym.robot.kinematics.link_rotations` if already computed."""
    _, r_tf = _foot_frame()
    rot = kinematics.link_rotations(joint_angles_rad) if rotations is None else rotations
    return rot["tibia"] @ r_tf


def body_to_sensor_frame(joint_angles_rad: np.ndarray, forces_body_n: np.ndarray,
                         rotations: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Forces (..., 6, 3) in {B} -> each foot's sensor frame: R^T f."""
    rot = sensor_rotations(joint_angles_rad, rotations)
    return np.einsum("...ji,...j->...i", rot, np.asarray(forces_body_n, dtype=float))


def gravity_body(quaternion_wxyz: np.ndarray | None) -> np.ndarray:
    """Gravity (3,) [m/s^2] in {B} for the IMU's orientation of {B} (None: level)."""
    g = np.array([0.0, 0.0, -GRAVITY_M_S2])
    if quaternion_wxyz is None:
        return g
    w, x, y, z = np.asarray(quaternion_wxyz, dtype=float)
    rot = matrices_from_xyzw(np.array([[x, y, z, w]]))[0]
    return rot.T @ g


def gravity_joint_torques(joint_angles_rad: np.ndarray,
                          gravity_body_m_s2: np.ndarray | None = None,
                          rotations: dict[str, np.ndarray] | None = None) -> np.ndarray:
    """Generalised force of the legs' own weight on each joint, (6, 3) [N m], joint-angle
    direction: ``Q_j = a_j . sum_l (c_l - o_j) x m_l g`` over the links l distal of joint j
    (coxa, femur, tibia, foot), computed as ``a_j . ((S_j - M_j o_j) x g)`` with S_j the sum of
    m_l c_l and M_j of m_l.

    joint_angles_rad: (6, 3); gravity_body_m_s2: (3,) gravity in {B} (None: level, -9.81 z);
    rotations: :func:`~hexapod_gym.robot.kinematics.link_rotations` if already computed.
    """
    q = kinematics._check_leg_array(joint_angles_rad, "joint_angles_rad")
    g = np.array([0.0, 0.0, -GRAVITY_M_S2]) if gravity_body_m_s2 is None else np.asarray(
        gravity_body_m_s2, dtype=float)
    rot = kinematics.link_rotations(q) if rotations is None else rotations
    origins = kinematics.joint_origins_m(q, rot)  # (6, 3 joints, 3)
    axes = kinematics.joint_axes_body(q, rot)
    (m_c, c_c), (m_f, c_f), (m_t, c_t), (m_s, c_s) = _link_masses()
    centre, r_tf = _foot_frame()
    c_s_tibia = centre + r_tf @ c_s
    # m_l c_l of each link in {B}
    mc_coxa = m_c * (origins[:, 0] + rot["coxa"] @ c_c)
    mc_femur = m_f * (origins[:, 1] + rot["femur"] @ c_f)
    mc_distal = m_t * (origins[:, 2] + rot["tibia"] @ c_t) + m_s * (
        origins[:, 2] + rot["tibia"] @ c_s_tibia)
    s2 = mc_distal
    s1 = s2 + mc_femur
    s0 = s1 + mc_coxa
    lever = np.stack([s0 - (m_c + m_f + m_t + m_s) * origins[:, 0],
                      s1 - (m_f + m_t + m_s) * origins[:, 1],
                      s2 - (m_t + m_s) * origins[:, 2]], axis=1)  # (6, 3 joints, 3)
    moment = np.empty_like(lever)  # lever x g
    moment[..., 0] = lever[..., 1] * g[2] - lever[..., 2] * g[1]
    moment[..., 1] = lever[..., 2] * g[0] - lever[..., 0] * g[2]
    moment[..., 2] = lever[..., 0] * g[1] - lever[..., 1] * g[0]
    return np.einsum("lji,lji->lj", axes, moment)


def foot_forces_from_joint_torques(
    joint_angles_rad: np.ndarray,
    joint_torques_nm: np.ndarray,
    gravity_body_m_s2: np.ndarray | None = None,
    compensate_gravity: bool = True,
) -> ForceEstimate:
    """Foot forces from motor torques by the static balance ``tau + Q_g + J^T f = 0``.

    joint_angles_rad: (6, 3) or (18,) joint angles [rad]; joint_torques_nm: (6, 3) or (18,)
    motor torques in the joint-angle direction [N m]; gravity_body_m_s2: (3,) gravity in {B}
    (None: level). compensate_gravity: subtract the legs' own weight (Q_g). Singular legs
    (:func:`hexapod_gym.robot.kinematics.singular_legs`) get zero force and a True flag.
    """
    q = np.asarray(joint_angles_rad, dtype=float).reshape(geometry.N_LEGS, 3)
    tau = np.asarray(joint_torques_nm, dtype=float).reshape(geometry.N_LEGS, 3)
    if not np.all(np.isfinite(tau)):
        raise ValueError(f"joint_torques_nm contains NaN or inf: {tau}")
    J = kinematics.leg_jacobians(q)
    singular = kinematics.singular_legs(q)
    rot = kinematics.link_rotations(q)
    rhs = -tau
    if compensate_gravity:
        rhs = rhs - gravity_joint_torques(q, gravity_body_m_s2, rot)
    jt = np.swapaxes(J, -1, -2).copy()
    jt[singular] = np.eye(3)  # solved, then discarded: no inf from a singular matrix
    f = np.linalg.solve(jt, rhs[..., None])[..., 0]
    f[singular] = 0.0
    return ForceEstimate(f, body_to_sensor_frame(q, f, rot), tau, singular)


def estimate_from_load(present_ticks: np.ndarray, load_fraction: np.ndarray,
                       quaternion_wxyz: np.ndarray | None = None,
                       params: ax12.AX12AParams | None = None,
                       speed_ticks_per_s: np.ndarray | None = None) -> ForceEstimate:
    """Foot forces from present positions (18,) [ticks] and Present Load fractions (18,)
    (speeds [ticks/s] for the back-EMF, optional)."""
    q = ticks_to_radians(np.asarray(present_ticks, dtype=float)).reshape(geometry.N_LEGS, 3)
    tau = joint_torques_from_load(load_fraction, params, speed_ticks_per_s)
    return foot_forces_from_joint_torques(q, tau, gravity_body(quaternion_wxyz))


def estimate_from_position(present_ticks: np.ndarray, goal_ticks: np.ndarray,
                           quaternion_wxyz: np.ndarray | None = None,
                           params: ax12.AX12AParams | None = None,
                           speed_ticks_per_s: np.ndarray | None = None) -> ForceEstimate:
    """Foot forces from present and goal positions (18,) [ticks] through the compliance law
    (speeds [ticks/s] for the back-EMF, optional)."""
    q = ticks_to_radians(np.asarray(present_ticks, dtype=float)).reshape(geometry.N_LEGS, 3)
    tau = joint_torques_from_position(goal_ticks, present_ticks, params, speed_ticks_per_s)
    return foot_forces_from_joint_torques(q, tau, gravity_body(quaternion_wxyz))
