"""Setpoint schedules of the escalating step tests (§6.2.1, §6.2.2), numpy only.

§6.2.1 (height): "the height setpoint was limited to 4.5 cm above and below the nominal value
of 12.3 cm, i.e. the maximum and minimum values used for the height setpoint were 16.8 cm and
7.8 cm [...]. Successive step magnitudes were incremented by 1 cm at a time, changing step
direction each time." Step magnitudes 1, 2, 3, ... cm that alternate in direction and end at
exactly +-4.5 cm need a first step of 0.5 cm, so the setpoint offsets are

    +0.5, -0.5, +1.5, -1.5, +2.5, -2.5, +3.5, -3.5, +4.5, -4.5 cm, then back to 0

(step magnitudes 0.5, 1, 2, ..., 9 cm, then 4.5 cm home). The dissertation gives no table of the
sequence, only these words (its Figure 6.7 is not in the text); this is our reading.

§6.2.1 (roll, pitch): "magnitudes were increased in increments of 0.03 rad, starting at the
nominal values of 0 rad", to +-0.15 rad: offsets +0.03, -0.03, +0.06, -0.06, ..., +0.15, -0.15
rad, then back to 0 (step magnitudes 0.03, 0.06, 0.09, ... - also incremented by 0.03 each).

§6.2.2 (height on rocks): the same pattern with the step size limited to 0.03 m, i.e. offsets to
+-1.5 cm (steps 0.5, 1, 2, 3 cm).

The hold time of each setpoint is not given in the text either; it is a parameter (default 5 s,
about 5x the reported 0.9 s height rise time, enough to read a steady state over the last 1 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from hexapod_gym.metrics.steps import AXES

Axis = Literal["height", "roll", "pitch"]

#: Nominal standing height setpoint h_d [m] (Table 6.3).
NOMINAL_HEIGHT_M = 0.123
#: §6.2.1: height setpoints within +-4.5 cm of nominal, step magnitudes +1 cm each time.
HEIGHT_MAX_OFFSET_M = 0.045
HEIGHT_FIRST_OFFSET_M = 0.005
HEIGHT_INCREMENT_M = 0.01
#: §6.2.2: on the rocks the step size was limited to 0.03 m (offsets to +-1.5 cm).
ROCKS_HEIGHT_MAX_OFFSET_M = 0.015
#: §6.2.1: roll/pitch setpoints 0.03 rad apart, to +-0.15 rad.
ANGLE_MAX_OFFSET_RAD = 0.15
ANGLE_FIRST_OFFSET_RAD = 0.03
ANGLE_INCREMENT_RAD = 0.03
#: Default hold of each setpoint [s] and standing time before the first step [s] (our choice).
DEFAULT_HOLD_S = 5.0
DEFAULT_LEAD_S = 2.0


@dataclass(frozen=True)
class SetpointStep:
    """One step of a schedule: at ``t_s`` the setpoint goes from ``before`` to ``value``, held
    until ``t_end_s`` (units of the axis: m for height, rad for roll/pitch)."""

    index: int
    t_s: float
    t_end_s: float
    before: float
    value: float

    @property
    def size(self) -> float:
        """Signed step size ``value - before``."""
        return self.value - self.before


@dataclass(frozen=True)
class StepSchedule:
    """A piecewise-constant setpoint schedule on one axis.

    axis: "height" [m], "roll" or "pitch" [rad].
    nominal: the setpoint before the first step (and after the last, when it returns home).
    times_s: (n,) increasing step times [s]; values: (n,) setpoint from each time on.
    duration_s: total length of the test [s] (the last value is held until then).
    """

    axis: Axis
    nominal: float
    times_s: tuple[float, ...]
    values: tuple[float, ...]
    duration_s: float

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ValueError(f"axis must be one of {AXES}, got {self.axis!r}")
        if len(self.times_s) != len(self.values):
            raise ValueError("times_s and values must have the same length")
        t = np.asarray(self.times_s, dtype=float)
        if t.size and (np.any(np.diff(t) <= 0) or t[0] < 0 or t[-1] >= self.duration_s):
            raise ValueError(
                f"step times must increase within [0, duration_s={self.duration_s}), got {t}"
            )

    def value_at(self, t_s: float) -> float:
        """Setpoint in force at time ``t_s`` [s] (a step at t applies from t on)."""
        k = int(np.searchsorted(np.asarray(self.times_s), t_s + 1e-9, side="right"))
        return self.nominal if k == 0 else self.values[k - 1]

    def entries(self, nominal: tuple[float, float, float]) -> list[tuple[float, float, float, float]]:
        """The schedule as setpoint entries (t_s, h_d [m], phi_d, theta_d [rad]) from each time
        on; the unstepped axes hold their ``nominal`` values."""
        i = AXES.index(self.axis)
        out = []
        for t, v in zip(self.times_s, self.values):
            sp = list(nominal)
            sp[i] = v
            out.append((float(t), float(sp[0]), float(sp[1]), float(sp[2])))
        return out

    @classmethod
    def from_entries(
        cls,
        entries: list[tuple[float, float, float, float]],
        nominal: tuple[float, float, float],
        duration_s: float = math.inf,
    ) -> StepSchedule | None:
        """The one-axis schedule behind setpoint entries (t, h, phi, theta), or None when they
        step more than one axis (or none). ``nominal``: the setpoints before the first entry."""
        changed = [a for k, a in enumerate(AXES)
                   if any(e[k + 1] != nominal[k] for e in entries)]
        if len(changed) != 1:
            return None
        k = AXES.index(changed[0])
        if any(e[j + 1] != nominal[j] for e in entries for j in range(3) if j != k):
            return None
        times = tuple(float(e[0]) for e in entries)
        end = duration_s if math.isfinite(duration_s) else (times[-1] + 1.0 if times else 1.0)
        return cls(changed[0], float(nominal[k]), times, tuple(float(e[k + 1]) for e in entries),
                   float(end))

    def steps(self) -> list[SetpointStep]:
        """The steps with their hold intervals."""
        out = []
        before = self.nominal
        ends = list(self.times_s[1:]) + [self.duration_s]
        for i, (t, end, v) in enumerate(zip(self.times_s, ends, self.values)):
            out.append(SetpointStep(i, float(t), float(end), float(before), float(v)))
            before = v
        return out


def alternating_offsets(first: float, increment: float, maximum: float) -> list[float]:
    """Offsets +first, -first, +(first+inc), -(first+inc), ... up to +-maximum (inclusive).

    All three arguments are positive, in the axis unit. Raises ValueError otherwise.
    """
    for name, v in (("first", first), ("increment", increment), ("maximum", maximum)):
        if not (v > 0 and math.isfinite(v)):
            raise ValueError(f"{name} offset must be finite and > 0, got {v}")
    if first > maximum + 1e-12:
        raise ValueError(f"first offset {first} exceeds the maximum {maximum}")
    n = math.floor((maximum - first) / increment + 1e-9) + 1
    out: list[float] = []
    for j in range(n):
        m = first + j * increment
        out += [m, -m]
    return out


def escalating_schedule(
    axis: Axis,
    nominal: float,
    first: float,
    increment: float,
    maximum: float,
    hold_s: float = DEFAULT_HOLD_S,
    lead_s: float = DEFAULT_LEAD_S,
    return_to_nominal: bool = True,
) -> StepSchedule:
    """The §6.2.1 escalating, alternating step test on one axis.

    ``lead_s`` [s] of standing at ``nominal``, then each offset of :func:`alternating_offsets`
    held for ``hold_s`` [s], then (by default) a step back to ``nominal`` held ``hold_s``.
    """
    if not (hold_s > 0 and math.isfinite(hold_s)):
        raise ValueError(f"hold_s must be finite and > 0, got {hold_s}")
    if not (lead_s >= 0 and math.isfinite(lead_s)):
        raise ValueError(f"lead_s must be finite and >= 0, got {lead_s}")
    values = [nominal + o for o in alternating_offsets(first, increment, maximum)]
    if return_to_nominal:
        values.append(nominal)
    times = tuple(lead_s + i * hold_s for i in range(len(values)))
    return StepSchedule(axis, nominal, times, tuple(values), lead_s + len(values) * hold_s)


def height_step_schedule(
    hold_s: float = DEFAULT_HOLD_S,
    lead_s: float = DEFAULT_LEAD_S,
    max_offset_m: float = HEIGHT_MAX_OFFSET_M,
    first_offset_m: float = HEIGHT_FIRST_OFFSET_M,
    increment_m: float = HEIGHT_INCREMENT_M,
    nominal_m: float = NOMINAL_HEIGHT_M,
) -> StepSchedule:
    """§6.2.1 height steps around h_d = 0.123 m: 12.8, 11.8, 13.8, ..., 16.8, 7.8, 12.3 cm."""
    return escalating_schedule(
        "height", nominal_m, first_offset_m, increment_m, max_offset_m, hold_s, lead_s
    )


def angle_step_schedule(
    axis: Literal["roll", "pitch"],
    hold_s: float = DEFAULT_HOLD_S,
    lead_s: float = DEFAULT_LEAD_S,
    max_offset_rad: float = ANGLE_MAX_OFFSET_RAD,
    first_offset_rad: float = ANGLE_FIRST_OFFSET_RAD,
    increment_rad: float = ANGLE_INCREMENT_RAD,
) -> StepSchedule:
    """§6.2.1 roll or pitch steps: 0.03, -0.03, 0.06, ..., 0.15, -0.15, 0 rad."""
    if axis not in ("roll", "pitch"):
        raise ValueError(f"axis must be 'roll' or 'pitch', got {axis!r}")
    return escalating_schedule(
        axis, 0.0, first_offset_rad, increment_rad, max_offset_rad, hold_s, lead_s
    )
