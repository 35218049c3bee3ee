"""Foot force distribution (§6.1.3, §7.2.3): F_VMC, M_phi, M_theta -> six foot z force setpoints.

Equilibrium of the z forces f_i at the feet (eq 6.30-6.32), foot positions p'_i in {B}:

    F_VMC   = sum f_i
    M_phi   = sum  p'_{i,y} f_i
    M_theta = sum -p'_{i,x} f_i          i.e.  F_VMC (3,) = P f,  P = [1; p'_y; -p'_x]

Standing (eq 6.35-6.36), all six legs, our middle legs :data:`MIDDLE_LEGS` (dissertation legs 3
and 4) take no pitch moment:

    f_i = F/6 + (M_phi/6) / p'_{i,y} - (M_theta/4) / p'_{i,x}   (corner legs)
    f_i = F/6 + (M_phi/6) / p'_{i,y}                            (middle legs)

This rule reproduces (F, M_phi, M_theta) exactly when the foot layout is symmetric about the x
and y axes of {B} (the standing layout: sum 1/y = sum y = sum x = sum x/y = 0 and, over the
corners, sum 1/x = sum y/x = 0); for other layouts it is the dissertation's approximation.

Walking (§7.2.3.2), with the stance legs inferred from the gait z commands (§7.2.3.1):

* n = 3: solve P f = F_VMC for the three stance legs (eq 7.2, f = P^-1 F_VMC); swing legs 0;
* n < 3: the previous set of legs used for distribution is used once more (with the current
  F_VMC and foot positions);
* 3 < n <= 6: "the full set of all six legs is used", with the standing rule (eq 6.35) - the
  dissertation uses "the same force distribution rule as the Standing Posture Controller" for
  six stance legs and this fallback names the full set of six, so every leg, including one the
  gait has in swing, gets an eq 6.35 setpoint for that (momentary) sample.

Then the setpoints are limited to [-5, 45] N (Table 7.3). The foot positions are the measured
ones (forward kinematics of the present servo positions, §6.1.3.1: "calculated in {B} by the
kinematic model").

General distribution (``DistributionParams.method = "general"``, opt-in; §8.3.3 recommends "allowing
for any number of legs to be used for force distribution, so that the control system could be
used with any gait" - not part of the dissertation's controller): see
:func:`general_distribution`. It distributes over the actual stance legs (2-6, any gait), with
the Table 7.3 limits inside the solution, and equals eq 6.35 (six legs, standing layout) and
eq 7.2 (three legs) wherever no limit is active.

Foot force validity: ``force_valid`` (6,) bool marks legs whose force reading is not to be
trusted (a sensor fault). Such a leg is left out of the distribution set. With the
dissertation method and every reading valid nothing changes; with any invalid reading the
update uses the general distribution over the valid stance legs (the dissertation's cases
cannot leave a leg out).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from hexapod_gym.control.params import DistributionParams
from hexapod_gym.robot import geometry

DistributionCase = Literal["standing", "tripod", "all_six", "reuse_previous", "general", "none"]

_MIDDLE = np.zeros(geometry.N_LEGS, dtype=bool)
_MIDDLE[list(geometry.MIDDLE_LEGS)] = True
#: Below this |coordinate| [m] a foot is treated as lying on an axis in eq 6.35 (its share of
#: that moment would be unbounded); the share is then zero.
_MIN_LEVER_M = 1e-3


def equilibrium_matrix(foot_xy_m: np.ndarray) -> np.ndarray:
    """P of eq 6.32 for the given feet, shape (3, n): rows 1, p'_y, -p'_x."""
    xy = np.asarray(foot_xy_m, dtype=float)
    return np.vstack([np.ones(len(xy)), xy[:, 1], -xy[:, 0]])


def resultant(force_setpoints_n: np.ndarray, foot_xy_m: np.ndarray) -> np.ndarray:
    """(3,) [sum f, sum f y, -sum f x] of six foot forces (eq 6.30)."""
    return equilibrium_matrix(foot_xy_m) @ np.asarray(force_setpoints_n, dtype=float)


def standing_distribution(vmc: np.ndarray, foot_xy_m: np.ndarray) -> np.ndarray:
    """Eq 6.35-6.36: six setpoints [N] from vmc = [F_VMC, M_phi, M_theta] and feet (6, 2) [m]."""
    f, m_phi, m_theta = np.asarray(vmc, dtype=float)
    xy = np.asarray(foot_xy_m, dtype=float)
    x, y = xy[:, 0], xy[:, 1]
    f_avg = f / 6.0
    m_phi_avg = m_phi / 6.0
    m_theta_avg = m_theta / 4.0
    inv_y = np.where(np.abs(y) > _MIN_LEVER_M, 1.0 / np.where(y == 0, 1.0, y), 0.0)
    inv_x = np.where(np.abs(x) > _MIN_LEVER_M, 1.0 / np.where(x == 0, 1.0, x), 0.0)
    out = f_avg + m_phi_avg * inv_y
    return np.where(_MIDDLE, out, out - m_theta_avg * inv_x)


def tripod_distribution(vmc: np.ndarray, foot_xy_m: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """Eq 7.2: f = P^-1 F_VMC on the three legs of ``legs`` (bool (6,)), zero elsewhere.

    Uses np.linalg.solve; if P is singular (collinear feet) the minimum-norm least-squares
    solution is used instead (as a rank-revealing QR would give).
    """
    sel = np.asarray(legs, dtype=bool)
    if np.count_nonzero(sel) != 3:
        raise ValueError(f"tripod_distribution needs exactly 3 legs, got {sel}")
    p = equilibrium_matrix(np.asarray(foot_xy_m, dtype=float)[sel])
    rhs = np.asarray(vmc, dtype=float)
    try:
        if np.linalg.cond(p) > 1e12:
            raise np.linalg.LinAlgError("singular")
        sol = np.linalg.solve(p, rhs)
    except np.linalg.LinAlgError:
        sol = np.linalg.lstsq(p, rhs, rcond=None)[0]
    out = np.zeros(geometry.N_LEGS)
    out[sel] = sol
    return out


def restricted_rule(vmc: np.ndarray, foot_xy_m: np.ndarray, legs: np.ndarray) -> np.ndarray:
    """Eq 6.35-6.36 restricted to the legs of ``legs`` (bool (6,)); (6,) [N], zero elsewhere.

    With n legs in the set and n_c of them corner legs (not :data:`MIDDLE_LEGS`):
    ``f_i = F/n + (M_phi/n) / y_i - [corner] (M_theta/n_c) / x_i``. For all six legs (n = 6,
    n_c = 4) this is eq 6.35 exactly. It is the *preferred* share of
    :func:`general_distribution`, not an equilibrium: that is restored by the minimum change.
    """
    f, m_phi, m_theta = np.asarray(vmc, dtype=float)
    sel = np.asarray(legs, dtype=bool)
    xy = np.asarray(foot_xy_m, dtype=float)
    x, y = xy[:, 0], xy[:, 1]
    n = max(int(np.count_nonzero(sel)), 1)
    corner = sel & ~_MIDDLE
    n_c = max(int(np.count_nonzero(corner)), 1)
    inv_y = np.where(np.abs(y) > _MIN_LEVER_M, 1.0 / np.where(y == 0, 1.0, y), 0.0)
    inv_x = np.where(np.abs(x) > _MIN_LEVER_M, 1.0 / np.where(x == 0, 1.0, x), 0.0)
    out = f / n + (m_phi / n) * inv_y
    out = np.where(corner, out - (m_theta / n_c) * inv_x, out)
    return np.where(sel, out, 0.0)


def general_distribution(
    vmc: np.ndarray,
    foot_xy_m: np.ndarray,
    legs: np.ndarray,
    params: DistributionParams,
) -> np.ndarray:
    """Foot force setpoints (6,) [N] over any support set ``legs`` (bool (6,)), limits inside.

    Problem (per VMC update, S = the legs of ``legs``, n = |S|, P of eq 6.32 over S, w = [F_VMC,
    M_phi, M_theta], f_rule = :func:`restricted_rule`, limits [lo, hi] of Table 7.3):

        minimise ||f - f_rule||^2   subject to   P f = w,   lo <= f <= hi.

    * Closed form first: if P has rank 3 (n >= 3 feet not collinear), f = f_rule + P^T (P P^T)^-1
      (w - P f_rule). For n = 3 this is P^-1 w, eq 7.2, whatever f_rule is. For six feet in the
      standing layout (symmetric about the axes of {B}) eq 6.35 already satisfies P f = w, so
      the correction is zero and f = eq 6.35. In other layouts (measured feet) the rule is
      corrected by the least change that makes the wrench exact (the dissertation's rule is
      only approximate there). If that f is within [lo, hi] it is the answer (exactly).
    * Otherwise (a limit active, or P rank deficient: n <= 2, collinear feet) a box-constrained
      weighted least-squares is solved by a primal active-set method (at most a few 6x6
      least-squares solves):

        minimise  (q (F - F_VMC))^2 + ((M_phi' - M_phi)/l)^2 + ((M_theta' - M_theta)/l)^2
                  + eps ||f - f_rule||^2      subject to   lo <= f <= hi

      with q = ``force_priority`` (1000 / N), l = ``lever_ref_m`` (0.1 m), eps = 1e-6. What it
      gives up first: the moments. F_z is kept as long as the limits allow (a newton of F_z
      costs as much as 1e4 N m of moment; §7.2.3.2's tripod rule in effect keeps F and lets the
      moments go as well), then the moments in least squares; the eps term only picks among
      equally good answers (it pulls towards the rule, e.g. for two legs or collinear feet),
      and makes the residual of a realisable wrench ~1e-8 of it - effectively exact.

    Legs outside ``legs`` get 0. An empty set gives zeros. numpy only.
    """
    sel = np.asarray(legs, dtype=bool)
    out = np.zeros(geometry.N_LEGS)
    n = int(np.count_nonzero(sel))
    if n == 0:
        return out
    w = np.asarray(vmc, dtype=float)
    xy = np.asarray(foot_xy_m, dtype=float)
    p = equilibrium_matrix(xy[sel])
    f_rule = restricted_rule(w, xy, sel)[sel]
    lo, hi = params.setpoint_min_n, params.setpoint_max_n
    if n >= 3:
        ppt = p @ p.T
        # rank 3: det / (trace / 3)^3 (product over cube of the mean of the eigenvalues) is
        # ~1e-2 for the robot's feet and 0 for collinear ones; cheaper than a condition number
        if np.linalg.det(ppt) > _RANK_TOL * (np.trace(ppt) / 3.0) ** 3:
            f = f_rule + p.T @ np.linalg.solve(ppt, w - p @ f_rule)
            if np.all(f >= lo) and np.all(f <= hi):
                out[sel] = f
                return out
    out[sel] = _box_least_squares(p, w, f_rule, lo, hi, params)
    return out


_EPS_RULE = 1e-6
#: Below this det(P P^T) / (trace / 3)^3 the support is treated as rank deficient.
_RANK_TOL = 1e-9


def _box_least_squares(p: np.ndarray, w: np.ndarray, f_rule: np.ndarray, lo: float, hi: float,
                       params: DistributionParams) -> np.ndarray:
    """The weighted, box-constrained least-squares of :func:`general_distribution`."""
    n = p.shape[1]
    row_w = np.array([params.force_priority, 1.0 / params.lever_ref_m,
                      1.0 / params.lever_ref_m])
    ridge = math.sqrt(_EPS_RULE)
    a = np.vstack([row_w[:, None] * p, ridge * np.eye(n)])
    b = np.concatenate([row_w * w, ridge * f_rule])
    x = np.clip(f_rule, lo, hi)
    at_lo = x <= lo
    at_hi = x >= hi
    tol = 1e-10 * max(1.0, float(np.abs(a.T @ b).max()))
    for _ in range(6 * n + 6):
        free = ~(at_lo | at_hi)
        z = x.copy()
        if free.any():
            rhs = b - a[:, ~free] @ x[~free]
            z[free] = np.linalg.lstsq(a[:, free], rhs, rcond=None)[0]
        if np.all(z[free] >= lo) and np.all(z[free] <= hi):
            x = z
            grad = a.T @ (a @ x - b)
            viol = np.where(at_lo, -grad, np.where(at_hi, grad, 0.0))
            k = int(np.argmax(viol))
            if viol[k] <= tol:
                break
            at_lo[k] = at_hi[k] = False
            continue
        d = z - x
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(d < 0, (lo - x) / d, np.where(d > 0, (hi - x) / d, np.inf))
        step = np.where(free, step, np.inf)
        k = int(np.argmin(step))
        alpha = min(1.0, max(0.0, float(step[k])))
        x = x + alpha * d
        if d[k] < 0:
            x[k], at_lo[k] = lo, True
        else:
            x[k], at_hi[k] = hi, True
    return np.clip(x, lo, hi)


@dataclass(frozen=True)
class DistributionResult:
    """Force distribution output.

    setpoints_n: (6,) foot z force setpoints after the limits [N].
    unlimited_n: (6,) before the limits [N] (method "general": the solution, which already
        respects them).
    legs: (6,) bool, the set of legs the forces were distributed over.
    stance: (6,) bool, stance legs inferred from the gait (what the leg controllers get).
    case: "standing" (Chapter 6), "tripod" (n = 3), "all_six" (3 < n <= 6) or
        "reuse_previous" (n < 3); method "general": "general" (the valid stance legs),
        "reuse_previous" (none of them: the previous set's valid legs) or "none" (no leg).
    """

    setpoints_n: np.ndarray
    unlimited_n: np.ndarray
    legs: np.ndarray
    stance: np.ndarray
    case: DistributionCase


def limit_setpoints(f_n: np.ndarray, params: DistributionParams) -> np.ndarray:
    """Clip force setpoints to [setpoint_min_n, setpoint_max_n] (Table 7.3)."""
    return np.clip(np.asarray(f_n, dtype=float), params.setpoint_min_n, params.setpoint_max_n)


class ForceDistributor:
    """The Foot Force Distribution block of Figure 7.4, with the §7.2.3.2 fallback state.

    mode "standing": eq 6.35 on all six legs always. mode "walking": §7.2.3.2.
    ``params.method == "general"``: :func:`general_distribution` over all six legs (standing)
    or the stance legs (walking), in both cases only those with a valid force reading; with
    no such leg, the previous set's valid legs.
    """

    def __init__(self, params: DistributionParams, mode: Literal["standing", "walking"]) -> None:
        if mode not in ("standing", "walking"):
            raise ValueError(f"mode must be 'standing' or 'walking', got {mode!r}")
        self.params = params
        self.mode = mode
        self.reset()

    def reset(self) -> None:
        """The previous set of legs starts as all six."""
        self._previous_legs = np.ones(geometry.N_LEGS, dtype=bool)

    @property
    def previous_legs(self) -> np.ndarray:
        """(6,) bool, the set of legs used by the last distribution."""
        return self._previous_legs.copy()

    def distribute(
        self,
        vmc: np.ndarray,
        foot_xy_m: np.ndarray,
        stance: np.ndarray,
        force_valid: np.ndarray | None = None,
    ) -> DistributionResult:
        """Six setpoints from vmc = [F_VMC, M_phi, M_theta], feet (6, 2) [m], stance (6,) bool;
        ``force_valid`` (6,) bool (None = all valid) leaves legs with a bad reading out."""
        stance = np.asarray(stance, dtype=bool).copy()
        if stance.shape != (geometry.N_LEGS,):
            raise ValueError(f"stance must have shape (6,), got {stance.shape}")
        all_legs = np.ones(geometry.N_LEGS, dtype=bool)
        case: DistributionCase
        if force_valid is not None:
            force_valid = np.asarray(force_valid, dtype=bool)
            if force_valid.shape != (geometry.N_LEGS,):
                raise ValueError(f"force_valid must have shape (6,), got {force_valid.shape}")
            if force_valid.all():
                force_valid = None
        if self.params.method == "general" or force_valid is not None:
            valid = all_legs if force_valid is None else force_valid
            cand = (all_legs if self.mode == "standing" else stance) & valid
            if cand.any():
                legs, case = cand, "general"
            else:
                legs = self._previous_legs & valid
                case = "reuse_previous" if legs.any() else "none"
            f = general_distribution(vmc, foot_xy_m, legs, self.params)
            if legs.any():
                self._previous_legs = legs.copy()
            return self._result(f, legs, stance, case)
        if self.mode == "standing":
            legs, case = all_legs, "standing"
        else:
            n = int(np.count_nonzero(stance))
            if n == 3:
                legs, case = stance, "tripod"
            elif n > 3:
                legs, case = all_legs, "all_six"
            else:
                legs, case = self._previous_legs.copy(), "reuse_previous"
        if np.all(legs):
            f = standing_distribution(vmc, foot_xy_m)
        else:
            f = tripod_distribution(vmc, foot_xy_m, legs)
        self._previous_legs = legs.copy()
        return self._result(f, legs, stance, case)

    def _result(self, f: np.ndarray, legs: np.ndarray, stance: np.ndarray,
                case: DistributionCase) -> DistributionResult:
        return DistributionResult(setpoints_n=limit_setpoints(f, self.params), unlimited_n=f,
                                  legs=legs, stance=stance, case=case)
