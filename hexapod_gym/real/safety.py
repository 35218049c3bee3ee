"""Safety on hardware: goal clamping and slew limit, tilt cut-off, lost-communication watchdog,
and the stand-up / sit-down poses.

Numbers come from :class:`~hexapod_gym.real.config.SafetySection` (the YAML ``safety``
section). The rollout (:mod:`hexapod_gym.rollout.run`) raises the :class:`SafetyStop`
subclasses below and switches the torque off whatever ends the run.
"""

from __future__ import annotations

import numpy as np

from hexapod_gym.real.config import SafetySection
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import inverse_kinematics
from hexapod_gym.robot.servo_map import radians_to_ticks


class SafetyStop(RuntimeError):
    """The run was stopped for a safety reason; the message says which."""


class PreflightFailed(SafetyStop):
    """A check before torque on failed (a servo missing, wrong settings, low voltage...)."""


class TiltCutoff(SafetyStop):
    """|roll| or |pitch| exceeded ``safety.max_tilt_deg``."""


class LostCommunication(SafetyStop):
    """Too many consecutive ticks with an invalid reading, or a device went away."""


class GoalGuard:
    """Clamp goals to the joint limits and limit their slew.

    limits: ``safety.joint_limits_deg`` as ticks; slew: ``safety.slew_ticks_per_s`` x period.
    The slew is measured from the last goal sent (the present position before the first).
    """

    def __init__(self, safety: SafetySection, control_period_s: float) -> None:
        self.lo, self.hi = safety.tick_limits()
        self.max_step = max(1.0, safety.slew_ticks_per_s * control_period_s)
        self._last: np.ndarray | None = None

    @property
    def last(self) -> np.ndarray | None:
        """The last goal sent (18,) [ticks], or the reset position; None before either."""
        return None if self._last is None else self._last.copy()

    def reset(self, present_ticks: np.ndarray | None = None) -> None:
        self._last = None if present_ticks is None else np.asarray(present_ticks, float).copy()

    def __call__(self, goal_ticks: np.ndarray) -> tuple[np.ndarray, int]:
        """(safe goal (18,) int64, number of servos clamped or slew-limited)."""
        want = np.asarray(goal_ticks, float)
        clamped = np.clip(want, self.lo, self.hi)
        if self._last is not None:
            clamped = np.clip(clamped, self._last - self.max_step, self._last + self.max_step)
        out = np.clip(np.rint(clamped), geometry.MIN_TICK, geometry.MAX_TICK).astype(np.int64)
        self._last = out.astype(float)
        return out, int(np.count_nonzero(out != np.rint(want)))


class Watchdog:
    """Counts consecutive ticks with an invalid reading; raises LostCommunication at the limit."""

    def __init__(self, max_invalid_ticks: int) -> None:
        self.max_invalid_ticks = int(max_invalid_ticks)
        self.consecutive = 0

    def update(self, all_valid: bool, detail: str = "") -> None:
        self.consecutive = 0 if all_valid else self.consecutive + 1
        if self.consecutive >= self.max_invalid_ticks:
            raise LostCommunication(
                f"lost communication: {self.consecutive} consecutive ticks with invalid readings"
                + (f" ({detail})" if detail else "")
            )


def check_tilt(roll_rad: float, pitch_rad: float, max_tilt_deg: float) -> None:
    """Raise TiltCutoff if |roll| or |pitch| exceeds ``max_tilt_deg``."""
    r, p = np.degrees(roll_rad), np.degrees(pitch_rad)
    if abs(r) > max_tilt_deg or abs(p) > max_tilt_deg:
        raise TiltCutoff(f"tilt cut-off: roll {r:.1f} deg, pitch {p:.1f} deg (limit {max_tilt_deg:g})")


def pose_ticks(body_height_gait_m: float) -> np.ndarray:
    """(18,) goal ticks of the gait's nominal feet at a gait body height [m] (IK, clamped)."""
    ik = inverse_kinematics(geometry.initial_foot_positions_body(body_height_gait_m))
    return radians_to_ticks(ik.joint_angles_rad).goal_ticks


def ramp(start: np.ndarray, end: np.ndarray, n_ticks: int) -> list[np.ndarray]:
    """``n_ticks`` goals moving linearly (joint space) from ``start`` to ``end`` (inclusive)."""
    a, b = np.asarray(start, float), np.asarray(end, float)
    n = max(1, int(n_ticks))
    return [np.rint(a + (b - a) * (k + 1) / n).astype(np.int64) for k in range(n)]
