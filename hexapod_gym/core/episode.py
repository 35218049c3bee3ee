"""The episode layer of ``PhantomXPosture-v0`` over N robots: compiled kernels (issue 28).

Each kernel is a plain loop over the robots ``rows`` (indices into the leading axis of its
(N, ...) operands), written once, with the same floating-point operations in the same order as
the per-robot implementation it batches, so that the results are the same bits:

* :func:`proprioceptive_height` - :meth:`hexapod_gym.episode.observation.ObservationBuilder.
  read_sensors`: the height estimate from the forward kinematics of the present ticks
  (eq 5.19 / 6.1 / 7.1) and the feet in contact;
* :func:`gait_observation` - ``update_gait``: the full-cycle gait phase (sin, cos, active);
* :func:`build_observations` - ``observe``: every slice of the layout, clipped, float32;
* :func:`step_terms` - :class:`~hexapod_gym.episode.tasks.PostureTask`'s ``after_step``:
  velocity along the command, the fall test (SPEC §5: |roll| or |pitch| > 30 deg, or the body
  on the ground), the crossing test, the attitude rates and the energy over the period;
* :func:`reward_terms` - :class:`~hexapod_gym.episode.rewards.RewardFunction`: every term of
  ``REWARD_TERMS`` with its weight and kernel width, summed in that order;
* :func:`running_summary_add` / :func:`running_summary_metrics` -
  :class:`~hexapod_gym.metrics.RunningPostureSummary`.

Bit identity with the Python implementation: ``math.sin``/``cos``/``exp``/``atan2``/``asin``
are libm's in both; Python's ``x ** 2`` calls libm's ``pow`` while LLVM folds a constant
exponent into ``x * x`` (a last-bit difference in ~0.05 % of cases), so the kernels take the
exponent as a run-time operand (``two``); Python's ``math.hypot`` is CPython's own
``vector_norm`` (not libm's ``hypot``), ported here as :func:`cpython_hypot`; numpy's
``np.dot`` of 16 or more elements uses OpenBLAS's blocked fused multiply-add kernel, so
:func:`reward_terms` sums the action squares itself only below 16 entries (the residual
action) and takes the caller's ``np.dot`` otherwise. ``tests/core/test_episode_kernels.py``
checks every kernel against the recorded fixtures and the Python implementation.

Floor 1 of the layering (numpy, numba, math, :mod:`hexapod_gym.robot`).
"""

# The explicit comparisons below keep Python's max/min argument order and NaN behaviour
# (numba's builtin max/min need not): ruff's rewrite to max()/min() would change them.
# ruff: noqa: PLR1730, FURB136

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hexapod_gym.robot import geometry

#: Normalised ticks: a = ticks / HALF_TICK_RANGE - 1 maps 0..1023 onto [-1, 1] (as
#: hexapod_gym.episode.observation.HALF_TICK_RANGE).
HALF_TICK_RANGE = (geometry.MAX_TICK - geometry.MIN_TICK) / 2.0
#: A fall: |roll| or |pitch| beyond 30 deg (SPEC §5; hexapod_gym.metrics.FALL_TILT_RAD).
FALL_TILT_RAD = float(np.deg2rad(30.0))
#: "Time within +-2 deg" band of SPEC §5 [rad] (hexapod_gym.metrics.WITHIN_BAND_RAD).
WITHIN_BAND_RAD = float(np.deg2rad(2.0))

#: 1 / (servo side sign x ticks per radian) per servo, leg-major (the posture estimate's
#: tick -> angle map, as ObservationBuilder computes it).
INV_SIGN_TPR = 1.0 / (geometry.servo_side_sign() * geometry.TICKS_PER_RAD)
#: Femur and tibia servo offsets [rad] (geometry.SERVO_OFFSET_RAD).
OFFSET_FEMUR_RAD = float(geometry.SERVO_OFFSET_RAD[1])
OFFSET_TIBIA_RAD = float(geometry.SERVO_OFFSET_RAD[2])

#: Reward terms in the order the reward sums them (hexapod_gym.episode.rewards.REWARD_TERMS).
TERM_NAMES = ("progress", "posture", "height", "action", "energy", "alive", "fall", "tilt",
              "tilt_rate", "progress_deficit")
#: Columns of the running summary's float state.
SUMMARY_FLOATS = ("sum_r2", "sum_p2", "max_r", "max_p", "sum_h2", "max_h", "min_feet", "x0",
                  "y0", "t0", "x", "y", "t", "path")
#: Columns of the running summary's integer state.
SUMMARY_INTS = ("n", "n_within", "n_h", "sum_feet", "fell")
#: The keys of RunningPostureSummary.metrics(), in its order (the columns of
#: :func:`running_summary_metrics`).
METRIC_KEYS = ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg",
               "fraction_within_2deg", "rms_height_error_mm", "max_abs_height_error_mm",
               "min_feet_in_contact", "mean_feet_in_contact", "fell", "distance_x_m",
               "path_length_m", "duration_s")

_FEMUR = geometry.FEMUR_LENGTH_M
_TIBIA = geometry.TIBIA_LENGTH_M
_Z0 = -geometry.IMU_ABOVE_COXA_PLANE_M
_CENTER = geometry.CENTER_TICK
_NLEGS = geometry.N_LEGS


@njit(cache=True)
def proprioceptive_height(rows, ticks, forces, inv_sign_tpr, off_f, off_t, threshold_n,
                          from_contact, last_height, has_last, height, feet):
    """Height estimate [m] and feet in contact of ``rows`` (read_sensors' loop, eq 5.19 / 7.1).

    ticks (N, 18) present ticks; forces (N, 6, 3) foot forces [N] (z > ``threshold_n`` (N,)
    is a contact); from_contact (N,) bool: average only the contact feet (the last estimate,
    ``last_height`` where ``has_last``, when none is in contact). z of each foot is
    -0.026 - L_f sin(q_f) - L_t cos(q_f + q_t). Writes height (N,), feet (N,) and updates
    last_height / has_last.
    """
    for r in rows:
        z_all = 0.0
        z_contact = 0.0
        n_contact = 0
        for leg in range(_NLEGS):
            j = 3 * leg
            qf = off_f + (ticks[r, j + 1] - _CENTER) * inv_sign_tpr[j + 1]
            qt = off_t + (ticks[r, j + 2] - _CENTER) * inv_sign_tpr[j + 2]
            z = _Z0 - _FEMUR * math.sin(qf) - _TIBIA * math.cos(qf + qt)
            z_all += z
            if forces[r, leg, 2] > threshold_n[r]:
                n_contact += 1
                z_contact += z
        if not from_contact[r]:
            h = -z_all / _NLEGS
        elif n_contact:
            h = -z_contact / n_contact
        elif has_last[r]:
            h = last_height[r]
        else:
            h = -z_all / _NLEGS
        last_height[r] = h
        has_last[r] = True
        height[r] = h
        feet[r] = n_contact


@njit(cache=True)
def gait_observation(rows, phase, active, parity, prev_phase, gait_obs):
    """The gait phase observation (sin, cos of pi (phase + parity), active) of ``rows``:
    the tripod parity flips whenever the half-cycle phase (N,) wraps (update_gait)."""
    for r in rows:
        p = phase[r]
        if p < prev_phase[r]:
            parity[r] ^= 1
        prev_phase[r] = p
        ang = math.pi * (p + parity[r])
        gait_obs[r, 0] = math.sin(ang)
        gait_obs[r, 1] = math.cos(ang)
        gait_obs[r, 2] = 1.0 if active[r] else 0.0


@njit(cache=True)
def _put_clipped(out, r, i, v, low, high):
    # np.minimum(np.maximum(v, low), high): NaN stays NaN, a value equal to a bound is kept.
    lo = low[i]
    hi = high[i]
    if v < lo:
        v = lo
    if v > hi:
        v = hi
    out[r, i] = np.float32(v)


@njit(cache=True)
def build_observations(rows, idx, ticks, quat, rate, forces, command, setpoints, height,
                       gait_obs, swing, residual, diag_on, diag, privileged, priv, low, high,
                       out):
    """The float32 observations (N, D) of ``rows``, every entry clipped to [low, high] (observe).

    idx: start of each slice (present_ticks, imu_quaternion, imu_roll_pitch, imu_angular_rate,
    foot_forces, command, setpoints, height_estimate, gait_phase, gait_swing, vmc_output,
    base_position; -1 where absent). ticks (N, 18); quat (N, 4) wxyz; rate (N, 3); forces
    (N, 6, 3); command (N, 3); setpoints (N, 3) of the next period; height (N,); gait_obs
    (N, 3); swing (N, 6). residual: the layout has the controller slices, filled from diag
    (N, 21: vmc_output 3, force_setpoints 6, delta_z 6, leg_swing 6) where diag_on (N,), zeros
    elsewhere. privileged: the layout has the ground-truth slices, priv (N, 11: base position
    3, linear velocity 3, angular velocity 3, true roll and pitch 2).
    """
    scale = 1.0 / HALF_TICK_RANGE
    for r in rows:
        i = idx[0]
        for j in range(18):
            _put_clipped(out, r, i + j, ticks[r, j] * scale - 1.0, low, high)
        i = idx[1]
        for j in range(4):
            _put_clipped(out, r, i + j, quat[r, j], low, high)
        w = quat[r, 0]
        x = quat[r, 1]
        y = quat[r, 2]
        z = quat[r, 3]
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        # max(-1.0, min(1.0, s)) as Python evaluates it (NaN -> 1.0)
        s = 2.0 * (w * y - z * x)
        s = s if s < 1.0 else 1.0
        s = s if s > -1.0 else -1.0
        pitch = math.asin(s)
        i = idx[2]
        _put_clipped(out, r, i, roll, low, high)
        _put_clipped(out, r, i + 1, pitch, low, high)
        i = idx[3]
        for j in range(3):
            _put_clipped(out, r, i + j, rate[r, j], low, high)
        i = idx[4]
        for leg in range(_NLEGS):
            for k in range(3):
                _put_clipped(out, r, i + 3 * leg + k, forces[r, leg, k], low, high)
        i = idx[5]
        for j in range(3):
            _put_clipped(out, r, i + j, command[r, j], low, high)
        i = idx[6]
        for j in range(3):
            _put_clipped(out, r, i + j, setpoints[r, j], low, high)
        _put_clipped(out, r, idx[7], height[r], low, high)
        i = idx[8]
        for j in range(3):
            _put_clipped(out, r, i + j, gait_obs[r, j], low, high)
        i = idx[9]
        for j in range(6):
            _put_clipped(out, r, i + j, swing[r, j], low, high)
        if residual:
            i = idx[10]
            on = diag_on[r]
            for j in range(21):
                _put_clipped(out, r, i + j, diag[r, j] if on else 0.0, low, high)
        if privileged:
            i = idx[11]
            for j in range(11):
                _put_clipped(out, r, i + j, priv[r, j], low, high)


@njit(cache=True)
def history_push(rows, ticks, quat, rate, forces, action, reading, hist_r, hist_a, empty):
    """Each row's observation history after its new reading (``ObservationBuilder.
    _push_history``): the last reading ``reading`` (N, 29) and the action applied after it,
    ``action`` (N, A), go in front of ``hist_r`` (N, k, 29) / ``hist_a`` (N, k, A), newest
    first; then ``reading`` becomes this one (present ticks normalised, IMU roll and pitch,
    angular rate, foot force z). A row whose history is ``empty`` (N,) (its episode's first
    reading) is filled with it, with zero actions."""
    scale = 1.0 / HALF_TICK_RANGE
    k = hist_r.shape[1]
    m = reading.shape[1]
    n_act = hist_a.shape[2]
    for r in rows:
        if not empty[r]:
            for j in range(k - 1, 0, -1):
                for c in range(m):
                    hist_r[r, j, c] = hist_r[r, j - 1, c]
                for c in range(n_act):
                    hist_a[r, j, c] = hist_a[r, j - 1, c]
            for c in range(m):
                hist_r[r, 0, c] = reading[r, c]
            for c in range(n_act):
                hist_a[r, 0, c] = action[r, c]
        for j in range(18):
            reading[r, j] = ticks[r, j] * scale - 1.0
        w = quat[r, 0]
        x = quat[r, 1]
        y = quat[r, 2]
        z = quat[r, 3]
        reading[r, 18] = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        s = 2.0 * (w * y - z * x)  # max(-1.0, min(1.0, s)) as Python evaluates it
        s = s if s < 1.0 else 1.0
        s = s if s > -1.0 else -1.0
        reading[r, 19] = math.asin(s)
        for j in range(3):
            reading[r, 20 + j] = rate[r, j]
        for leg in range(_NLEGS):
            reading[r, 23 + leg] = forces[r, leg, 2]
        if empty[r]:
            for j in range(k):
                for c in range(m):
                    hist_r[r, j, c] = reading[r, c]
                for c in range(n_act):
                    hist_a[r, j, c] = 0.0
            empty[r] = False


@njit(cache=True)
def history_observations(rows, start, hist_r, hist_a, low, high, out):
    """The history slices of ``rows``' observations from index ``start`` on: ``hist_r`` then
    ``hist_a`` flattened, clipped to [low, high] (``ObservationBuilder.observe``)."""
    k = hist_r.shape[1]
    m = hist_r.shape[2]
    n_act = hist_a.shape[2]
    for r in rows:
        i = start
        for j in range(k):
            for c in range(m):
                _put_clipped(out, r, i, hist_r[r, j, c], low, high)
                i += 1
        for j in range(k):
            for c in range(n_act):
                _put_clipped(out, r, i, hist_a[r, j, c], low, high)
                i += 1


@njit(cache=True)
def step_terms(rows, x, y, yaw, prev_xy, command, speed, dt, roll, pitch, prev_rp,
               body_contacts, energy, last_energy, finish_x, v_along, rates, d_energy, fell,
               crossed):
    """What ``PostureTask.after_step`` derives of the period just run, for ``rows``.

    x, y, yaw (N,): the body's position [m] and yaw [rad]; prev_xy (N, 2) the last period's
    (updated); command (N, 3) vx, vy, yaw rate and speed (N,) = hypot(vx, vy); dt the control
    period [s]; roll, pitch (N,) [rad] and prev_rp (N, 2) the last period's (updated);
    body_contacts (N,); energy (N,) the servos' mechanical energy [J] and last_energy (N,)
    (updated); finish_x (N,) the finish line [m] (NaN: none). Writes v_along (N,) [m/s],
    rates (N, 2) d(roll)/dt, d(pitch)/dt [rad/s], d_energy (N,) [J], fell (N,) (SPEC §5) and
    crossed (N,).
    """
    for r in rows:
        dx = x[r] - prev_xy[r, 0]
        dy = y[r] - prev_xy[r, 1]
        prev_xy[r, 0] = x[r]
        prev_xy[r, 1] = y[r]
        s = speed[r]
        if s > 0.0:
            cy = math.cos(yaw[r])
            sy = math.sin(yaw[r])
            vx = command[r, 0] / s
            vy = command[r, 1] / s
            v_along[r] = (dx * (cy * vx - sy * vy) + dy * (sy * vx + cy * vy)) / dt
        else:
            v_along[r] = (dx * math.cos(yaw[r]) + dy * math.sin(yaw[r])) / dt
        d_energy[r] = energy[r] - last_energy[r]
        last_energy[r] = energy[r]
        rates[r, 0] = (roll[r] - prev_rp[r, 0]) / dt
        rates[r, 1] = (pitch[r] - prev_rp[r, 1]) / dt
        prev_rp[r, 0] = roll[r]
        prev_rp[r, 1] = pitch[r]
        fell[r] = (abs(roll[r]) > FALL_TILT_RAD or abs(pitch[r]) > FALL_TILT_RAD
                   or body_contacts[r] != 0)
        crossed[r] = x[r] >= finish_x[r]


@njit(cache=True)
def reward_terms(rows, errors, v_along, speed, action, action_sq, d_energy, has_energy, dt,
                 fell, rates, weights, widths, two, total, terms):
    """The reward and its terms (N, 10; TERM_NAMES' order) of ``rows`` (RewardFunction).

    errors (N, 3): roll, pitch [rad] and height [m] minus the setpoints in force; v_along,
    speed (N,) [m/s]; action (N, A) the clipped action and action_sq (N,) its np.dot with
    itself when A >= 16 (ignored below: summed here); d_energy (N,) [J] where has_energy;
    dt [s]; fell (N,); rates (N, 2) [rad/s]; weights (10,) (0: inactive, its term 0 and not
    summed); widths: posture_sigma_rad, height_sigma_m, tilt_scale_rad,
    tilt_rate_scale_rad_s, progress_target; two: 2.0 (an operand: Python's libm pow).
    """
    n_act = action.shape[1]
    sig_p = widths[0]
    sig_h = widths[1]
    c_tilt = widths[2]
    c_rate = widths[3]
    target = widths[4]
    for r in rows:
        e_r = errors[r, 0]
        e_p = errors[r, 1]
        e_h = errors[r, 2]
        s = speed[r]
        v = v_along[r]
        f = fell[r]
        acc = 0.0
        for t in range(10):
            w = weights[t]
            if w == 0.0:
                terms[r, t] = 0.0
                continue
            if t == 0:  # progress
                if s > 0.0:
                    q = v / s
                    q = q if q > -2.0 else -2.0
                    q = q if q < 2.0 else 2.0
                    val = w * q
                else:
                    val = 0.0
            elif t == 1:  # posture
                val = w * math.exp(-(e_r * e_r + e_p * e_p) / (sig_p * sig_p))
            elif t == 2:  # height
                val = w * math.exp(-((e_h / sig_h) ** two))
            elif t == 3:  # action
                if n_act >= 16:
                    aa = action_sq[r]
                else:
                    aa = 0.0
                    for j in range(n_act):
                        aa += action[r, j] * action[r, j]
                val = -w * aa / n_act
            elif t == 4:  # energy
                val = -w * d_energy[r] / dt if has_energy[r] else 0.0
            elif t == 5:  # alive
                val = 0.0 if f else w
            elif t == 6:  # fall
                val = -w if f else 0.0
            elif t == 7:  # tilt
                val = -w * (e_r * e_r + e_p * e_p) / (c_tilt * c_tilt)
            elif t == 8:  # tilt_rate
                r_r = rates[r, 0]
                r_p = rates[r, 1]
                val = -w * (r_r * r_r + r_p * r_p) / (c_rate * c_rate)
            else:  # progress_deficit
                if s > 0.0:
                    d = target - v / s
                    val = -w * (d if d > 0.0 else 0.0)
                else:
                    val = 0.0
            terms[r, t] = val
            acc += val
        total[r] = acc


@njit(cache=True)
def cpython_hypot(a, b):
    """``math.hypot(a, b)`` as CPython 3.11 computes it (mathmodule.c ``vector_norm``: scaled,
    compensated sum of squares with a differential correction), which is not libm's."""
    x0 = abs(a)
    x1 = abs(b)
    if math.isinf(x0) or math.isinf(x1):
        return math.inf
    if math.isnan(x0) or math.isnan(x1):
        return math.nan
    mx = x0 if x0 > x1 else x1
    if mx == 0.0:
        return mx
    t27 = 134217729.0  # 2**27 + 1: Veltkamp's split
    _, max_e = math.frexp(mx)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    frac3 = 0.0
    if max_e >= -1023:
        scale = math.ldexp(1.0, -max_e)
        for k in range(2):
            x = (x0 if k == 0 else x1) * scale
            t = x * t27
            hi = t - (t - x)
            lo = x - hi
            x = hi * hi
            old = csum
            csum += x
            frac1 += (old - csum) + x
            x = 2.0 * hi * lo
            old = csum
            csum += x
            frac2 += (old - csum) + x
            frac3 += lo * lo
        h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
        x = h
        t = x * t27
        hi = t - (t - x)
        lo = x - hi
        x = -hi * hi
        old = csum
        csum += x
        frac1 += (old - csum) + x
        x = -2.0 * hi * lo
        old = csum
        csum += x
        frac2 += (old - csum) + x
        x = -lo * lo
        old = csum
        csum += x
        frac3 += (old - csum) + x
        x = csum - 1.0 + (frac1 + frac2 + frac3)
        return (h + x / (2.0 * h)) / scale
    for k in range(2):
        x = (x0 if k == 0 else x1) / mx
        x = x * x
        old = csum
        csum += x
        frac1 += (old - csum) + x
    return mx * math.sqrt(csum - 1.0 + frac1)


@njit(cache=True)
def running_summary_add(rows, t, e_roll, e_pitch, e_height, feet, x, y, fell, sf, si):
    """One sample of RunningPostureSummary.add for each of ``rows``: t (N,) [s]; e_roll,
    e_pitch (N,) [rad] and e_height (N,) [m] against the setpoints; feet (N,); x, y (N,) [m];
    fell (N,). sf (N, 14) and si (N, 5) the state (columns SUMMARY_FLOATS, SUMMARY_INTS)."""
    for r in rows:
        if si[r, 0] == 0:
            sf[r, 7] = x[r]
            sf[r, 8] = y[r]
            sf[r, 9] = t[r]
        else:
            sf[r, 13] += cpython_hypot(x[r] - sf[r, 10], y[r] - sf[r, 11])
        si[r, 0] += 1
        er = e_roll[r]
        ep = e_pitch[r]
        ar = abs(er)
        ap = abs(ep)
        sf[r, 0] += er * er
        sf[r, 1] += ep * ep
        if ar > sf[r, 2]:
            sf[r, 2] = ar
        if ap > sf[r, 3]:
            sf[r, 3] = ap
        if ar <= WITHIN_BAND_RAD and ap <= WITHIN_BAND_RAD:
            si[r, 1] += 1
        eh = e_height[r]
        if math.isfinite(eh):
            si[r, 2] += 1
            sf[r, 4] += eh * eh
            if abs(eh) > sf[r, 5]:
                sf[r, 5] = abs(eh)
        if feet[r] < sf[r, 6]:
            sf[r, 6] = feet[r]
        si[r, 3] += feet[r]
        if fell[r]:
            si[r, 4] = 1
        sf[r, 10] = x[r]
        sf[r, 11] = y[r]
        sf[r, 12] = t[r]


@njit(cache=True)
def running_summary_metrics(rows, sf, si, out):
    """RunningPostureSummary.metrics() of ``rows`` into out (N, 13), columns METRIC_KEYS."""
    deg = 180.0 / math.pi
    for r in rows:
        n = si[r, 0]
        n_h = si[r, 2]
        out[r, 0] = sf[r, 2] * deg
        out[r, 1] = sf[r, 3] * deg
        out[r, 2] = math.sqrt(sf[r, 0] / n) * deg
        out[r, 3] = math.sqrt(sf[r, 1] / n) * deg
        out[r, 4] = si[r, 1] / n
        out[r, 5] = 1e3 * math.sqrt(sf[r, 4] / n_h) if n_h else math.nan
        out[r, 6] = 1e3 * sf[r, 5] if n_h else math.nan
        out[r, 7] = sf[r, 6]
        out[r, 8] = si[r, 3] / n
        out[r, 9] = float(si[r, 4])
        out[r, 10] = sf[r, 10] - sf[r, 7]
        out[r, 11] = sf[r, 13]
        out[r, 12] = sf[r, 12] - sf[r, 9]


@njit(cache=True)
def setpoint_errors(rows, roll, pitch, height, setpoints, errors):
    """errors (N, 3) of ``rows``: roll - phi_d, pitch - theta_d [rad], height - h_d [m], with
    setpoints (N, 3) = (h_d, phi_d, theta_d) in force over the period."""
    for r in rows:
        errors[r, 0] = roll[r] - setpoints[r, 1]
        errors[r, 1] = pitch[r] - setpoints[r, 2]
        errors[r, 2] = height[r] - setpoints[r, 0]


@njit(cache=True)
def trace_record(rows, keep, buf, length, t, roll, pitch, height, setpoints, feet, x, y,
                 body_contacts):
    """One PostureTrace sample of each of ``rows`` whose ``keep`` (N,) is set, at row
    ``length[r]`` of buf (N, capacity, 11: t, roll, pitch, height, h_d, phi_d, theta_d, feet,
    x, y, body on the ground); the caller keeps the capacity."""
    for r in rows:
        if not keep[r]:
            continue
        b = buf[r, length[r]]
        b[0] = t[r]
        b[1] = roll[r]
        b[2] = pitch[r]
        b[3] = height[r]
        b[4] = setpoints[r, 0]
        b[5] = setpoints[r, 1]
        b[6] = setpoints[r, 2]
        b[7] = feet[r]
        b[8] = x[r]
        b[9] = y[r]
        b[10] = 1.0 if body_contacts[r] != 0 else 0.0
        length[r] += 1
