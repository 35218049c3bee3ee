"""Plant features from an identification record (numpy only, no PyBullet).

* :func:`static_points` - the mean readings at the end of every hold;
* :func:`fit_compliance_slope` - the AX-12A compliance law from the holds: position error
  ``goal - present`` [ticks] against the torque that the measured 3-axis foot forces impose on
  each servo (tau = J(q)^T R f, R the sensor frame in {B} from the kinematics). Beyond the
  margin the duty ramps from punch to the torque limit over ``slope`` ticks
  (:mod:`hexapod_gym.robot.ax12`), so the error grows by ``slope / (tau_stall * ramp_duty)``
  ticks per N m and the regression slope gives the compliance slope;
* :func:`fit_tripod_stiffness` - the foot force change per metre of see-saw (the plant gain k
  of the standing force loop);
* :func:`fit_first_order_step` / :func:`fit_step_responses` - dead time and time constant of the
  sensor force after each offset change (first order plus dead time, least squares);
* :func:`force_loop_spectral_radius` / :func:`max_stable_gain` - the standing force loop's
  proportional path on that plant, as the discrete recursion
  ``x[k+1] = a x[k] - (1 - a) g x[k-d]`` (a = exp(-T / tau), d = dead time / T, g = K_P k):
  stable when every root of ``z^(d+1) - a z^d + (1 - a) g`` lies inside the unit circle.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from hexapod_gym.identification.protocol import IdentificationRecord, tripod_signs
from hexapod_gym.robot import geometry
from hexapod_gym.robot.ax12 import AX12AParams
from hexapod_gym.robot.kinematics import forward_kinematics
from hexapod_gym.robot.servo_map import ticks_to_radians
from hexapod_gym.robot.urdf import sensor_tilt_rad

#: Servos holding less torque than this are left out of the compliance fit [N m] (the coxae:
#: their error sits within the margin and the gear friction, 0.03 N m).
MIN_FIT_TORQUE_NM = 0.08
#: Effective compliance slopes of the AX-12A: the register's 7 steps act as 2, 4, ..., 128
#: (ROBOTIS AX-12A e-manual, compliance slope table).
SLOPE_STEPS_TICKS = (2, 4, 8, 16, 32, 64, 128)
#: A hold counts for the stiffness only if every foot carries at least this [N] (twice the
#: dissertation's 0.5 N contact threshold, §7.2.1).
MIN_LOADED_N = 1.0


def leg_jacobians(joint_angles_rad: np.ndarray, eps_rad: float = 1e-6) -> np.ndarray:
    """(6, 3, 3) foot-position Jacobians d p_foot / d q [m/rad] in {B} (finite differences)."""
    q = np.asarray(joint_angles_rad, dtype=float).reshape(geometry.N_LEGS, 3)
    p0 = forward_kinematics(q)
    jac = np.zeros((geometry.N_LEGS, 3, 3))
    for j in range(3):
        dq = q.copy()
        dq[:, j] += eps_rad
        jac[:, :, j] = (forward_kinematics(dq) - p0) / eps_rad
    return jac


def sensor_rotations_body(joint_angles_rad: np.ndarray) -> np.ndarray:
    """(6, 3, 3) rotation of each foot's force-sensor frame into {B}.

    The URDF's chain (:mod:`hexapod_gym.robot.urdf`): the coxa turns about {B}'s z (axis
    ``SIDE_SIGN``) from the mount yaw, femur and tibia about the leg's y, and the sensor sits
    tilted by ``sensor_tilt_rad`` about the same y: R = Rz(yaw + side q_c) Ry(q_f + q_t + beta).
    """
    q = np.asarray(joint_angles_rad, dtype=float).reshape(geometry.N_LEGS, 3)
    yaw = np.asarray(geometry.MOUNT_YAW_RAD) + np.asarray(geometry.SIDE_SIGN) * q[:, 0]
    pitch = q[:, 1] + q[:, 2] + sensor_tilt_rad()
    cy, sy, cp, sp = np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch)
    rot = np.zeros((geometry.N_LEGS, 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 0, 2] = cy * cp, -sy, cy * sp
    rot[:, 1, 0], rot[:, 1, 1], rot[:, 1, 2] = sy * cp, cy, sy * sp
    rot[:, 2, 0], rot[:, 2, 1], rot[:, 2, 2] = -sp, 0.0, cp
    return rot


def servo_torques_nm(present_ticks: np.ndarray, foot_forces_n: np.ndarray) -> np.ndarray:
    """(18,) torque [N m] each servo holds against the foot forces, in its own tick direction.

    ``foot_forces_n`` (6, 3) in the sensor frames is rotated into {B}
    (:func:`sensor_rotations_body`); the joints feel tau_ext = J^T f and the motor holds
    -tau_ext; ticks run ``servo_side_sign()`` times the joint angle, so does the torque. The
    links' own weight is left out (the compliance fit's per-servo intercepts take it).
    """
    q = ticks_to_radians(np.asarray(present_ticks, dtype=float))
    f = np.einsum("lij,lj->li", sensor_rotations_body(q), np.asarray(foot_forces_n, dtype=float))
    tau_ext = np.einsum("lij,li->lj", leg_jacobians(q), f).reshape(-1)
    return -geometry.servo_side_sign() * tau_ext


@dataclass(frozen=True)
class StaticPoint:
    """One hold's end: offset [m], mean present ticks (18,), goal ticks (18,), mean sensor
    forces (6, 3) [N]; ``force_z_n`` (6,) their z (sensor axis) components."""

    offset_m: float
    present_ticks: np.ndarray
    goal_ticks: np.ndarray
    forces_n: np.ndarray

    @property
    def force_z_n(self) -> np.ndarray:
        return self.forces_n[:, 2]


def static_points(rec: IdentificationRecord) -> list[StaticPoint]:
    """The mean readings over the last ``static_window_s`` of every hold."""
    rec.finish()
    p = rec.protocol
    out = []
    for i, d in enumerate(p.offsets_m):
        t1 = p.lead_s + (i + 1) * p.hold_s
        sel = (rec.t_s >= t1 - p.static_window_s) & (rec.t_s < t1 - 1e-9)
        if not np.any(sel):
            raise ValueError(f"the record has no samples at the end of hold {i} (t < {t1:g} s)")
        out.append(StaticPoint(float(d), rec.present_ticks[sel].mean(axis=0),
                               rec.goal_ticks[sel][-1], rec.foot_forces_n[sel].mean(axis=0)))
    return out


@dataclass(frozen=True)
class ComplianceFit:
    """The compliance law fitted to the holds.

    compliance_slope_ticks: the compliance slope the fit implies [ticks]; snapped_compliance_slope_ticks: the nearest
    register step (2..128, :data:`SLOPE_STEPS_TICKS`); ticks_per_nm: the regression slope;
    n_servos, n_points: servos and samples used; rms_ticks: residual [ticks].
    """

    compliance_slope_ticks: float
    snapped_compliance_slope_ticks: float
    ticks_per_nm: float
    n_servos: int
    n_points: int
    rms_ticks: float


def fit_compliance_slope(points: list[StaticPoint], params: AX12AParams | None = None,
                         min_torque_nm: float = MIN_FIT_TORQUE_NM) -> ComplianceFit:
    """Fit ``goal - present = a_j + b tau_j`` over the holds, one intercept per servo.

    The intercepts take what does not change between holds: the margin and punch, the weight of
    the links below the joint and the gear friction's side; the common slope ``b`` [ticks / N m]
    is the compliance. A servo enters with the holds in which it holds at least
    ``min_torque_nm`` with the sign of its error (beyond the margin), if there are 3 or more.

    params: the registers and supply voltage the servos ran with (punch, torque limit, stall
    torque); the default is the factory AX-12A at 11.1 V.
    """
    params = params or AX12AParams()
    tau = np.array([servo_torques_nm(pt.present_ticks, pt.forces_n) for pt in points])  # (H, 18)
    err = np.array([pt.goal_ticks - pt.present_ticks for pt in points])
    d_tau, d_err = [], []
    for j in range(geometry.N_SERVOS):
        t, e = tau[:, j], err[:, j]
        use = (np.abs(t) >= min_torque_nm) & (np.abs(e) > params.compliance_margin_ticks)
        use &= np.sign(e) == np.sign(t)
        if np.count_nonzero(use) < 3:
            continue
        d_tau.append(t[use] - t[use].mean())
        d_err.append(e[use] - e[use].mean())
    if len(d_tau) < 2:
        raise ValueError(
            f"too few loaded servos ({len(d_tau)}) to fit the compliance law: are the feet on "
            "the ground and the force sensors reading?")
    dt, de = np.concatenate(d_tau), np.concatenate(d_err)
    if np.ptp(dt) < 0.05:
        raise ValueError("too little torque change between the holds to fit the compliance law "
                         f"({np.ptp(dt):.3f} N m): use larger see-saw offsets")
    per_nm = float(dt @ de / (dt @ dt))
    slope = per_nm * params.stall_torque_nm * params.ramp_duty
    snapped = min(SLOPE_STEPS_TICKS, key=lambda s_: abs(math.log(max(slope, 1e-6) / s_)))
    return ComplianceFit(float(slope), float(snapped), per_nm, len(d_tau), int(dt.size),
                         float(np.sqrt(np.mean((de - per_nm * dt) ** 2))))


def fit_tripod_stiffness(points: list[StaticPoint], min_load_n: float = MIN_LOADED_N) -> float:
    """Tripod-mode stiffness k [N/m]: mean over the legs of d(foot force)/d(offset pushing it
    down), over the holds in which every foot carries at least ``min_load_n`` (a foot that
    leaves the ground stops the force from changing)."""
    loaded = [pt for pt in points if np.all(pt.force_z_n >= min_load_n)]
    if len({round(pt.offset_m, 9) for pt in loaded}) < 2:
        raise ValueError(
            f"fewer than 2 distinct offsets with every foot above {min_load_n} N: the see-saw "
            "unloads a tripod; use smaller offsets (hexapod-gym identify --offsets-mm)")
    d = np.array([pt.offset_m for pt in loaded])
    f = np.array([pt.force_z_n for pt in loaded])  # (n, 6)
    push = d[:, None] * tripod_signs()[None, :]  # how far each foot was pushed down [m]
    ks = [np.polyfit(push[:, i], f[:, i], 1)[0] for i in range(geometry.N_LEGS)]
    return float(np.mean(ks))


@dataclass(frozen=True)
class StepFit:
    """First order plus dead time: y = y0 + gain (1 - exp(-(t - t0 - dead_time) / tau)).

    dead_time_s, tau_s [s]; gain, y0 in the signal's unit; rms: residual.
    """

    dead_time_s: float
    tau_s: float
    gain: float
    y0: float
    rms: float


def fit_first_order_step(t_s: np.ndarray, y: np.ndarray, t_step_s: float, period_s: float,
                         max_dead_steps: int = 10, tau_range_s: tuple[float, float] | None = None
                         ) -> StepFit:
    """Least-squares first order plus dead time fit of a step response sampled every period.

    ``t_s``, ``y``: samples around the step (some before it give y0); the step is written at
    ``t_step_s`` (a sample at that tick was read before the write). The dead time is searched
    on whole periods 0..max_dead_steps, tau on a log grid; y0 and the gain by linear least
    squares for each pair.
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape or t.ndim != 1 or t.size < 5:
        raise ValueError("t_s and y must be 1-D of the same length >= 5")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("t_s and y must be finite")
    lo, hi = tau_range_s or (period_s / 4.0, 1.0)
    taus = np.geomspace(lo, hi, 160)
    best = None
    for d in range(max_dead_steps + 1):
        dt = t - t_step_s - d * period_s
        on = dt > 1e-12
        for tau in taus:
            h = np.where(on, -np.expm1(-np.where(on, dt, 0.0) / tau), 0.0)
            a_mat = np.c_[np.ones_like(h), h]
            coef, *_ = np.linalg.lstsq(a_mat, y, rcond=None)
            sse = float(np.sum((a_mat @ coef - y) ** 2))
            if best is None or sse < best[0]:
                best = (sse, d * period_s, float(tau), float(coef[1]), float(coef[0]))
    assert best is not None
    sse, dead, tau, gain, y0 = best
    return StepFit(dead, tau, gain, y0, math.sqrt(sse / t.size))


def fit_step_responses(rec: IdentificationRecord, pre_s: float = 0.1) -> list[StepFit]:
    """One :func:`fit_first_order_step` per change of offset, on the tripod-differential force
    ``mean(sign * f_z)`` (tripod A +, B -)."""
    rec.finish()
    p = rec.protocol
    diff = (rec.foot_forces_n[:, :, 2] * tripod_signs()).mean(axis=1)
    levels = (0.0,) + tuple(p.offsets_m)
    fits = []
    for i in range(len(p.offsets_m)):
        if abs(levels[i + 1] - levels[i]) < 1e-9:
            continue
        t0 = p.lead_s + i * p.hold_s
        sel = (rec.t_s >= t0 - pre_s) & (rec.t_s < t0 + p.hold_s - 1e-9)
        fits.append(fit_first_order_step(rec.t_s[sel], diff[sel], t0, rec.control_period_s))
    if not fits:
        raise ValueError("the protocol has no change of offset to fit a step response to")
    return fits


def force_loop_spectral_radius(loop_gain: float, tau_s: float, dead_time_s: float,
                               period_s: float) -> float:
    """Largest root magnitude of the force loop's proportional path (module docstring)."""
    if not (tau_s > 0 and period_s > 0 and dead_time_s >= 0 and loop_gain >= 0):
        raise ValueError("tau_s and period_s must be > 0, dead_time_s and loop_gain >= 0")
    a = math.exp(-period_s / tau_s)
    d = round(dead_time_s / period_s)
    coeffs = np.zeros(d + 2)  # z^(d+1) - a z^d + (1 - a) g; with d = 0 the last two add up
    coeffs[0] = 1.0
    coeffs[1] -= a
    coeffs[-1] += (1.0 - a) * loop_gain
    return float(np.max(np.abs(np.roots(coeffs))))


def max_stable_gain(tau_s: float, dead_time_s: float, period_s: float) -> float:
    """Largest loop gain K_P k for which :func:`force_loop_spectral_radius` stays below 1."""
    lo, hi = 0.0, 1.0
    while force_loop_spectral_radius(hi, tau_s, dead_time_s, period_s) < 1.0 and hi < 1e6:
        lo, hi = hi, 2.0 * hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if force_loop_spectral_radius(mid, tau_s, dead_time_s, period_s) < 1.0:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class PlantFeatures:
    """What the experiment says about the plant.

    compliance: the compliance-law fit; tripod_stiffness_n_per_m: k; dead_time_s, tau_s: median
    step-response dead time and time constant of the sensor force [s] (servo, structure and DAQ
    filter together); period_s: the control period they were measured at [s]; steps: every
    step's fit;
    sag_ticks: (18,) mean ``goal - present`` at d = 0 (the servos' static error under the
    standing load, in their tick direction).
    """

    compliance: ComplianceFit
    tripod_stiffness_n_per_m: float
    dead_time_s: float
    tau_s: float
    period_s: float
    steps: tuple[StepFit, ...]
    sag_ticks: np.ndarray

    def mean_abs_sag_ticks(self, joint: int) -> float:
        """Mean |sag| over the six legs of servo ``joint`` (0 coxa, 1 femur, 2 tibia) [ticks]."""
        return float(np.mean(np.abs(self.sag_ticks[joint::3])))

    def as_dict(self) -> dict:
        d = asdict(self)
        d["steps"] = [asdict(s) for s in self.steps]
        d["sag_ticks"] = [float(v) for v in self.sag_ticks]
        return d


def extract_features(rec: IdentificationRecord, params: AX12AParams | None = None) -> PlantFeatures:
    """All features of :mod:`hexapod_gym.identification.fit` from one record (``params``: the
    servos' registers and supply, for the compliance fit)."""
    pts = static_points(rec)
    steps = fit_step_responses(rec)
    level = [pt for pt in pts if abs(pt.offset_m) < 1e-12]
    return PlantFeatures(
        compliance=fit_compliance_slope(pts, params),
        tripod_stiffness_n_per_m=fit_tripod_stiffness(pts),
        dead_time_s=float(np.median([s.dead_time_s for s in steps])),
        tau_s=float(np.median([s.tau_s for s in steps])),
        period_s=rec.control_period_s,
        steps=tuple(steps),
        sag_ticks=np.mean([pt.goal_ticks - pt.present_ticks for pt in level], axis=0),
    )
