"""The gait engine of Figure 7.4 as numba kernels: one robot's step over explicit state rows.

The same arithmetic, operation for operation, as :class:`hexapod_gym.control.gait.TripodGait`
(hexapod_ros gait.cpp mapped into {B}) and :class:`~hexapod_gym.control.gait.PhaseGait` (the
§8.3.1 phase gaits); see that module for the formulas and their sources. The step's constants
that depend only on the parameters and the fixed control period (``alpha``, the iterations
per step, the ramp and phase increments) are computed by the caller with the Python
expressions of the classes, so they are the same floats.

State of one robot (a row of the controller's packed state, :mod:`hexapod_gym.core.controller`):
``smooth`` (3,) smoothed amplitudes [m, m, rad], ``phase`` (the tripod's k in [0, N) or the
phase gaits' psi in [0, 1)), ``gain`` (the phase gaits' lift gain), ``xy`` (6, 2) and ``yaw``
(6,) offsets, ``lift`` (6,) [m], ``group`` (6,) bool (phase gaits: the legs in swing),
``flags`` [swing_a, active, stopping] (bool) and the cycle counter.
"""

from __future__ import annotations

import math

import numba
import numpy as np

#: indices into the gait parameter vector (built by :func:`gait_param_vector`)
G_ALPHA, G_ITER, G_VD, G_CYCLE, G_THR_M, G_THR_RAD, G_LIFT, G_STANCE_Z = range(8)
G_RAMP, G_DPSI, G_DUTY, G_STRIDE, G_MAX_AMP = range(8, 13)
N_GAIT_PARAMS = 13
#: gait kinds
TRIPOD, PHASE = 0, 1


def gait_param_vector(*, alpha: float, iterations: float, velocity_division_s: float,
                      cycle_length: float, travel_threshold_m: float,
                      travel_threshold_rad: float, leg_lift_m: float, stance_z_m: float,
                      ramp: float = 0.0, dpsi: float = 0.0, duty: float = 0.0,
                      stride_scale: float = 0.0, max_amplitude_m: float = 0.0) -> np.ndarray:
    """The gait kernel's parameters as one float vector (indices G_*)."""
    v = np.zeros(N_GAIT_PARAMS)
    v[G_ALPHA], v[G_ITER], v[G_VD], v[G_CYCLE] = alpha, iterations, velocity_division_s, \
        cycle_length
    v[G_THR_M], v[G_THR_RAD], v[G_LIFT], v[G_STANCE_Z] = travel_threshold_m, \
        travel_threshold_rad, leg_lift_m, stance_z_m
    v[G_RAMP], v[G_DPSI], v[G_DUTY], v[G_STRIDE], v[G_MAX_AMP] = ramp, dpsi, duty, \
        stride_scale, max_amplitude_m
    return v


@numba.njit(cache=True, error_model="numpy")
def _update_command(gp, cmd, smooth, flags):
    """hexapod_ros' command smoothing (gait.cpp; ``_NominalFeet._update_command``):
    smooth = alpha * (cmd * VELOCITY_DIVISION * N / pi) + (1 - alpha) * smooth, then start
    travelling / begin stopping on the travel thresholds. flags: [swing_a, active, stopping]."""
    alpha = gp[G_ALPHA]
    for j in range(3):
        base = cmd[j] * gp[G_VD] * gp[G_CYCLE] / math.pi
        smooth[j] = alpha * base + (1.0 - alpha) * smooth[j]
    travelling = (abs(smooth[0]) > gp[G_THR_M] or abs(smooth[1]) > gp[G_THR_M]
                  or abs(smooth[2]) > gp[G_THR_RAD])
    if travelling:
        flags[1] = True
        flags[2] = False
    elif flags[1]:
        flags[2] = True


@numba.njit(cache=True, error_model="numpy")
def _np_mod1(x):
    """numpy's float ``np.mod(x, 1.0)`` (npy_divmod: fmod, then shifted into [0, 1))."""
    m = np.fmod(x, 1.0)
    if m != 0.0:
        if m < 0.0:
            m += 1.0
    else:
        m = 0.0
    return m


@numba.njit(cache=True, error_model="numpy")
def gait_step(kind, gp, nominal, offsets, tripod_a, cmd, smooth, phase, gain, xy, yaw, lift,
              group, flags, cycles, feet_out, swing_out):
    """One gait step of one robot under ``cmd`` (3,) [vx, vy, yaw rate] in {B}.

    kind: TRIPOD or PHASE; gp: parameter vector (G_*); nominal (6, 3) standing feet [m];
    offsets (6,) phase gaits' swing start phases; tripod_a (6,) bool TRIPOD_A mask.
    State in place: smooth (3,), phase/gain (1,) views, xy (6, 2), yaw (6,), lift (6,),
    group (6,) bool, flags (3,) bool [swing_a, active, stopping], cycles (1,) int64.
    Writes feet_out (6, 3) x_d, y_d, z_d [m] and swing_out (6,) bool (leg phase from z,
    §7.2.3.1). Returns the output phase (tripod k / N, phase gaits psi)."""
    _update_command(gp, cmd, smooth, flags)
    if kind == TRIPOD:
        n = gp[G_CYCLE]
        if flags[1]:
            phase[0] += gp[G_ITER]
            if phase[0] >= n:
                flags[0] = not flags[0]
                cycles[0] += 1
                if flags[2]:
                    flags[1] = False
                    flags[2] = False
                    phase[0] = 0.0
                else:
                    phase[0] = np.fmod(phase[0], n)
            if flags[1]:
                # gait.cpp cyclePeriod in {B}: swing -smooth cos (behind -> front), stance +
                ang = math.pi * phase[0] / n
                c, h = math.cos(ang), math.sin(ang)
                for leg in range(6):
                    sw = tripod_a[leg] if flags[0] else not tripod_a[leg]
                    sgn = -1.0 if sw else 1.0
                    xy[leg, 0] = sgn * smooth[0] * c
                    xy[leg, 1] = sgn * smooth[1] * c
                    yaw[leg] = sgn * smooth[2] * c
                    lift[leg] = gp[G_LIFT] * h if sw else 0.0
            else:
                for leg in range(6):
                    lift[leg] = 0.0  # all feet down; xy offsets (< 1 mm) are held
        out_phase = phase[0] / n
    else:
        if flags[1]:
            ramp = gp[G_RAMP]
            if flags[2]:
                g = gain[0] - ramp
                gain[0] = g if g > 0.0 else 0.0  # noqa: FURB136 - Python max(0.0, g)
            else:
                g = gain[0] + ramp
                gain[0] = g if g < 1.0 else 1.0  # noqa: FURB136 - Python min(1.0, g)
            phase[0] += gp[G_DPSI]
            if phase[0] >= 1.0:
                phase[0] = np.fmod(phase[0], 1.0)
                cycles[0] += 1
            if flags[2] and gain[0] <= 0.0:
                flags[1] = False
                flags[2] = False
                phase[0] = 0.0
                for leg in range(6):
                    lift[leg] = 0.0
                    group[leg] = False
            else:
                duty = gp[G_DUTY]
                swing_frac = 1.0 - duty
                lim = gp[G_MAX_AMP]
                a0 = min(max(smooth[0] * gp[G_STRIDE], -lim), lim)
                a1 = min(max(smooth[1] * gp[G_STRIDE], -lim), lim)
                a2 = smooth[2] * gp[G_STRIDE]
                for leg in range(6):
                    u = _np_mod1(phase[0] - offsets[leg])
                    sw = u < swing_frac
                    s = u / swing_frac if sw else (u - swing_frac) / duty
                    shape = -math.cos(math.pi * s) if sw else 1.0 - 2.0 * s
                    xy[leg, 0] = shape * a0
                    xy[leg, 1] = shape * a1
                    yaw[leg] = shape * a2
                    lift[leg] = gain[0] * gp[G_LIFT] * math.sin(math.pi * s) if sw else 0.0
                    group[leg] = sw
        out_phase = phase[0]
    for leg in range(6):
        x = nominal[leg, 0] + xy[leg, 0]
        y = nominal[leg, 1] + xy[leg, 1]
        cy, sy = math.cos(yaw[leg]), math.sin(yaw[leg])
        feet_out[leg, 0] = cy * x - sy * y
        feet_out[leg, 1] = sy * x + cy * y
        z = nominal[leg, 2] + lift[leg]
        feet_out[leg, 2] = z
        swing_out[leg] = not (z < gp[G_STANCE_Z])
    return out_phase
