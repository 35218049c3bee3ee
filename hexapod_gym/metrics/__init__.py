"""Posture metrics of SPEC §5 (numpy, no PyBullet): what the scenarios, the environment and the
benchmark report for a run.

:class:`PostureTrace` accumulates one sample per control period (time, roll, pitch, height, their
setpoints, feet in contact, body position, body-ground contact) and :meth:`PostureTrace.summary`
turns it into the SPEC §5 numbers. :func:`step_response` gives rise time and steady-state error of
one step of a step test (§6.3.1: rise time 10-90 %).

Angles are stored in radians and reported in degrees (keys end in ``_deg``); lengths are reported
in metres or millimetres as the key says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hexapod_gym.control.posture import roll_pitch_from_quaternion

__all__ = ["PostureTrace", "RunningPostureSummary", "StepResponse", "roll_pitch_from_quaternion",
           "step_response"]

#: A fall: |roll| or |pitch| beyond 30 deg (SPEC §5) or the body touching the ground.
FALL_TILT_RAD = np.deg2rad(30.0)
#: "Time within +-2 deg" band of SPEC §5 [rad].
WITHIN_BAND_RAD = np.deg2rad(2.0)


@dataclass
class PostureTrace:
    """Per-control-period samples of a run."""

    t_s: list[float] = field(default_factory=list)
    roll_rad: list[float] = field(default_factory=list)
    pitch_rad: list[float] = field(default_factory=list)
    height_m: list[float] = field(default_factory=list)
    roll_setpoint_rad: list[float] = field(default_factory=list)
    pitch_setpoint_rad: list[float] = field(default_factory=list)
    height_setpoint_m: list[float] = field(default_factory=list)
    feet_in_contact: list[int] = field(default_factory=list)
    x_m: list[float] = field(default_factory=list)
    y_m: list[float] = field(default_factory=list)
    body_on_ground: list[bool] = field(default_factory=list)

    def append(
        self,
        t_s: float,
        roll_rad: float,
        pitch_rad: float,
        height_m: float,
        setpoints: tuple[float, float, float] = (np.nan, 0.0, 0.0),
        feet_in_contact: int = 6,
        xy_m: tuple[float, float] = (0.0, 0.0),
        body_on_ground: bool = False,
    ) -> None:
        """Add one sample; ``setpoints`` = (height [m], roll [rad], pitch [rad])."""
        self.t_s.append(float(t_s))
        self.roll_rad.append(float(roll_rad))
        self.pitch_rad.append(float(pitch_rad))
        self.height_m.append(float(height_m))
        self.height_setpoint_m.append(float(setpoints[0]))
        self.roll_setpoint_rad.append(float(setpoints[1]))
        self.pitch_setpoint_rad.append(float(setpoints[2]))
        self.feet_in_contact.append(int(feet_in_contact))
        self.x_m.append(float(xy_m[0]))
        self.y_m.append(float(xy_m[1]))
        self.body_on_ground.append(bool(body_on_ground))

    def __len__(self) -> int:
        return len(self.t_s)

    def arrays(self) -> dict[str, np.ndarray]:
        """The samples as numpy arrays, one per field."""
        return {k: np.asarray(v) for k, v in self.__dict__.items()}

    def fell(self) -> bool:
        """True if any sample is a fall (|roll| or |pitch| > 30 deg, or the body on the ground)."""
        if not self.t_s:
            return False
        a = self.arrays()
        tilt = np.maximum(np.abs(a["roll_rad"]), np.abs(a["pitch_rad"]))
        return bool(np.any(tilt > FALL_TILT_RAD) or np.any(a["body_on_ground"]))

    def summary(self, start_s: float = -np.inf) -> dict[str, float]:
        """SPEC §5 metrics over the samples with ``t >= start_s``.

        Keys: max/rms roll and pitch [deg], fraction of time within +-2 deg (both axes),
        height error RMS/max [mm] (against the height setpoint, where one is given), minimum and
        mean feet in contact, fall (0/1), distance walked along x and in the plane [m], duration [s].
        """
        a = self.arrays()
        if len(self) == 0:
            raise ValueError("empty trace: no samples to summarise")
        keep = a["t_s"] >= start_s
        if not np.any(keep):
            raise ValueError(f"no samples at or after t = {start_s} s")
        a = {k: v[keep] for k, v in a.items()}
        roll = a["roll_rad"] - a["roll_setpoint_rad"]
        pitch = a["pitch_rad"] - a["pitch_setpoint_rad"]
        within = (np.abs(roll) <= WITHIN_BAND_RAD) & (np.abs(pitch) <= WITHIN_BAND_RAD)
        has_h = np.isfinite(a["height_setpoint_m"])
        dh = (a["height_m"] - a["height_setpoint_m"])[has_h]
        sub = PostureTrace(**{k: list(v) for k, v in a.items()})
        return {
            "max_abs_roll_deg": float(np.degrees(np.abs(roll).max())),
            "max_abs_pitch_deg": float(np.degrees(np.abs(pitch).max())),
            "rms_roll_deg": float(np.degrees(np.sqrt(np.mean(roll**2)))),
            "rms_pitch_deg": float(np.degrees(np.sqrt(np.mean(pitch**2)))),
            "fraction_within_2deg": float(within.mean()),
            "rms_height_error_mm": float(1e3 * np.sqrt(np.mean(dh**2))) if dh.size else float("nan"),
            "max_abs_height_error_mm": float(1e3 * np.abs(dh).max()) if dh.size else float("nan"),
            "min_feet_in_contact": float(a["feet_in_contact"].min()),
            "mean_feet_in_contact": float(a["feet_in_contact"].mean()),
            "fell": float(sub.fell()),
            "distance_x_m": float(a["x_m"][-1] - a["x_m"][0]),
            "path_length_m": float(np.sum(np.hypot(np.diff(a["x_m"]), np.diff(a["y_m"])))),
            "duration_s": float(a["t_s"][-1] - a["t_s"][0]),
        }


@dataclass(frozen=True)
class StepResponse:
    """Rise time (10-90 %) [s] (nan if the response never got there), overshoot as a fraction of
    the step, steady-state error (mean over the last ``settle_window_s`` of the hold) in the
    signal's unit, and the final value."""

    rise_time_s: float
    overshoot: float
    steady_state_error: float
    final_value: float


def step_response(
    t_s: np.ndarray,
    y: np.ndarray,
    t_step_s: float,
    t_end_s: float,
    y_before: float,
    y_target: float,
    settle_window_s: float = 1.0,
) -> StepResponse:
    """Characterise one setpoint step from ``y_before`` to ``y_target`` applied at ``t_step_s``
    and held until ``t_end_s`` (§6.3.1: 10-90 % rise time, steady-state error)."""
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape:
        raise ValueError(f"t_s and y must have the same shape, got {t.shape} and {y.shape}")
    step = y_target - y_before
    if step == 0:
        raise ValueError("a step test needs y_target != y_before")
    hold = (t >= t_step_s) & (t < t_end_s)
    if not np.any(hold):
        raise ValueError(f"no samples between {t_step_s} and {t_end_s} s")
    th, yh = t[hold], (y[hold] - y_before) / step  # normalised 0 -> 1
    rise = float("nan")
    above10 = np.flatnonzero(yh >= 0.1)
    above90 = np.flatnonzero(yh >= 0.9)
    if above10.size and above90.size:
        rise = float(th[above90[0]] - th[above10[0]])
    tail = th >= t_end_s - settle_window_s
    final = float(np.mean(y[hold][tail])) if np.any(tail) else float(y[hold][-1])
    return StepResponse(
        rise_time_s=rise,
        overshoot=float(max(0.0, yh.max() - 1.0)),
        steady_state_error=float(final - y_target),
        final_value=final,
    )


class RunningPostureSummary:
    """The SPEC §5 metrics of :meth:`PostureTrace.summary`, accumulated sample by sample in O(1)
    per sample (the env reports them every step). Errors are given relative to the setpoints;
    the numbers equal the summary's to rounding (tested)."""

    def __init__(self) -> None:
        self.n = 0
        self.sum_r2 = self.sum_p2 = 0.0
        self.max_r = self.max_p = 0.0
        self.n_within = 0
        self.n_h = 0
        self.sum_h2 = 0.0
        self.max_h = 0.0
        self.min_feet = math.inf
        self.sum_feet = 0
        self.fell = False
        self.x0 = self.y0 = self.t0 = 0.0
        self.x = self.y = self.t = 0.0
        self.path = 0.0

    def add(self, t, e_roll, e_pitch, e_height, feet, x, y, fell) -> None:
        if self.n == 0:
            self.x0, self.y0, self.t0 = x, y, t
        else:
            self.path += math.hypot(x - self.x, y - self.y)
        self.n += 1
        ar, ap = abs(e_roll), abs(e_pitch)
        self.sum_r2 += e_roll * e_roll
        self.sum_p2 += e_pitch * e_pitch
        self.max_r = max(self.max_r, ar)
        self.max_p = max(self.max_p, ap)
        self.n_within += ar <= WITHIN_BAND_RAD and ap <= WITHIN_BAND_RAD
        if math.isfinite(e_height):
            self.n_h += 1
            self.sum_h2 += e_height * e_height
            self.max_h = max(self.max_h, abs(e_height))
        self.min_feet = min(self.min_feet, feet)
        self.sum_feet += feet
        self.fell = self.fell or bool(fell)
        self.x, self.y, self.t = x, y, t

    def metrics(self) -> dict[str, float]:
        n, deg = self.n, 180.0 / math.pi
        return {
            "max_abs_roll_deg": self.max_r * deg,
            "max_abs_pitch_deg": self.max_p * deg,
            "rms_roll_deg": math.sqrt(self.sum_r2 / n) * deg,
            "rms_pitch_deg": math.sqrt(self.sum_p2 / n) * deg,
            "fraction_within_2deg": self.n_within / n,
            "rms_height_error_mm": 1e3 * math.sqrt(self.sum_h2 / self.n_h) if self.n_h
            else math.nan,
            "max_abs_height_error_mm": 1e3 * self.max_h if self.n_h else math.nan,
            "min_feet_in_contact": float(self.min_feet),
            "mean_feet_in_contact": self.sum_feet / n,
            "fell": float(self.fell),
            "distance_x_m": self.x - self.x0,
            "path_length_m": self.path,
            "duration_s": self.t - self.t0,
        }
