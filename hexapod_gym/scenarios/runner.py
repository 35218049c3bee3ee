"""Running scenarios: :func:`run_scenario` (one run) and :func:`run_many` (a batch, optionally
in up to two worker processes, or as tasks on a Ray cluster).

The loop is the one of :meth:`PostureController.run`, opened up so that the setpoint schedule
and the walking operator act before each controller step and the ground truth is sampled at
the same instant as the sensors (before the backend steps).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from hexapod_gym.backends.engines import check_engine, make_sim_backend
from hexapod_gym.control.gait import GaitCommand
from hexapod_gym.control.hexapod_ros_loop import run_hexapod_ros_loop
from hexapod_gym.control.params import params_for, replace_nested
from hexapod_gym.control.posture_controller import PostureController
from hexapod_gym.episode.core import Episode, Task
from hexapod_gym.episode.experiments import (
    DEFAULT_CONTROL_PERIOD_S,
    HEXAPOD_ROS_LABEL,
    PERIOD_LABEL_PREFIX,
    Experiment,
    RunPlan,
    get_experiment,
    plan,
)
from hexapod_gym.episode.force_source import make_force_source
from hexapod_gym.metrics import PostureTrace
from hexapod_gym.metrics.saturation import detect_oscillation
from hexapod_gym.metrics.steps import characterise_steps, summarise_steps
from hexapod_gym.scenarios.contacts import LegContactProbe, shank_metrics
from hexapod_gym.scenarios.result import TRUE_CONTACT_THRESHOLD_N, Recorder, ScenarioResult

log = logging.getLogger(__name__)

if TYPE_CHECKING:
    from hexapod_gym.backends.sim import SimBackend

MODES = ("compensated", "uncompensated")
#: At most this many worker processes (the project machines have 2 cores, shared).
MAX_JOBS = 2
#: Progress lines every this many simulated seconds.
PROGRESS_EVERY_S = 10.0

Progress = Callable[[str], None]
#: |y| of {B} beyond which a walk counts as off the 1.2 m wide platform [m]: 0.6 m edge minus
#: the middle feet's 0.242 m reach (Appendix C).
OFF_PLATFORM_Y_M = 0.6 - 0.242


def check_mode(mode: str) -> str:
    """``mode`` if it is "compensated" or "uncompensated"; ValueError otherwise."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    return mode


def expand_modes(mode: str) -> tuple[str, ...]:
    """"both" -> both modes; a single mode -> itself (ValueError for anything else)."""
    if mode == "both":
        return MODES
    return (check_mode(mode),)


def run_scenario(
    name: str,
    mode: str = "compensated",
    seed: int = 0,
    *,
    progress: Progress | None = None,
    engine: str = "pybullet",
    **options: Any,
) -> ScenarioResult:
    """Run scenario ``name`` once in ``mode`` with ``seed`` and ``options``.

    All names, modes and options are checked (ValueError) before the simulator starts.
    ``progress`` receives a line every 10 simulated seconds and at the end. ``engine``: the
    physics engine (:data:`hexapod_gym.backends.engines.ENGINES`; PyBullet by default).
    """
    spec, opts, run_plan = plan(name, seed, **options)
    check_mode(mode)
    check_engine(engine)
    return _execute(spec, opts, run_plan, mode, seed, progress, engine)


def variant_label(spec: Experiment, opts: dict[str, Any], seed: int) -> str:
    """The spec's variant label, with ``loop<period>ms`` appended for a non-default servo loop."""
    period = opts["control_period_s"]
    suffix = ""
    if opts.get("servo_loop", "fixed") == "hexapod_ros":
        suffix = HEXAPOD_ROS_LABEL
    elif abs(period - DEFAULT_CONTROL_PERIOD_S) > 1e-12:
        suffix = f"{PERIOD_LABEL_PREFIX}{1e3 * period:g}ms"
    source = opts.get("force_source", "sensor")
    forces = "" if source == "sensor" else f"forces_{source}"
    return "_".join(part for part in (spec.label(opts, seed), suffix, forces) if part)


class ScenarioTask(Task):
    """A scenario as an episode task: the step schedule and the walking operator set the next
    period's setpoints and command; every period is recorded (ground truth sampled with the
    controller's step, before the physics advances); the operator ends a walk."""

    def __init__(self, rp: RunPlan, recorder: Recorder, probe: LegContactProbe, tag: str,
                 progress: Progress | None, wall0: float) -> None:
        self.rp = rp
        self.rec = recorder
        self.probe = probe
        self.tag = tag
        self.progress = progress
        self.next_report_s = PROGRESS_EVERY_S
        self.wall0 = wall0  # wall clock at the run's start [s], for the progress lines
        self._axis_kw = None if rp.schedule is None else {
            "height": "height_m", "roll": "roll_rad", "pitch": "pitch_rad"}[rp.schedule.axis]

    # the hooks
    def initialize_episode(self, episode: Episode) -> None:
        self.prepare(episode.controller, episode)

    def before_step(self, episode: Episode, goal_ticks: np.ndarray) -> None:
        self.record(episode, episode.time_s)

    def after_step(self, episode: Episode) -> None:
        self.prepare(episode.controller, episode)

    def should_terminate_episode(self, episode: Episode) -> bool:
        return self.rp.driver is not None and self.rp.driver.done

    # the pieces (also used by the hexapod_ros loop)
    def prepare(self, ctrl: PostureController, episode: Episode) -> None:
        """Setpoints and command of the period that starts at the controller's time."""
        self.set_setpoints(ctrl)
        episode.command = self.command(ctrl.time_s, episode.backend)

    def set_setpoints(self, ctrl: PostureController) -> None:
        if self._axis_kw is not None:
            ctrl.set_setpoints(**{self._axis_kw: self.rp.schedule.value_at(ctrl.time_s)})

    def command(self, t: float, backend: SimBackend) -> Any:
        return None if self.rp.driver is None else self.rp.driver.command(
            t, backend.true_base_pose()[0])

    def record(self, episode: Episode, t: float) -> None:
        backend, rp = episode.backend, self.rp
        diag = episode.diagnostics
        assert diag is not None
        pos, quat = backend.true_base_pose()
        feet_n, legs_n, _ = self.probe.loads_n()
        extra = {"feet_load_n": feet_n, "shank_load_n": legs_n}
        if rp.board is not None:
            br, bp = rp.board.tilt_rad()
            extra.update(board_roll_rad=br, board_pitch_rad=bp)
        # SimConfig.metrics_attitude "imu": roll, pitch and yaw as the robot's IMU reported them
        attitude = (backend.read_imu().quaternion_wxyz
                    if rp.sim_config.metrics_attitude == "imu" else None)
        self.rec.record(t, pos, quat, backend.true_joint_angles_rad(),
                        backend.true_foot_forces_world_n(), backend.body_contacts(), diag,
                        episode.command, extra, attitude_wxyz=attitude)
        if self.progress is not None and t + backend.control_period_s >= self.next_report_s - 1e-9:
            limit = "<= " if rp.driver is not None else ""
            self.progress(f"{self.tag} {self.next_report_s:5.1f}/{limit}{rp.duration_s:.1f} s "
                          f"simulated, {time.perf_counter() - self.wall0:5.1f} s wall")
            self.next_report_s += PROGRESS_EVERY_S


def _execute(
    spec: Experiment,
    opts: dict[str, Any],
    rp: RunPlan,
    mode: str,
    seed: int,
    progress: Progress | None,
    engine: str = "pybullet",
) -> ScenarioResult:
    label = variant_label(spec, opts, seed)
    suffix = "" if engine == "pybullet" else f" {engine}"
    tag = f"[{spec.name}{'/' + label if label else ''} {mode}{suffix}]"
    wall0 = time.perf_counter()
    backend = make_sim_backend(engine, rp.sim_config, rp.terrain, seed)
    rec = Recorder(height_from_contact_feet=params_for(rp.params).posture.height_from_contact_feet)
    try:
        probe = LegContactProbe(backend)
        params = params_for(rp.params)
        if rp.servo_loop == "hexapod_ros":
            params = replace_nested(params, servo__interpolation_ticks_per_s=None)
        ctrl = PostureController(params, mode, backend.control_period_s)  # type: ignore[arg-type]
        task = ScenarioTask(rp, rec, probe, tag, progress, wall0)
        episode = Episode(backend, ctrl, task,
                          force_source=make_force_source(rp.force_source, backend))
        moving: list[bool] = []  # per main-loop iteration: a non-zero gait command
        if rp.servo_loop == "hexapod_ros":
            # One trace sample per goal write (the backend's fixed rate), stamped with the
            # time before the write, like the fixed loop's samples.
            t0 = backend.time_s

            def after_write(c: PostureController) -> None:
                task.record(episode, backend.time_s - t0 - backend.control_period_s)

            def note_iteration(c: PostureController, diag: Any) -> None:
                cmd = GaitCommand.coerce(episode.command)
                moving.append(bool(np.any(cmd.as_array() != 0)))

            def command(t: float) -> Any:
                episode.command = task.command(t, backend)
                return episode.command

            periods = run_hexapod_ros_loop(
                ctrl, backend, rp.duration_s, command=command,
                before_iteration=task.set_setpoints, on_iteration=note_iteration,
                after_write=after_write, stop=lambda: task.should_terminate_episode(episode))
        else:
            periods = []
            episode.begin()
            episode.run(math.floor(rp.duration_s / ctrl.control_period_s + 1e-9))
    finally:
        backend.close()
    wall = time.perf_counter() - wall0
    result = _finish(spec, opts, rp, mode, seed, label, rec, wall)
    if periods:
        # main-loop periods while walking where the run walks (§6.1.4.2 timed those), else all
        p_ms = 1e3 * np.asarray(periods)
        walking = np.asarray(moving[: len(p_ms)], dtype=bool)
        if walking.any():
            p_ms = p_ms[walking]
        result.metrics["loop_period_median_ms"] = float(np.median(p_ms))
        result.metrics["loop_period_p90_ms"] = float(np.percentile(p_ms, 90))
        result.metrics["loop_period_max_ms"] = float(p_ms.max())
    if progress is not None:
        progress(f"{tag} done: {len(rec.trace) * rp.sim_config.control_period_s:.1f} s "
                 f"simulated in {wall:.1f} s wall")
    return result


def _finish(
    spec: Experiment,
    opts: dict[str, Any],
    rp: RunPlan,
    mode: str,
    seed: int,
    label: str,
    rec: Recorder,
    wall_s: float,
) -> ScenarioResult:
    if len(rec.trace) == 0:
        raise RuntimeError(f"{spec.name}: the run recorded no samples")
    sig = rec.signals()
    metrics = compute_metrics(rec.trace, rec.estimate, sig, rp, wall_s)
    steps = []
    if rp.schedule is not None:
        truth = rec.trace.arrays()
        est = rec.estimate.arrays()
        t = truth["t_s"]
        steps = characterise_steps(
            rp.schedule,
            t,
            {"height": truth["height_m"], "roll": truth["roll_rad"], "pitch": truth["pitch_rad"]},
            {"height": truth["height_setpoint_m"], "roll": truth["roll_setpoint_rad"],
             "pitch": truth["pitch_setpoint_rad"]},
            {"height": est["height_m"], "roll": est["roll_rad"], "pitch": est["pitch_rad"]},
            settle_window_s=rp.settle_window_s,
        )
        metrics.update(summarise_steps(steps))
    sat = detect_oscillation(sig["t_s"], sig["saturation_side"], opts["osc_window_s"],
                             opts["osc_max_alternations"])
    metrics["saturated_fraction_max"] = max(s.saturated_fraction for s in sat)
    metrics["max_alternations_in_window"] = float(max(s.max_alternations_in_window for s in sat))
    metrics["oscillating_legs"] = float(sum(s.oscillating for s in sat))
    if rp.driver is not None:
        metrics["walk_timeouts"] = float(rp.driver.timeouts)
    return ScenarioResult(
        name=spec.name, variant=label, mode=mode, seed=seed, options=dict(opts),
        trace=rec.trace, estimate=rec.estimate, signals=sig, metrics=metrics, steps=steps,
        saturation=sat, wall_s=wall_s,
    )


def compute_metrics(
    trace: PostureTrace,
    estimate: PostureTrace,
    sig: dict[str, np.ndarray],
    rp: RunPlan,
    wall_s: float,
) -> dict[str, float]:
    """SPEC §5 metrics of the ground truth, a few of the estimate (``est_``), steady-state
    ones over the final window (``ss_``) where the plan has one, walking and board extras."""
    m = trace.summary()
    est = estimate.summary()
    for k in ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg",
              "rms_height_error_mm", "max_abs_height_error_mm", "min_feet_in_contact"):
        m[f"est_{k}"] = est[k]
    t = sig["t_s"]
    if rp.steady_window_s is not None:
        start = t[-1] - rp.steady_window_s
        ss = trace.summary(start_s=start)
        for k in ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_height_error_mm",
                  "min_feet_in_contact", "mean_feet_in_contact"):
            m[f"ss_{k}"] = ss[k]
        sse = estimate.summary(start_s=start)
        m["ss_est_max_abs_roll_deg"] = sse["max_abs_roll_deg"]
        m["ss_est_max_abs_pitch_deg"] = sse["max_abs_pitch_deg"]
        keep = t >= start
        # Per-foot ground truth over the window: fraction of samples in contact and mean load.
        m["ss_true_contact_frac_min"] = float(sig["true_contact"][keep].mean(axis=0).min())
        m["ss_feet_loaded"] = float(np.count_nonzero(
            sig["true_force_n"][keep].mean(axis=0) > TRUE_CONTACT_THRESHOLD_N))
        m["ss_est_feet_in_contact_min"] = float(sig["est_contact"][keep].sum(axis=1).min())
        m["ss_mean_roll_deg"] = float(np.degrees(np.mean(trace.arrays()["roll_rad"][keep])))
        m["ss_mean_pitch_deg"] = float(np.degrees(np.mean(trace.arrays()["pitch_rad"][keep])))
    if rp.driver is not None:
        x = sig["x_m"]
        m["x_min_m"], m["x_max_m"] = float(x.min()), float(x.max())
        m["max_abs_lateral_drift_m"] = float(np.abs(sig["y_m"] - sig["y_m"][0]).max())
        yaw = np.unwrap(sig["yaw_rad"]) - sig["yaw_rad"][0]
        m["yaw_drift_deg"] = float(np.degrees(yaw[-1]))
        m["max_abs_yaw_deg"] = float(np.degrees(np.abs(yaw).max()))
        # Left the platform: the middle feet (0.242 m from {B}) beyond the platform's long
        # edges (|y| <= 0.6 m, Appendix E-2); the dissertation's operator prevented this.
        m["off_platform"] = float(np.any(np.abs(sig["y_m"]) > OFF_PLATFORM_Y_M))
        walking = np.abs(sig["vx_cmd_m_s"]) > 0
        m["walking_time_s"] = float(np.count_nonzero(walking) * rp.sim_config.control_period_s)
    m.update(shank_metrics(sig["feet_load_n"], sig["shank_load_n"]))
    if "board_roll_rad" in sig:
        m["board_max_abs_roll_deg"] = float(np.degrees(np.abs(sig["board_roll_rad"]).max()))
        m["board_max_abs_pitch_deg"] = float(np.degrees(np.abs(sig["board_pitch_rad"]).max()))
    m["sim_s_per_wall_s"] = float(m["duration_s"] / wall_s) if wall_s > 0 else float("nan")
    return m


# ------------------------------------------------------------------ batches
@dataclass(frozen=True)
class RunRequest:
    """One run of a batch: scenario, mode, seed, (unresolved) options and physics engine."""

    name: str
    mode: str
    seed: int = 0
    options: dict[str, Any] = field(default_factory=dict)
    engine: str = "pybullet"


def plan_runs(
    name: str,
    mode: str = "both",
    seed: int = 0,
    options: dict[str, Any] | None = None,
    all_variants: bool = True,
    engine: str = "pybullet",
) -> list[RunRequest]:
    """The runs of scenario ``name``: each variant (the user's ``options`` override the
    variant's own) in each mode. Every request is resolved here, so that a bad option raises
    ValueError before anything runs; duplicate variants are dropped."""
    spec = get_experiment(name)
    modes = expand_modes(mode)
    user = dict(options or {})
    variants = spec.variants(seed) if all_variants else [{}]
    out, seen = [], set()
    for v in variants:
        merged = {**v, **user}
        plan(name, seed, **merged)  # raises on any bad option
        key = tuple(sorted((k, repr(val)) for k, val in merged.items()))
        if key in seen:
            continue
        seen.add(key)
        out += [RunRequest(name, m, seed, merged, check_engine(engine)) for m in modes]
    return out


def _run_request(req: RunRequest, progress: bool) -> ScenarioResult:
    say = _log_line if progress else None
    return run_scenario(req.name, req.mode, req.seed, progress=say, engine=req.engine,
                        **req.options)


def _log_line(line: str) -> None:
    log.info(line)


def run_many(
    requests: Iterable[RunRequest],
    jobs: int = 1,
    progress: bool = True,
    ray_address: str | None = None,
) -> list[ScenarioResult]:
    """Run ``requests`` (in order of the returned list), in ``jobs`` worker processes
    (1..2; 1 runs in this process), or with ``ray_address`` one Ray task per request on that
    cluster (:func:`hexapod_gym._cluster.ray_map`; ``jobs`` is then not used). Progress lines
    go to stderr (Ray forwards its workers' to the driver's)."""
    reqs = list(requests)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or not 1 <= jobs <= MAX_JOBS:
        raise ValueError(f"jobs must be an integer in 1..{MAX_JOBS}, got {jobs!r}")
    for r in reqs:  # everything is checked before the first run
        plan(r.name, r.seed, **r.options)
        check_mode(r.mode)
        check_engine(r.engine)
    if ray_address is not None:
        from functools import partial

        from hexapod_gym._cluster import ray_map

        return ray_map(partial(_run_request, progress=progress), reqs, ray_address)
    if jobs == 1 or len(reqs) <= 1:
        return [_run_request(r, progress) for r in reqs]
    results: list[ScenarioResult | None] = [None] * len(reqs)
    with ProcessPoolExecutor(max_workers=min(jobs, len(reqs))) as pool:
        futures = {pool.submit(_run_request, r, progress): i for i, r in enumerate(reqs)}
        for fut in as_completed(futures):
            results[futures[fut]] = fut.result()
    return [r for r in results if r is not None]
