"""Characterisation of the escalating step tests (§6.3.1), numpy only.

For each step of a :class:`~hexapod_gym.episode.schedules.StepSchedule`:

* rise time: 10-90 % of the *actual* transition, from the value just before the step (mean of
  the last ``pre_window_s`` before it) to the steady value reached (mean of the last
  ``settle_window_s`` of the hold) - the usual control-engineering definition, so that a
  steady-state error of the previous step does not count as rise;
* overshoot: beyond the steady value, as a fraction of the transition;
* steady-state error: steady value minus the setpoint (§6.3.1 "steady state error");
* cross-axis disturbance: the largest |deviation| of the two unstepped posture components from
  their setpoints during the hold (§6.3.1: roll/pitch < 0.6 deg in the height test, pitch
  < 0.3 deg when stepping roll, roll < 0.5 deg when stepping pitch).

All of them use :func:`hexapod_gym.metrics.step_response` for the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from hexapod_gym.metrics import step_response

#: The posture axes a step test can step: height [m], roll and pitch [rad].
AXES = ("height", "roll", "pitch")


class SetpointStepLike(Protocol):
    """One step of a step test (:class:`hexapod_gym.episode.schedules.SetpointStep`)."""

    index: int
    t_s: float
    t_end_s: float
    before: float
    value: float

    @property
    def size(self) -> float: ...


class StepTest(Protocol):
    """A one-axis step schedule (:class:`hexapod_gym.episode.schedules.StepSchedule`)."""

    axis: str

    def steps(self) -> Sequence[SetpointStepLike]: ...

#: Mean of the signal over this long before a step gives its start value [s].
PRE_WINDOW_S = 0.2
#: A response must move at least this fraction of the step to have a rise time.
MIN_FOLLOW = 0.5
#: Steady value: mean over the last second of the hold [s] (metrics.step_response default).
SETTLE_WINDOW_S = 1.0


@dataclass(frozen=True)
class StepCharacterisation:
    """One step of a step test, in the axis unit (m for height, rad for roll/pitch).

    rise_time_s: 10-90 % of the actual transition [s] (nan if never reached, or if the response
        moved less than half the step, e.g. uncompensated).
    overshoot: fraction of the transition beyond the steady value (0 = none).
    steady_state_error: steady value - setpoint; estimate_steady_state_error: the same for the
        controller's own estimate.
    cross_axis_max: max |deviation from setpoint| of the other two axes during the hold, by
        axis name.
    """

    index: int
    axis: str
    t_step_s: float
    t_end_s: float
    setpoint_before: float
    setpoint: float
    start_value: float
    final_value: float
    rise_time_s: float
    overshoot: float
    steady_state_error: float
    estimate_steady_state_error: float
    cross_axis_max: dict[str, float]

    def as_dict(self) -> dict:
        return asdict(self)


def _window_mean(t: np.ndarray, y: np.ndarray, t0: float, t1: float) -> float:
    sel = (t >= t0) & (t < t1)
    return float(np.mean(y[sel])) if np.any(sel) else float("nan")


def characterise_steps(
    schedule: StepTest,
    t_s: np.ndarray,
    truth: dict[str, np.ndarray],
    setpoints: dict[str, np.ndarray],
    estimate: dict[str, np.ndarray] | None = None,
    settle_window_s: float = SETTLE_WINDOW_S,
    pre_window_s: float = PRE_WINDOW_S,
) -> list[StepCharacterisation]:
    """Characterise every step of ``schedule`` that the samples cover to its end.

    t_s: (T,) sample times [s]. truth, setpoints, estimate: per axis ("height" [m], "roll",
    "pitch" [rad]) arrays of shape (T,): ground truth, setpoints in force, controller estimate.
    """
    t = np.asarray(t_s, dtype=float)
    ax = schedule.axis
    others = [a for a in AXES if a != ax]
    out = []
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    for st in schedule.steps():
        if t.size == 0 or st.t_end_s > t[-1] + dt + 1e-9:
            break  # a cut run: only the steps it completed
        y = np.asarray(truth[ax], dtype=float)
        start = _window_mean(t, y, st.t_s - pre_window_s, st.t_s)
        final = step_response(
            t, y, st.t_s, st.t_end_s, st.before, st.value, settle_window_s
        ).final_value
        rise, over = float("nan"), float("nan")
        # Rise time and overshoot only for a response that follows the step (moved at least
        # MIN_FOLLOW of it); an uncompensated robot ignores its setpoints.
        if math.isfinite(start) and abs(final - start) >= MIN_FOLLOW * abs(st.size):
            r = step_response(t, y, st.t_s, st.t_end_s, start, final, settle_window_s)
            rise, over = r.rise_time_s, r.overshoot
        est_sse = float("nan")
        if estimate is not None:
            est_sse = step_response(
                t, np.asarray(estimate[ax], dtype=float), st.t_s, st.t_end_s, st.before,
                st.value, settle_window_s,
            ).steady_state_error
        hold = (t >= st.t_s) & (t < st.t_end_s)
        cross = {
            o: float(np.max(np.abs(np.asarray(truth[o])[hold] - np.asarray(setpoints[o])[hold])))
            for o in others
        }
        out.append(StepCharacterisation(
            index=st.index,
            axis=ax,
            t_step_s=st.t_s,
            t_end_s=st.t_end_s,
            setpoint_before=st.before,
            setpoint=st.value,
            start_value=start,
            final_value=final,
            rise_time_s=rise,
            overshoot=over,
            steady_state_error=final - st.value,
            estimate_steady_state_error=est_sse,
            cross_axis_max=cross,
        ))
    return out


def _scale(axis: str) -> tuple[float, str]:
    return (1e3, "mm") if axis == "height" else (math.degrees(1.0), "deg")


def summarise_steps(steps: list[StepCharacterisation]) -> dict[str, float]:
    """Aggregate metrics of a step test (units in the key names).

    rise_time_median_s / _min_s / _max_s over the steps with a rise time; overshoot_max_pct;
    sse_max_abs_<unit> (ground truth) and est_sse_max_abs_<unit>; cross_<axis>_max_<unit>.
    """
    if not steps:
        return {}
    ax = steps[0].axis
    k, unit = _scale(ax)
    rise = np.array([s.rise_time_s for s in steps])
    rise = rise[np.isfinite(rise)]
    over = np.array([s.overshoot for s in steps])
    over = over[np.isfinite(over)]
    nan = float("nan")
    out = {
        "n_steps": float(len(steps)),
        "rise_time_median_s": float(np.median(rise)) if rise.size else nan,
        "rise_time_min_s": float(rise.min()) if rise.size else nan,
        "rise_time_max_s": float(rise.max()) if rise.size else nan,
        "overshoot_max_pct": float(100 * over.max()) if over.size else nan,
        f"sse_max_abs_{unit}": float(k * max(abs(s.steady_state_error) for s in steps)),
        f"sse_mean_abs_{unit}": float(k * np.mean([abs(s.steady_state_error) for s in steps])),
        f"est_sse_max_abs_{unit}": float(
            k * np.nanmax([abs(s.estimate_steady_state_error) for s in steps])
        ) if any(math.isfinite(s.estimate_steady_state_error) for s in steps) else nan,
    }
    for o in steps[0].cross_axis_max:
        ko, uo = _scale(o)
        out[f"cross_{o}_max_{uo}"] = float(ko * max(s.cross_axis_max[o] for s in steps))
    return out
