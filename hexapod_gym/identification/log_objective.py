"""A robot's rollout logs as the plant search's objective (issue 29, deliverable 4).

The see-saw records (:mod:`hexapod_gym.identification.record_objective`) come from a dedicated
experiment; a rollout log (``hexapod-gym rollout --log run.mcap``, :mod:`hexapod_gym.rollout.log`)
comes from the robot doing its job: standing or walking under the posture controller. Every
tick of it holds what the robot itself reads and sends - the goal ticks written, the present
ticks read back, the IMU's roll and pitch - so the same figures can be read off a log of the
real robot, of the emulated one and of a simulated replica of the run.

:func:`log_features` reads :data:`FEATURES` off one log's control phase (the first
:data:`SETTLE_S` left out: the gait's start and, on the robot, the stand-up's tail);
:func:`log_targets` turns one or more logs of the same run into
:class:`~hexapod_gym.identification.figures.Figure` targets, and :meth:`LogTargets.simulate`
replays the run - same policy, parameter set, command, gait, force source, control period and
duration, from the log's ``/hexapod/meta`` - on a candidate plant in the simulator, logs it the
same way and reads the same features off that log, so the measured and the simulated figures go
through one piece of code. ``hexapod-gym identify-plant --log run.mcap`` searches the plants
whose replica gives the robot's features, with the same study, report and consistent set as the
searches against the dissertation's figures and the see-saw records.

The replica runs the controller the logged robot ran: a log of the robot's stack (the real or
the emulated robot) ran the tables' gains (``load_rollout_policy(..., sim_config=None)``), and
so does its replica - not the simulator's force-loop calibration, which stands in for a plant
difference the search is here to find; a log of a simulated rollout (``--backend sim|mujoco``)
ran the gains calibrated on its simulator's configuration, and its replica calibrates them on
the candidate plant's (the run's ``gains``: "tables" or "calibrated").

What the features tell (the recovery test, ``tests/identification/test_log_objective.py``, and
the figures in docs/reports/identify_plant/README.md): the goals' delay (the lag at which the
coxa servos' present positions best match their goals: command latency plus the servos' lag,
to one control period), the following errors (the compliance law under the walking load:
slope, margin, punch, torque limit and backlash together), what a pure delay leaves of the
femur's and tibia's motion (:func:`delayed_goal_residual_ticks`: the delay alone sees the sum
of a dead time and a compliant servo's lag - latency 1 with compliance slope 75 walks within a
period of latency 2 with slope 64 - and this residual tells them apart) and the walk's tilt
(its RMS and peak about the run's mean, which removes the IMU's mounting offset). A standing
log has no moving goals: its delay, residual and walk figures are undefined and left out of
its targets.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym.identification.figures import Figure
from hexapod_gym.identification.record_objective import Feature

__all__ = ["FEATURES", "RUN_KEYS", "SETTLE_S", "LogTargets", "log_features", "log_targets",
           "read_run", "simulate_run"]

#: Seconds of the control phase left out before the features are read: the gait's first
#: half-cycles and the robot's stand-up transient (the tripod's cycle is about 1 s).
SETTLE_S = 1.0
#: Largest goal-to-present delay searched [control periods] (150 ms at 100 Hz: several times
#: the AX-12A's 17-50 ms command latency, shared/reference platform.md, plus its setpoint lag).
MAX_DELAY_PERIODS = 15
#: Goals that move less than this (standard deviation over the window, ticks) carry no delay.
MOVING_GOAL_TICKS = 2.0
#: The log's ``/hexapod/meta`` entries that define the run a replica repeats (with ``gains``,
#: from the log's backend: module docstring).
RUN_KEYS = ("policy", "params", "command", "gait", "force_source", "seconds", "control_period_s")
#: The tick phases of the control loop (a tick with some foot forces invalid runs masked, one
#: with a servo or IMU reading invalid holds the last goal: both are the run's ticks).
CONTROL_PHASES = ("control", "control_masked", "hold")
#: Events after which the run no longer is the one its meta describes (the gait stood).
GAIT_STOPS = ("degraded_stand", "rate_degraded")
#: The backends that run the robot's stack, and so the tables' gains.
ROBOT_STACK = ("emulated", "real")


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if x.size else math.nan


def _tilt(axis: str, stat: str):
    """The walk's ``axis`` ("roll" / "pitch") tilt about its mean: ``stat`` "rms" or "peak"."""

    def read(w: dict[str, np.ndarray]) -> float:
        if not w["walking"]:
            return math.nan
        x = w[f"{axis}_deg"]
        x = x[np.isfinite(x)]
        if x.size == 0:
            return math.nan
        dev = x - x.mean()
        return float(np.sqrt(np.mean(dev**2)) if stat == "rms" else np.max(np.abs(dev)))
    return read


def _following(joint: int):
    def read(w: dict[str, np.ndarray]) -> float:
        err = np.abs(w["goal"][:, joint::3] - w["present"][:, joint::3])
        return _mean(err)
    return read


def goal_delay_periods(goal: np.ndarray, present: np.ndarray,
                       max_lag: int = MAX_DELAY_PERIODS) -> float:
    """The lag L [control periods] that minimises the mean squared difference between the
    present positions at tick t and the goals sent at tick t - L, over the servos whose goals
    move (each servo's own mean removed: the sag is the following errors' figure). NaN when no
    goal moves by :data:`MOVING_GOAL_TICKS`. Integer lags: the tick is the log's resolution."""
    goal = np.asarray(goal, float)
    present = np.asarray(present, float)
    moving = np.std(goal, axis=0) >= MOVING_GOAL_TICKS
    n = goal.shape[0]
    if not np.any(moving) or n <= 2 * max_lag:
        return math.nan
    g, p = goal[:, moving], present[:, moving]
    cost = []
    for lag in range(max_lag + 1):
        gl = g[max_lag - lag: n - lag]
        pl = p[max_lag:]
        d = (pl - pl.mean(axis=0)) - (gl - gl.mean(axis=0))
        cost.append(float(np.mean(d**2)))
    return float(np.argmin(cost))


def _delay(w: dict[str, np.ndarray]) -> float:
    return goal_delay_periods(w["goal"][:, 0::3], w["present"][:, 0::3]) * w["period_s"]


def delayed_goal_residual_ticks(goal: np.ndarray, present: np.ndarray,
                                max_lag: int = MAX_DELAY_PERIODS) -> float:
    """RMS of what a pure delay and gain leave of the present positions [ticks]: present(t)
    against ``a`` goal(t - L), ``L`` the :func:`goal_delay_periods`, ``a`` the least-squares
    gain, each moving servo's mean removed. A dead time (command latency) shifts the goals
    whole and leaves nothing; a compliant servo lags in proportion to its load and speed,
    which no one delay matches - so this separates the two where the delay alone sees only
    their sum. NaN where no goal moves."""
    goal = np.asarray(goal, float)
    present = np.asarray(present, float)
    lag = goal_delay_periods(goal, present, max_lag)
    if math.isnan(lag):
        return math.nan
    moving = np.std(goal, axis=0) >= MOVING_GOAL_TICKS
    n, lag = goal.shape[0], int(lag)
    g = goal[max_lag - lag: n - lag, moving]
    p = present[max_lag:, moving]
    g, p = g - g.mean(axis=0), p - p.mean(axis=0)
    a = float(np.sum(g * p) / np.sum(g * g))
    return float(np.sqrt(np.mean((p - a * g) ** 2)))


def _residual(joint: int):
    def read(w: dict[str, np.ndarray]) -> float:
        if not w["walking"]:  # standing: the force loop's goal motions are a few ticks
            return math.nan
        return delayed_goal_residual_ticks(w["goal"][:, joint::3], w["present"][:, joint::3])
    return read


#: The log's features as figures, each with its tolerance and why.
FEATURES: tuple[Feature, ...] = (
    Feature("log_goal_delay_s", _delay, 0.0, 0.0,
            "one control period: the delay is resolved to the tick", period_steps=1.0),
    Feature("log_coxa_following_error_ticks", _following(0), 0.5, 0.05,
            "half a tick (present positions are whole ticks) or 5 % (over run seeds 0-4 the "
            "nominal walk's spread is 0.1-0.2 %)"),
    Feature("log_femur_following_error_ticks", _following(1), 0.5, 0.05,
            "half a tick (present positions are whole ticks) or 5 % (over run seeds 0-4 the "
            "nominal walk's spread is 0.1-0.2 %)"),
    Feature("log_tibia_following_error_ticks", _following(2), 0.5, 0.05,
            "half a tick (present positions are whole ticks) or 5 % (over run seeds 0-4 the "
            "nominal walk's spread is 0.1-0.2 %)"),
    Feature("log_femur_delay_residual_ticks", _residual(1), 0.1, 0.05,
            "5 % (0.1 tick at least; over run seeds 0-4 the nominal walk's spread is 0.2-0.3 %)"),
    Feature("log_tibia_delay_residual_ticks", _residual(2), 0.1, 0.05,
            "5 % (0.1 tick at least; over run seeds 0-4 the nominal walk's spread is 0.2-0.3 %)"),
    Feature("log_walk_roll_rms_deg", _tilt("roll", "rms"), 0.02, 0.10,
            "10 % (0.02 deg at least): over run seeds 0-4 the nominal walk's RMS tilt spreads "
            "+-4-6 %"),
    Feature("log_walk_pitch_rms_deg", _tilt("pitch", "rms"), 0.02, 0.10,
            "10 % (0.02 deg at least): over run seeds 0-4 the nominal walk's RMS tilt spreads "
            "+-4-6 %"),
    Feature("log_walk_roll_peak_deg", _tilt("roll", "peak"), 0.05, 0.20,
            "20 % (0.05 deg at least): over run seeds 0-4 the nominal walk's peak tilt spreads "
            "+-8-14 %"),
    Feature("log_walk_pitch_peak_deg", _tilt("pitch", "peak"), 0.05, 0.20,
            "20 % (0.05 deg at least): over run seeds 0-4 the nominal walk's peak tilt spreads "
            "+-8-14 %"),
)


@dataclass(frozen=True)
class LoggedRun:
    """One rollout log: ``run`` (its :data:`RUN_KEYS` from the meta), ``backend`` (where it
    ran), ``window`` (the control phase's arrays after :data:`SETTLE_S`) and ``source``."""

    run: dict[str, Any]
    backend: str
    window: dict[str, Any]
    source: str


def read_run(path: str | os.PathLike, settle_s: float = SETTLE_S) -> LoggedRun:
    """Read a rollout log for identification. ValueError naming the problem: not a log of a
    rollout (no meta), a dry run, no control phase longer than ``settle_s`` plus a second, a
    tick without goals or present positions in the window."""
    from hexapod_gym.rollout.log import EVENT_TOPIC, META_TOPIC, TICK_TOPIC, read_log

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no rollout log {path} (hexapod-gym rollout --log)")
    problems: list[str] = []
    log = read_log(path, problems)
    if not log[META_TOPIC]:
        raise ValueError(f"{path}: no {META_TOPIC} message: not a hexapod-gym rollout log")
    meta = log[META_TOPIC][0]
    missing = [k for k in RUN_KEYS if k not in meta]
    if missing:
        raise ValueError(f"{path}: its meta lacks {missing} (a log of an older rollout?)")
    if meta.get("dry_run"):
        raise ValueError(f"{path}: a dry run (no goals were sent): nothing to identify")
    stops = [e for e in log[EVENT_TOPIC] if e.get("event") == "stop"]
    if stops and stops[-1].get("detail") != "completed":
        raise ValueError(f"{path}: the rollout stopped early ({stops[-1].get('detail')}): "
                         "a safety stop's log is not the run its meta describes")
    gaps = sorted({e["event"] for e in log[EVENT_TOPIC] if e.get("event") in GAIT_STOPS})
    if gaps:
        raise ValueError(f"{path}: the gait stopped during the run ({', '.join(gaps)}): the "
                         "log is not the run its meta describes, and no replica repeats it")
    control = [m for m in log[TICK_TOPIC] if m.get("phase") in CONTROL_PHASES]
    if not control:
        raise ValueError(f"{path}: no control ticks")
    t0 = float(control[0]["t"])
    window = [m for m in control if float(m["t"]) - t0 >= settle_s]
    period = float(meta["control_period_s"])
    if len(window) * period < 1.0:
        raise ValueError(f"{path}: {len(window) * period:.2f} s of control after the first "
                         f"{settle_s} s; identification needs at least 1 s (a longer "
                         "--seconds)")
    bad = [m["tick"] for m in window if m.get("goal_ticks") is None
           or m.get("present_ticks") is None or len(m["goal_ticks"]) != 18]
    if bad:
        raise ValueError(f"{path}: ticks {bad[:5]} in the window lack goals or present positions")

    def col(key: str) -> np.ndarray:
        return np.array([math.nan if m.get(key) is None else m[key] for m in window], float)

    w = {"goal": np.array([m["goal_ticks"] for m in window], float),
         "present": np.array([m["present_ticks"] for m in window], float),
         "roll_deg": col("roll_deg"), "pitch_deg": col("pitch_deg"),
         "walking": float(meta["command"]) != 0.0, "period_s": period}
    backend = str(meta.get("backend", "?"))
    run = {**{k: meta[k] for k in RUN_KEYS},
           "gains": "tables" if backend in ROBOT_STACK else "calibrated"}
    return LoggedRun(run, backend, w, path.name)


def log_features(run: LoggedRun | str | os.PathLike) -> dict[str, float]:
    """:data:`FEATURES` of one log (NaN where the log does not define one: a standing log's
    delay and walk figures)."""
    r = run if isinstance(run, LoggedRun) else read_run(run)
    return {f.name: float(f.read(r.window)) for f in FEATURES}


def simulate_run(plant: dict[str, Any], run: dict[str, Any], engine: str = "pybullet",
                 seed: int = 0, log_path: str | os.PathLike | None = None) -> dict[str, float]:
    """:data:`FEATURES` of the rollout ``run`` (:data:`RUN_KEYS` and ``gains``) replayed on the simulated
    ``plant`` (SimConfig overrides, ``a__b`` nested) in ``engine`` ("pybullet" / "mujoco"),
    logged to ``log_path`` (a temporary file when None). NaN features where the replica
    stopped early (a plant that fell over)."""
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.episode.backends import open_backend
    from hexapod_gym.episode.experiments import apply_plant
    from hexapod_gym.policies.robot import load_rollout_policy
    from hexapod_gym.robot import geometry
    from hexapod_gym.rollout.log import McapLogger
    from hexapod_gym.rollout.run import run_rollout

    kinds = {"pybullet": "sim", "mujoco": "mujoco"}
    if engine not in kinds:
        raise ValueError(f"engine must be one of {tuple(kinds)}, got {engine!r}")
    period = float(run["control_period_s"])
    sc = SimConfig(control_period_s=period)
    if run["params"] == "walking":
        sc = replace(sc, initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M)
    sc = apply_plant(sc, plant)
    gains = run.get("gains", "tables")
    if gains not in ("tables", "calibrated"):
        raise ValueError(f"run gains must be 'tables' or 'calibrated', got {gains!r}")
    # the logged robot's controller (module docstring)
    policy = load_rollout_policy(run["policy"], run["params"], period, run["gait"],
                                 sim_config=None if gains == "tables" else sc)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(log_path) if log_path is not None else Path(tmp) / "replica.mcap"
        backend, rig = open_backend(kinds[engine], sim_config=sc, seed=seed)
        log = McapLogger(path, flush_every=1000, time_source="sim")
        log.meta(backend=kinds[engine], **{k: run[k] for k in RUN_KEYS}, dry_run=False,
                 config=None, plant=dict(plant), gains=gains)
        try:
            res = run_rollout(backend, policy, seconds=float(run["seconds"]),
                              command=(float(run["command"]), 0.0, 0.0), log=log,
                              force_source=run["force_source"])
        finally:
            log.close()
            backend.close()
            if rig is not None:
                rig.close()
        if res.exit_code != 0:
            return {f.name: math.nan for f in FEATURES}
        return log_features(path)


@dataclass(frozen=True)
class LogTargets:
    """The search's objective from rollout logs: ``figures`` (one target per feature the logs
    define, the mean over the logs), the ``run`` every trial replays (:data:`RUN_KEYS`) and
    the logs' ``sources`` (file names, for the report)."""

    figures: tuple[Figure, ...]
    run: dict[str, Any]
    sources: tuple[str, ...]
    @property
    def force_loop_knobs_refused(self) -> str | None:
        """Why the search refuses the force-loop knobs (None: it searches them): a robot's log
        ran the tables' gains, which no calibration knob moves."""
        return (None if self.run["gains"] == "calibrated" else
                "the robot's logs (--log) ran the tables' gains, which no force-loop "
                "calibration knob moves")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.figures)

    def simulate(self, plant: dict[str, Any], engine: str = "pybullet",
                 seed: int = 0) -> dict[str, float]:
        """The figures of ``plant``: its replica's features."""
        sim = simulate_run(plant, self.run, engine, seed)
        return {n: sim[n] for n in self.names}

    def describe(self) -> dict[str, Any]:
        """What the study stores to refuse resuming on other logs (JSON-able)."""
        return {"values": {f.name: f.value for f in self.figures}, "run": dict(self.run)}


def log_targets(logs: Sequence[LoggedRun | str | os.PathLike],
                settle_s: float = SETTLE_S) -> LogTargets:
    """The objective of one or more rollout logs (``.mcap`` paths or :func:`read_run`'s
    results) of the same run. ValueError naming the log whose run differs, or a log that
    cannot be read for identification."""
    runs = []
    for i, x in enumerate(logs):
        try:
            runs.append(x if isinstance(x, LoggedRun) else read_run(x, settle_s))
        except ValueError as exc:
            raise ValueError(f"log {i}: {exc}") from None
    if not runs:
        raise ValueError("log_targets needs at least one rollout log")
    first = runs[0]
    for i, r in enumerate(runs[1:], 1):
        if r.run != first.run:
            diff = {k: (first.run[k], r.run[k]) for k in first.run if first.run[k] != r.run[k]}
            raise ValueError(f"log {i} ({r.source}) is another run than log 0 "
                             f"({first.source}): {diff}")
    per_run = [log_features(r) for r in runs]
    period = float(first.run["control_period_s"])
    figures = []
    for f in FEATURES:
        v = np.asarray([feats[f.name] for feats in per_run], float)
        if not np.all(np.isfinite(v)):
            continue  # the run does not define it (a standing log's delay and walk figures)
        m = float(v.mean())
        figures.append(Figure(f.name, "rollout", str(first.run["params"]), f.name, "median",
                              "target", m, f.tolerance(m, period),
                              f"rollout log(s) ({len(runs)})", f.why))
    if not figures:
        raise ValueError("the logs define no feature")
    return LogTargets(tuple(figures), dict(first.run), tuple(r.source for r in runs))
