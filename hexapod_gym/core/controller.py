"""The Figure 7.4 posture controller's servo-loop tick as one numba kernel over N robots.

:func:`controller_step` runs, for each robot of ``rows``, the blocks of Figure 7.4 in the order
of the numpy controller it replaced (its block classes in :mod:`hexapod_gym.control`, the
reference), over explicit (N, ...) state arrays written in place:

1. gait engine (:func:`hexapod_gym.core.gait.gait_step`: the hexapod_ros tripod or a §8.3.1
   phase gait), every tick;
2. posture estimate: forward kinematics of the present ticks (servo map of SPEC §2 /
   Appendix C), contacts (sensor z force > threshold, §7.2.1), height h = -mean z of the feet
   in contact (eq 7.1; all six, eq 6.1, for the standing set), held when no foot is in
   contact; roll and pitch from the IMU quaternion (ZYX Euler angles, §5.2.1);
3. every ``vmc.period_s`` (20 Hz, §6.1.2.2): the VMC (:func:`hexapod_gym.core.vmc.vmc_update`,
   eq 6.14-6.29) and the force distribution (:func:`hexapod_gym.core.distribution.distribute`,
   eq 6.35 / 7.2 / the §7.2.3.2 cases / the general method), whose setpoints and leg phases
   are held between updates (§7.2.5);
4. the single leg force controllers, standing (eq 6.37-6.48) or walking (eq 7.3-7.21), with
   the force setpoint limits of Table 7.3, gain scheduling (§8.3.3) and the hold of legs
   with an invalid force reading;
5. z_r = z_d + Δz (eq 6.43 / 7.3) plus the foot z residual, the clamped IK (the hexapod_ros
   law-of-cosines IK, :mod:`hexapod_gym.robot.kinematics`) and the tick mapping
   ticks = 512 + round(sign (q - offset) 1023 / 300 deg);
6. the hexapod_ros ServoDriver slew limit (``interpolation_ticks_per_s``, §6.1.4.2).

Every operation is the reference's numpy operation on the same operands in the same order
(elementwise, or numpy's own sequential sum for the height's mean over at most six feet;
numba's libm sin/cos/atan2/hypot/acos are the ones numpy uses on this build, and its BLAS
and LAPACK calls the same routines), so the results equal the reference bit for bit
(``tests/core/test_controller_kernels.py``).

Parameters come in as float vectors and small arrays (:func:`control_param_vector`, the gait's
:func:`~hexapod_gym.core.gait.gait_param_vector`, the VMC's coefficient array), built by
:class:`hexapod_gym.control.posture_controller.BatchPostureController` from its dataclasses. The state is
packed per robot into three arrays (float, bool, int64; the column layouts ``FS``, ``BS``,
``IS``) and so are the diagnostics of each robot's last step (``FD``, ``BD``, ``ID``); a column
block is ``array[:, off:off + size]``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hexapod_gym.core.distribution import distribute
from hexapod_gym.core.gait import gait_step
from hexapod_gym.core.vmc import vmc_update
from hexapod_gym.robot import geometry

__all__ = ["BD", "BS", "FD", "FS", "ID", "IS", "control_param_vector", "controller_step",
           "leg_geometry", "new_arrays", "posture_layer_step"]


def _layout(spec: tuple[tuple[str, int], ...]) -> tuple[dict[str, tuple[int, int]], int]:
    out, k = {}, 0
    for name, size in spec:
        out[name] = (k, size)
        k += size
    return out, k


#: float state per robot: name -> (offset, size)
FS, N_FS = _layout((
    ("smooth", 3), ("phase", 1), ("gain", 1), ("xy", 12), ("yaw", 6), ("lift", 6),
    ("last_height", 1), ("vmc_d", 3), ("vmc_y", 3), ("vmc_int", 3), ("next_vmc", 1),
    ("vmc_out", 3), ("vmc_err", 3), ("base_f", 6), ("i", 6), ("e_f", 6), ("e_s", 6),
    ("e_c", 6), ("dp", 6), ("dz", 6), ("servo", 18), ("setpoints", 3), ("t_off", 1)))
#: bool state: the gait's [swing_a, active, stopping] and swing group, ...
BS, N_BS = _layout((
    ("gait_flags", 3), ("group", 6), ("last_height_set", 1), ("vmc_y_set", 1),
    ("dist_legs", 6), ("prev_legs", 6), ("leg_swing", 6), ("swing_prev", 6),
    ("servo_set", 1)))
#: int64 state
IS, N_IS = _layout((("cycles", 1), ("tick", 1), ("case", 1)))
#: float diagnostics of each robot's last step
FD, N_FD = _layout((
    ("time", 1), ("height", 1), ("roll", 1), ("pitch", 1), ("feet", 18), ("fz", 6),
    ("setpoints", 3), ("vmc_out", 3), ("vmc_err", 3), ("f_set", 6), ("phase", 1),
    ("gait_feet", 18), ("dz", 6), ("dp", 6), ("res", 6), ("targets", 18), ("ik_targets", 18),
    ("q", 18), ("fres", 6)))
BD, N_BD = _layout((
    ("contact", 6), ("vmc_updated", 1), ("dist_legs", 6), ("gait_swing", 6),
    ("leg_swing", 6), ("active", 1), ("sat", 6), ("reach", 6), ("in_range", 18),
    ("force_valid", 6), ("degraded", 1)))
ID, N_ID = _layout((("tick", 1), ("n_feet", 1), ("case", 1), ("ik_ticks", 18),
                    ("goal", 18)))

# the column offsets as module constants for the kernel
_F_SMOOTH, _F_PHASE, _F_GAIN, _F_XY, _F_YAW, _F_LIFT = (FS[k][0] for k in (
    "smooth", "phase", "gain", "xy", "yaw", "lift"))
_F_LAST_H, _F_VMC_D, _F_VMC_Y, _F_VMC_INT, _F_NEXT_VMC = (FS[k][0] for k in (
    "last_height", "vmc_d", "vmc_y", "vmc_int", "next_vmc"))
_F_VMC_OUT, _F_VMC_ERR, _F_BASE_F, _F_I, _F_EF, _F_ES, _F_EC, _F_DP, _F_DZ = (FS[k][0] for k in (
    "vmc_out", "vmc_err", "base_f", "i", "e_f", "e_s", "e_c", "dp", "dz"))
_F_SERVO, _F_SETP, _F_TOFF = FS["servo"][0], FS["setpoints"][0], FS["t_off"][0]
_B_GFLAGS, _B_GROUP, _B_LAST_H, _B_VMC_Y, _B_DLEGS, _B_PLEGS, _B_LSWING, _B_SWPREV, \
    _B_SERVO = (BS[k][0] for k in ("gait_flags", "group", "last_height_set", "vmc_y_set",
                                   "dist_legs", "prev_legs", "leg_swing", "swing_prev",
                                   "servo_set"))
_I_CYCLES, _I_TICK, _I_CASE = IS["cycles"][0], IS["tick"][0], IS["case"][0]
_D_TIME, _D_HEIGHT, _D_ROLL, _D_PITCH, _D_FEET, _D_FZ, _D_SETP, _D_VOUT, _D_VERR = (
    FD[k][0] for k in ("time", "height", "roll", "pitch", "feet", "fz", "setpoints",
                       "vmc_out", "vmc_err"))
_D_FSET, _D_PHASE, _D_GFEET, _D_DZ, _D_DP, _D_RES, _D_TARGETS, _D_IKT, _D_Q, _D_FRES = (
    FD[k][0] for k in ("f_set", "phase", "gait_feet", "dz", "dp", "res", "targets",
                       "ik_targets", "q", "fres"))
_DB_CONTACT, _DB_VUPD, _DB_DLEGS, _DB_GSWING, _DB_LSWING, _DB_ACTIVE, _DB_SAT, _DB_REACH, \
    _DB_INRANGE, _DB_FV, _DB_DEGR = (BD[k][0] for k in (
        "contact", "vmc_updated", "dist_legs", "gait_swing", "leg_swing", "active", "sat",
        "reach", "in_range", "force_valid", "degraded"))
_DI_TICK, _DI_NFEET, _DI_CASE, _DI_IKT, _DI_GOAL = (ID[k][0] for k in (
    "tick", "n_feet", "case", "ik_ticks", "goal"))

#: indices into the control parameter vector (:func:`control_param_vector`)
(C_DT, C_COMPENSATED, C_WALKING, C_CONTACT_N, C_HEIGHT_CONTACT, C_VMC_PERIOD, C_VMC_INT_ON,
 C_GENERAL, C_F_MIN, C_F_MAX, C_PRIORITY, C_LEVER, C_KP, C_KI, C_KC, C_TT, C_Z_LO, C_Z_HI,
 C_E_LIM, C_SCHED_P, C_KP_SW, C_SCHED_I, C_KI_SW, C_SLEW, C_MAX_STEP, C_NOM_Z, C_PERIOD) = range(27)
N_CONTROL_PARAMS = 27

#: leg geometry rows (:func:`leg_geometry`, (7, 6)): coxa mount x, y [m], cos / sin / -sin of
#: the mount yaw, side sign, middle-leg flag (geometry.py, Appendix C)
L_MX, L_MY, L_COS, L_SIN, L_NSIN, L_SIDE, L_MIDDLE = range(7)
#: servo rows ((3, 18)): offset [rad], sign * TICKS_PER_RAD, sign (servo_map, SPEC §2)
S_OFF, S_SIGN_TPR, S_SIGN = range(3)
#: scalars of the kinematics (robot.geometry / robot.kinematics, Appendix C): coxa, femur and
#: tibia lengths [m], the mount z (-IMU above the coxa plane) [m], the reach limits [m], the
#: AX-12A ticks per rad and its centre / lowest / highest tick (SPEC §2, Appendix C)
(K_COXA, K_FEMUR, K_TIBIA, K_MOUNT_Z, K_MAX_REACH, K_MIN_REACH, K_MIN_HORIZ, K_TPR, K_CENTER,
 K_MIN_TICK, K_MAX_TICK) = range(11)


def leg_geometry() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(legs (7, 6), servos (3, 18), kinematics (11,)): the robot's geometry as the kernels
    take it, computed with the same numpy expressions as robot.kinematics / robot.servo_map
    (so the same floats)."""
    from hexapod_gym.robot import kinematics, servo_map

    legs = np.zeros((7, geometry.N_LEGS))
    legs[L_MX] = geometry.COXA_MOUNT_XY_M[:, 0]
    legs[L_MY] = geometry.COXA_MOUNT_XY_M[:, 1]
    legs[L_COS] = kinematics._COS_YAW
    legs[L_SIN] = kinematics._SIN_YAW
    legs[L_NSIN] = kinematics._NEG_SIN_YAW
    legs[L_SIDE] = geometry.SIDE_SIGN
    legs[L_MIDDLE, list(geometry.MIDDLE_LEGS)] = 1.0
    servos = np.zeros((3, geometry.N_SERVOS))
    servos[S_OFF] = servo_map._OFFSET
    servos[S_SIGN_TPR] = servo_map._SIGN * geometry.TICKS_PER_RAD
    servos[S_SIGN] = servo_map._SIGN
    kin = np.zeros(11)
    kin[K_COXA], kin[K_FEMUR], kin[K_TIBIA] = (geometry.COXA_LENGTH_M, geometry.FEMUR_LENGTH_M,
                                               geometry.TIBIA_LENGTH_M)
    kin[K_MOUNT_Z] = kinematics._mount_z()
    kin[K_MAX_REACH], kin[K_MIN_REACH] = kinematics._MAX_REACH, kinematics._MIN_REACH
    kin[K_MIN_HORIZ] = kinematics.MIN_HORIZONTAL_REACH_M
    kin[K_TPR] = geometry.TICKS_PER_RAD
    kin[K_CENTER], kin[K_MIN_TICK], kin[K_MAX_TICK] = (geometry.CENTER_TICK, geometry.MIN_TICK,
                                                       geometry.MAX_TICK)
    return legs, servos, kin


def control_param_vector(**kw: float) -> np.ndarray:
    """The control parameter vector from keyword values named as the C_* indices, lower case
    without the prefix (e.g. ``dt=0.01, compensated=1.0``); missing ones are 0."""
    v = np.zeros(N_CONTROL_PARAMS)
    names = {k[2:].lower(): i for k, i in globals().items()
             if k.startswith("C_") and isinstance(i, int)}
    for k, x in kw.items():
        v[names[k]] = x
    return v


def new_arrays(n: int) -> dict[str, np.ndarray]:
    """Zeroed state and diagnostics arrays of n robots: "fs", "bs", "is", "fd", "bd", "id"."""
    return {"fs": np.zeros((n, N_FS)), "bs": np.zeros((n, N_BS), dtype=np.bool_),
            "is": np.zeros((n, N_IS), dtype=np.int64), "fd": np.zeros((n, N_FD)),
            "bd": np.zeros((n, N_BD), dtype=np.bool_), "id": np.zeros((n, N_ID), dtype=np.int64)}


@numba.njit(cache=True, error_model="numpy")
def _forward_kinematics(q, legs, kin, out):
    """Feet (6, 3) in {B} [m] of joint angles q (6, 3) (kinematics._forward_kinematics)."""
    cl, fl, tl = kin[K_COXA], kin[K_FEMUR], kin[K_TIBIA]
    for leg in range(6):
        qf = q[leg, 1]
        knee = qf + q[leg, 2]
        r = cl + fl * math.cos(qf) - tl * math.sin(knee)
        z = -fl * math.sin(qf) - tl * math.cos(knee)
        az = legs[L_SIDE, leg] * q[leg, 0]
        u = r * math.cos(az)
        v = r * math.sin(az)
        out[leg, 0] = legs[L_MX, leg] + legs[L_COS, leg] * u - legs[L_SIN, leg] * v
        out[leg, 1] = legs[L_MY, leg] + legs[L_SIN, leg] * u + legs[L_COS, leg] * v
        out[leg, 2] = kin[K_MOUNT_Z] + z


@numba.njit(cache=True, error_model="numpy")
def _inverse_kinematics(p, legs, kin, q, reach):
    """Clamped IK (kinematics.inverse_kinematics) of targets p (6, 3): writes q (6, 3) and
    reach (6,) bool; returns True if every target was in reach."""
    fl, tl = kin[K_FEMUR], kin[K_TIBIA]
    max_r, min_r, min_h = kin[K_MAX_REACH], kin[K_MIN_REACH], kin[K_MIN_HORIZ]
    all_in = True
    for leg in range(6):
        dx = p[leg, 0] - legs[L_MX, leg]
        dy = p[leg, 1] - legs[L_MY, leg]
        dz = p[leg, 2] - kin[K_MOUNT_Z]
        u = legs[L_COS, leg] * dx + legs[L_SIN, leg] * dy
        v = legs[L_NSIN, leg] * dx + legs[L_COS, leg] * dy
        azimuth = math.atan2(v, u)
        r = math.hypot(u, v) - kin[K_COXA]
        down = -dz
        too_close = r < min_h
        c = math.hypot(r, down)
        ok = not (too_close or c > max_r or c < min_r)
        if not ok:  # kinematics._clamp_to_workspace
            if too_close:
                r = min_h
            c = math.hypot(r, down)
            far = c > max_r
            near = c < min_r
            scale = max_r / max(c, 1e-12) if far else 1.0
            near_down = down if c > 1e-12 else 1.0
            near_r = r if c > 1e-12 else 0.0
            c_near = max(math.hypot(near_r, near_down), 1e-12)
            if near:
                r = near_r * min_r / c_near
                down = near_down * min_r / c_near
            else:
                r = r * scale
                down = down * scale
            ok = not (too_close or far or near)
            c = math.hypot(r, down)
            all_in = False
        reach[leg] = ok
        cc = c * c
        b = (fl * fl - tl * tl + cc) / (2.0 * fl * c)
        angle_b = math.acos(min(max(b, -1.0), 1.0))
        cg = (fl * fl + tl * tl - cc) / (2.0 * fl * tl)
        angle_c = math.acos(min(max(cg, -1.0), 1.0))
        theta = math.atan2(r, down)
        q[leg, 0] = legs[L_SIDE, leg] * azimuth
        q[leg, 1] = np.pi / 2 - (theta + angle_b)
        q[leg, 2] = np.pi / 2 - angle_c
    return all_in


@numba.njit(cache=True, error_model="numpy")
def _roll_pitch(quat):
    """Roll, pitch [rad] of a (w, x, y, z) quaternion, normalised by its 2-norm first
    (rotations.roll_pitch_from_quaternion: ZYX Euler angles, §5.2.1)."""
    norm = math.sqrt(np.dot(quat, quat))
    w, x, y, z = quat[0] / norm, quat[1] / norm, quat[2] / norm, quat[3] / norm
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    s = 2.0 * (w * y - z * x)
    pitch = math.asin(min(max(s, -1.0), 1.0))
    return roll, pitch


@numba.njit(cache=True, error_model="numpy")
def _leg_force(cp, walking, leg, f_set, f_m, z_d, valid, fsn, bsn):
    """One leg's force controller sample (leg_force.integrate, standing_law / walking_law,
    hold_invalid): setpoint f_set and sensor z force f_m [N], gait z_d [m], ``valid`` reading.
    State in the robot's rows fsn / bsn in place. Returns (Δz [m], Δp [m], saturated).

    Standing (eq 6.37-6.48): I_k = I_{k-1} + dt (-K_I e_f,{k-1} + e_s,{k-1} / T_t),
    Δp = -K_P e_f + I, Δz = clip(Δp), e_s = Δz - Δp. Walking (eq 7.3-7.21): the integral also
    takes -K_C e_c,{k-1}, z_t = z_d + Δp, z_r = clip(z_t, z_nom + z_lower, z_nom + z_upper)
    (§7.3.2), e_s = clip(z_r - z_t, ±0.015 m) (eq 7.4), e_c = K_S Δp with K_S = 1 in swing
    (eq 7.12-7.14), the swing K_P / K_I with gain scheduling (§8.3.3). An invalid reading holds
    the leg's integrator, errors and Δz."""
    dt = cp[C_DT]
    i_old = fsn[_F_I + leg]
    ef_old = fsn[_F_EF + leg]
    es_old = fsn[_F_ES + leg]
    ec_old = fsn[_F_EC + leg]
    dp_old = fsn[_F_DP + leg]
    dz_old = fsn[_F_DZ + leg]
    k_i = cp[C_KI]
    if walking and cp[C_SCHED_I] != 0.0 and bsn[_B_SWPREV + leg]:
        k_i = cp[C_KI_SW]  # the phase of sample k-1
    integral = i_old + dt * (-k_i * ef_old - cp[C_KC] * ec_old + es_old / cp[C_TT])
    e_f = f_set - f_m  # eq 6.38
    sw = bsn[_B_LSWING + leg]
    if walking:
        bsn[_B_SWPREV + leg] = sw
        k_p = cp[C_KP_SW] if (cp[C_SCHED_P] != 0.0 and sw) else cp[C_KP]
        dp = -k_p * e_f + integral
        z_t = z_d + dp  # eq 7.3
        z_r = min(max(z_t, cp[C_NOM_Z] + cp[C_Z_LO]), cp[C_NOM_Z] + cp[C_Z_HI])
        lim = cp[C_E_LIM]
        e_s = min(max(z_r - z_t, -lim), lim)  # eq 7.4
        e_c = dp if sw else 0.0  # eq 7.12-7.14
        delta_z = z_r - z_d
        sat = z_r != z_t
        fsn[_F_EC + leg] = e_c
    else:
        dp = -cp[C_KP] * e_f + integral  # eq 6.48
        delta_z = min(max(dp, cp[C_Z_LO]), cp[C_Z_HI])
        e_s = delta_z - dp  # eq 6.39
        sat = delta_z != dp
    if not valid:  # an invalid reading holds the leg (leg_force.hold_invalid)
        integral, e_f, e_s, dp, delta_z = i_old, ef_old, es_old, dp_old, dz_old
        if walking:
            fsn[_F_EC + leg] = ec_old
            sat = False
        else:
            sat = delta_z != dp
    fsn[_F_I + leg] = integral
    fsn[_F_EF + leg] = e_f
    fsn[_F_ES + leg] = e_s
    fsn[_F_DP + leg] = dp
    fsn[_F_DZ + leg] = delta_z
    return delta_z, dp, sat


@numba.njit(cache=True, error_model="numpy")
def _estimate(k, cp, legs, servos, kin, ticks, quat, forces, fsn, bsn, q6, feet_m):
    """Block 2, the posture estimate of batch row k (PostureEstimator.update): forward
    kinematics of the present ticks into feet_m (6, 3) [m] {B}, the height (eq 7.1 / 6.1, held
    when no foot is in contact; the estimate's state in fsn / bsn), roll and pitch from the
    IMU. Returns (h [m], roll [rad], pitch [rad], n_feet)."""
    for s in range(18):
        q6[s // 3, s % 3] = (servos[S_OFF, s]
                             + (ticks[k, s] - kin[K_CENTER]) / servos[S_SIGN_TPR, s])
    _forward_kinematics(q6, legs, kin, feet_m)
    thr = cp[C_CONTACT_N]
    n_feet = 0
    zsum = 0.0
    n_contact = 0
    for leg in range(6):
        if forces[k, leg, 2] > thr:
            n_contact += 1
    if cp[C_HEIGHT_CONTACT] != 0.0:
        for leg in range(6):
            if forces[k, leg, 2] > thr:
                zsum += feet_m[leg, 2]
        n_feet = n_contact
    else:
        for leg in range(6):
            zsum += feet_m[leg, 2]
        n_feet = 6
    if n_feet > 0:
        h = -(zsum / n_feet)
    elif bsn[_B_LAST_H]:
        h = fsn[_F_LAST_H]
    else:
        zsum = 0.0
        for leg in range(6):
            zsum += feet_m[leg, 2]
        h = -(zsum / 6)
    fsn[_F_LAST_H] = h
    bsn[_B_LAST_H] = True
    roll, pitch = _roll_pitch(quat[k])
    return h, roll, pitch, n_feet


@numba.njit(cache=True, error_model="numpy")
def _posture_layer(t, cp, coef, walking, h, roll, pitch, feet_m, gswing, fv_k, middle, fsn,
                   bsn, isn, y3, w3, xy, stance, legs_tmp, f_tmp):
    """Block 3 at controller time t [s] if it is due (every ``vmc.period_s``, 20 Hz,
    §6.1.2.2): the VMC (eq 6.14-6.29) on the estimate (h, roll, pitch) and the force
    distribution (eq 6.35 / 7.2, the §7.2.3.2 cases, the general method) over the feet xy of
    feet_m with the gait's swing legs ``gswing`` and the valid readings fv_k (6,) bool; the
    setpoints and leg phases are held in fsn / bsn / isn. Returns True if it ran."""
    if not (cp[C_COMPENSATED] != 0.0 and t >= fsn[_F_NEXT_VMC] - 1e-9):
        return False
    # next update one VMC period after the previous due time (the mean rate stays 20 Hz
    # when the control period does not divide 0.05 s)
    while fsn[_F_NEXT_VMC] <= t + 1e-9:
        fsn[_F_NEXT_VMC] += cp[C_VMC_PERIOD]
    y3[0], y3[1], y3[2] = h, roll, pitch
    vmc_update(coef, cp[C_VMC_INT_ON] != 0.0, cp[C_VMC_PERIOD],
               fsn[_F_SETP:_F_SETP + 3], y3, fsn[_F_VMC_D:_F_VMC_D + 3],
               fsn[_F_VMC_Y:_F_VMC_Y + 3], bsn[_B_VMC_Y:_B_VMC_Y + 1],
               fsn[_F_VMC_INT:_F_VMC_INT + 3], fsn[_F_VMC_OUT:_F_VMC_OUT + 3],
               fsn[_F_VMC_ERR:_F_VMC_ERR + 3])
    for j in range(3):
        w3[j] = fsn[_F_VMC_OUT + j]
    any_invalid = False
    for leg in range(6):
        xy[leg, 0] = feet_m[leg, 0]
        xy[leg, 1] = feet_m[leg, 1]
        stance[leg] = not gswing[leg]
        if not fv_k[leg]:
            any_invalid = True
    case = distribute(w3, xy, stance, fv_k, any_invalid, walking,
                      cp[C_GENERAL] != 0.0, bsn[_B_PLEGS:_B_PLEGS + 6],
                      middle, cp[C_F_MIN], cp[C_F_MAX], cp[C_PRIORITY],
                      cp[C_LEVER], legs_tmp, f_tmp)
    isn[_I_CASE] = case
    for leg in range(6):
        bsn[_B_DLEGS + leg] = legs_tmp[leg]
        fsn[_F_BASE_F + leg] = f_tmp[leg]
        bsn[_B_LSWING + leg] = not stance[leg]
    return True


@numba.njit(cache=True, error_model="numpy")
def _step_one(k, n, cp, gait_kind, gp, nominal, offsets, tripod_a, coef, legs, servos, kin,
              ticks, quat, forces, cmds, res, has_res, fres, has_fres, fv, fs, bs, ist, fd, bd,
              idg, goals, feet_d, gswing, q6, feet_m, targets, q, reach, y3, w3, xy, stance,
              legs_tmp, f_tmp, middle):
    """Robot n's tick (batch row k); scratch arrays are passed in (no allocation)."""
    compensated = cp[C_COMPENSATED] != 0.0
    walking = cp[C_WALKING] != 0.0
    fsn, bsn, isn = fs[n], bs[n], ist[n]
    # --- 1. gait engine
    phase = gait_step(gait_kind, gp, nominal, offsets, tripod_a, cmds[k],
                      fsn[_F_SMOOTH:_F_SMOOTH + 3], fsn[_F_PHASE:_F_PHASE + 1],
                      fsn[_F_GAIN:_F_GAIN + 1], fsn[_F_XY:_F_XY + 12].reshape((6, 2)),
                      fsn[_F_YAW:_F_YAW + 6], fsn[_F_LIFT:_F_LIFT + 6],
                      bsn[_B_GROUP:_B_GROUP + 6], bsn[_B_GFLAGS:_B_GFLAGS + 3],
                      isn[_I_CYCLES:_I_CYCLES + 1], feet_d, gswing)
    # --- 2. posture estimate
    h, roll, pitch, n_feet = _estimate(k, cp, legs, servos, kin, ticks, quat, forces, fsn, bsn,
                                       q6, feet_m)
    thr = cp[C_CONTACT_N]
    # --- 3. VMC and force distribution (20 Hz); the controller clock is
    # tick * control period + the offset a variable-period loop accumulates (exactly 0.0 on a
    # fixed-period loop)
    tick = isn[_I_TICK]
    t = tick * cp[C_PERIOD] + fsn[_F_TOFF]
    vmc_updated = _posture_layer(t, cp, coef, walking, h, roll, pitch, feet_m, gswing, fv[k],
                                 middle, fsn, bsn, isn, y3, w3, xy, stance, legs_tmp, f_tmp)
    # --- 4. leg force controllers
    fdn, bdn, idn = fd[n], bd[n], idg[n]
    for leg in range(6):
        z_d = feet_d[leg, 2]
        if compensated:
            f_base = fsn[_F_BASE_F + leg]
            if has_fres[k]:
                f_base = f_base + fres[k, leg]
            f_set = min(max(f_base, cp[C_F_MIN]), cp[C_F_MAX])  # Table 7.3
            delta_z, dp, sat = _leg_force(cp, walking, leg, f_set, forces[k, leg, 2], z_d,
                                          fv[k, leg], fsn, bsn)
        else:
            f_set = 0.0
            delta_z = 0.0
            dp = 0.0
            sat = False
        fdn[_D_FSET + leg] = f_set
        fdn[_D_FRES + leg] = fres[k, leg] if has_fres[k] else 0.0
        fdn[_D_DZ + leg] = delta_z
        fdn[_D_DP + leg] = dp
        bdn[_DB_SAT + leg] = sat
        # --- 5. z_r = z_d + Δz (eq 6.43 / 7.3) plus the residual, IK targets
        z_ref = z_d + delta_z
        if has_res[k]:
            z_ref = z_ref + res[k, leg]
            fdn[_D_RES + leg] = res[k, leg]
        else:
            fdn[_D_RES + leg] = 0.0
        targets[leg, 0] = feet_d[leg, 0]
        targets[leg, 1] = feet_d[leg, 1]
        targets[leg, 2] = z_ref
    all_in = _inverse_kinematics(targets, legs, kin, q, reach)
    if not all_in:
        _forward_kinematics(q, legs, kin, feet_m)  # the clamped targets (feet_m is free now)
    # --- the tick mapping and the ServoDriver slew limit (§6.1.4.2)
    slew = cp[C_SLEW] != 0.0
    if slew and not bsn[_B_SERVO]:
        for s in range(18):
            fsn[_F_SERVO + s] = ticks[k, s]
        bsn[_B_SERVO] = True
    max_step = cp[C_MAX_STEP]
    lo_t, hi_t = kin[K_MIN_TICK], kin[K_MAX_TICK]
    for s in range(18):
        leg, j = s // 3, s % 3
        tf = np.rint(kin[K_CENTER] + servos[S_SIGN, s] * (q[leg, j] - servos[S_OFF, s])
                     * kin[K_TPR])
        bdn[_DB_INRANGE + s] = tf >= lo_t and tf <= hi_t
        ik_tick = int(min(max(tf, lo_t), hi_t))
        idn[_DI_IKT + s] = ik_tick
        if slew:
            g = fsn[_F_SERVO + s]
            g = g + min(max(ik_tick - g, -max_step), max_step)
            fsn[_F_SERVO + s] = g
            goal = int(min(max(np.rint(g), lo_t), hi_t))
        else:
            goal = ik_tick
        idn[_DI_GOAL + s] = goal
        goals[k, s] = goal
        fdn[_D_Q + s] = q[leg, j]
        fdn[_D_TARGETS + s] = targets[leg, j]
        fdn[_D_IKT + s] = targets[leg, j] if all_in else feet_m[leg, j]
        fdn[_D_GFEET + s] = feet_d[leg, j]
    # --- diagnostics of this step
    n_stance_valid = 0
    for leg in range(6):
        if not gswing[leg] and fv[k, leg]:
            n_stance_valid += 1
        bdn[_DB_REACH + leg] = reach[leg]
        bdn[_DB_CONTACT + leg] = forces[k, leg, 2] > thr
        bdn[_DB_DLEGS + leg] = bsn[_B_DLEGS + leg]
        bdn[_DB_GSWING + leg] = gswing[leg]
        bdn[_DB_LSWING + leg] = bsn[_B_LSWING + leg]
        bdn[_DB_FV + leg] = fv[k, leg]
        fdn[_D_FZ + leg] = forces[k, leg, 2]
    if not all_in:  # feet_m was reused for the clamped targets: the measured feet again
        _forward_kinematics(q6, legs, kin, feet_m)
    for s in range(18):
        fdn[_D_FEET + s] = feet_m[s // 3, s % 3]
    bdn[_DB_DEGR] = n_stance_valid < 3
    bdn[_DB_VUPD] = vmc_updated
    bdn[_DB_ACTIVE] = bsn[_B_GFLAGS + 1]
    fdn[_D_TIME] = t
    fdn[_D_HEIGHT] = h
    fdn[_D_ROLL] = roll
    fdn[_D_PITCH] = pitch
    fdn[_D_PHASE] = phase
    for j in range(3):
        fdn[_D_SETP + j] = fsn[_F_SETP + j]
        fdn[_D_VOUT + j] = fsn[_F_VMC_OUT + j]
        fdn[_D_VERR + j] = fsn[_F_VMC_ERR + j]
    idn[_DI_TICK] = tick
    idn[_DI_NFEET] = n_feet
    idn[_DI_CASE] = isn[_I_CASE]
    isn[_I_TICK] = tick + 1


@numba.njit(cache=True, error_model="numpy")
def _layer_scratch(legs):
    """Scratch arrays of the posture estimate and layer (blocks 2-3) and the middle-leg mask
    of the leg geometry."""
    middle = np.empty(6, dtype=np.bool_)
    for leg in range(6):
        middle[leg] = legs[L_MIDDLE, leg] != 0.0
    return (np.empty((6, 3)), np.empty((6, 3)), np.empty(3), np.empty(3), np.empty((6, 2)),
            np.empty(6, dtype=np.bool_), np.empty(6, dtype=np.bool_), np.empty(6), middle)


@numba.njit(cache=True, error_model="numpy")
def controller_step(rows, cp, gait_kind, gp, nominal, offsets, tripod_a, coef, legs, servos,
                    kin, ticks, quat, forces, cmds, res, has_res, fres, has_fres, fv, fs, bs, ist,
                    fd, bd, idg, goals):
    """One servo-loop tick of the robots ``rows`` (R,) int64 (distinct indices into the N
    state rows); see the module docstring for the blocks.

    cp: control parameters (C_*); gait_kind, gp, nominal (6, 3), offsets (6,), tripod_a (6,)
    bool: the gait's (:mod:`hexapod_gym.core.gait`); coef (6, 3): the VMC's
    (:mod:`hexapod_gym.core.vmc`); legs, servos, kin: :func:`leg_geometry`.
    Inputs, row k for robot rows[k], checked by the caller (finite, shapes): ticks (R, 18)
    float [ticks], quat (R, 4) (w, x, y, z), forces (R, 6, 3) [N], cmds (R, 3) [vx, vy, yaw
    rate], res (R, 6) foot z residuals [m] where has_res (R,) bool, fres (R, 6) force setpoint
    residuals [N] (added before the Table 7.3 limits) where has_fres (R,) bool, fv (R, 6) bool
    valid force readings. State fs, bs, ist and the diagnostics fd, bd, idg (N, ...) in place;
    writes the goal ticks goals (R, 18) int64."""
    feet_d = np.empty((6, 3))
    gswing = np.empty(6, dtype=np.bool_)
    targets = np.empty((6, 3))
    q = np.empty((6, 3))
    reach = np.empty(6, dtype=np.bool_)
    q6, feet_m, y3, w3, xy, stance, legs_tmp, f_tmp, middle = _layer_scratch(legs)
    for k in range(rows.shape[0]):
        _step_one(k, rows[k], cp, gait_kind, gp, nominal, offsets, tripod_a, coef, legs,
                  servos, kin, ticks, quat, forces, cmds, res, has_res, fres, has_fres, fv, fs,
                  bs, ist, fd, bd, idg, goals, feet_d, gswing, q6, feet_m, targets, q, reach,
                  y3, w3, xy, stance, legs_tmp, f_tmp, middle)


@numba.njit(cache=True, error_model="numpy")
def posture_layer_step(rows, cp, coef, legs, servos, kin, ticks, quat, forces, gswing, fv, t,
                       fs, bs, ist, ran):
    """The posture layer alone (blocks 2 and 3: the estimate, then the VMC and the force
    distribution if due) of the robots ``rows`` at controller time t (R,) [s], with the gait's
    swing legs gswing (R, 6) bool and valid readings fv (R, 6) bool of their last tick (the
    real robot's 20 Hz posture node keeps its rate while hexapod_ros' main loop is blocked,
    §6.1.4.2). Readings as :func:`controller_step`'s; writes ran (R,) bool (True where the
    layer was due and ran; nothing moves where it was not)."""
    q6, feet_m, y3, w3, xy, stance, legs_tmp, f_tmp, middle = _layer_scratch(legs)
    walking = cp[C_WALKING] != 0.0
    for k in range(rows.shape[0]):
        n = rows[k]
        fsn, bsn, isn = fs[n], bs[n], ist[n]
        ran[k] = False
        if not (cp[C_COMPENSATED] != 0.0 and t[k] >= fsn[_F_NEXT_VMC] - 1e-9):
            continue
        h, roll, pitch, _ = _estimate(k, cp, legs, servos, kin, ticks, quat, forces, fsn, bsn,
                                      q6, feet_m)
        ran[k] = _posture_layer(t[k], cp, coef, walking, h, roll, pitch, feet_m, gswing[k],
                                fv[k], middle, fsn, bsn, isn, y3, w3, xy, stance, legs_tmp,
                                f_tmp)


@numba.njit(cache=True, error_model="numpy")
def inputs_ok(ticks, forces, quat, lo_tick, hi_tick):
    """True when every robot's readings pass the controller's checks: ticks (R, 18) finite
    within lo_tick..hi_tick (0..1023), forces (R, 6, 3) finite, quaternions (R, 4) finite
    with a 2-norm of at least 1e-9 (the fast path; the caller reports a failure with numpy's
    checks)."""
    for k in range(ticks.shape[0]):
        for s in range(ticks.shape[1]):
            t = ticks[k, s]
            if not (t >= lo_tick and t <= hi_tick):  # NaN fails too
                return False
        for leg in range(forces.shape[1]):
            for j in range(forces.shape[2]):
                if not math.isfinite(forces[k, leg, j]):
                    return False
        sq = 0.0
        for j in range(quat.shape[1]):
            if not math.isfinite(quat[k, j]):
                return False
            sq += quat[k, j] * quat[k, j]
        if not math.sqrt(sq) >= 1e-9:
            return False
    return True
