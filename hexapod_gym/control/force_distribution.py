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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from hexapod_gym.control.params import DistributionParams
from hexapod_gym.robot import geometry

DistributionCase = Literal["standing", "tripod", "all_six", "reuse_previous"]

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


@dataclass(frozen=True)
class DistributionResult:
    """Force distribution output.

    setpoints_n: (6,) foot z force setpoints after the limits [N].
    unlimited_n: (6,) before the limits [N].
    legs: (6,) bool, the set of legs the forces were distributed over.
    stance: (6,) bool, stance legs inferred from the gait (what the leg controllers get).
    case: "standing" (Chapter 6), "tripod" (n = 3), "all_six" (3 < n <= 6) or
        "reuse_previous" (n < 3).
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
    ) -> DistributionResult:
        """Six setpoints from vmc = [F_VMC, M_phi, M_theta], feet (6, 2) [m], stance (6,) bool."""
        stance = np.asarray(stance, dtype=bool).copy()
        if stance.shape != (geometry.N_LEGS,):
            raise ValueError(f"stance must have shape (6,), got {stance.shape}")
        all_legs = np.ones(geometry.N_LEGS, dtype=bool)
        case: DistributionCase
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
        return DistributionResult(
            setpoints_n=limit_setpoints(f, self.params),
            unlimited_n=f,
            legs=legs,
            stance=stance,
            case=case,
        )
