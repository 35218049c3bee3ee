"""Rollout mode: run a policy on the simulator, the emulated or the real robot, with a log.

Safe on hardware, with a per-tick MCAP log.

    hexapod-gym rollout --backend sim|mujoco|emulated|real --policy classical|uncompensated|MODEL
        [--seconds 10] [--command VX] [--params standing|walking] [--config FILE]
        [--log out.mcap] [--dry-run] [--lockstep] [--no-stand-up] [--no-sit-down]
        [--plant JSON]

* ``sim``: the PyBullet SimBackend directly; ``mujoco``: the same in MuJoCo. ``emulated``: the
  hardware-in-the-loop rig (:mod:`hexapod_gym.real.hil`): RealBackend, dynamixel-sdk and the
  IMU/DAQ drivers over ptys against the simulator, in real time (``--lockstep``: the simulator
  advances per tick). ``real``: the robot described by ``--config`` (default: the shipped
  example). Every one is opened by :func:`hexapod_gym.episode.backends.open_backend`, as the
  env's and the identification's are.
* Safety on the emulated and real robot (:mod:`hexapod_gym.real.safety`): every servo is pinged
  and its settings checked before torque on, the configured registers are written and read back;
  torque goes on at the present position; a stand-up moves to the sitting pose and then to the
  policy's standing pose (skipped when the robot already stands within the following-error
  tolerance); every goal is clamped to the joint limits and slew-limited; a tilt beyond
  ``safety.max_tilt_deg`` or ``safety.max_invalid_ticks`` consecutive ticks with invalid readings
  stops the run; on a control tick with an invalid servo or IMU reading the policy is not run
  on held values: the last goal is held (phase ``hold`` in the log) until the readings return;
  a tick whose only invalid readings are foot forces runs the controller with those legs left
  out of the force distribution and their leg force controllers holding (``control_masked``;
  the policy's ``act(..., force_valid=)``), and while fewer than 3 stance legs have a valid
  reading (``policy.degraded``) the gait stops and the robot stands (events
  ``degraded_stand`` / ``degraded_resume``, :data:`DEGRADED_STAND_S`); the end of the run sits
  down. Torque goes off on every exit: normal end,
  Ctrl-C, an exception, a lost device. Ctrl-C switches torque off at once (no sit-down).
* The control rate is guarded (:class:`~hexapod_gym.real.safety.RateGuard`): the period is
  measured on the backend's clock at every tick (wall time on the real and the real-time
  emulated robot); while its mean over ``RATE_WINDOW_S`` is beyond ``RATE_TOLERANCE`` x the
  nominal period (or one gap beyond ``RATE_MAX_GAP_PERIODS``) for ``RATE_DEGRADE_AFTER_S`` the
  gait stops and the robot stands (``rate_degraded``, ``rate_resume`` once it is back on rate
  for ``RATE_RESUME_AFTER_S``), and after ``RATE_STOP_AFTER_S`` the run stops: ``rate_stop``,
  sit down, torque off, a ``stop`` event whose reason begins ``rate:``, exit code 1. A
  posture controller tuned for 100 Hz is not the same controller at 6 Hz.
* ``--seconds`` is time on the backend's clock (the control phase; stand-up and sit-down come
  on top), not a tick count: a loop that runs slow runs fewer ticks.
* ``--policy NAME``: any name the benchmark and evaluate take (:func:`hexapod_gym.policies.resolve`:
  one resolver, so a name is the same policy everywhere): ``classical``, ``uncompensated``, a
  tuned classical policy (``classical_tuned``), or a trained residual model of
  ``PhantomXPosture-v0`` (``ppo_residual_tuned``, a training run's folder or its ``.zip``;
  :class:`~hexapod_gym.policies.robot.ResidualModelPolicy`): the classical controller on the
  gains the model was trained on, with the model's foot z corrections, from the env's own
  observation code. It is loaded and checked before any backend is opened.
* ``--dry-run`` reads the sensors and logs them without torque and without writing a goal.
* ``--plant JSON`` (sim, mujoco, emulated): the simulator's plant (SimConfig overrides, as the
  scenarios' ``plant`` option), recorded in the log's meta: a log of a robot with a known
  plant, for :mod:`hexapod_gym.identification.log_objective`'s recovery test.
* The log (:mod:`hexapod_gym.rollout.log`) gets every tick, incrementally.

Every way out (normal end, a safety stop, lost communication, an exception, SIGINT, SIGTERM,
SIGHUP, a second signal during shutdown, a signal during start-up) ends with torque off on
every servo, a ``stop`` event naming the cause, a closed log and one line on stderr. Signals
that arrive while torque is being switched off are deferred until it is.

Exit codes: 0 completed, 1 safety stop (tilt, pre-flight), 2 bad arguments/config, 3 lost
communication (a device failed or went away), 4 internal error (an exception unrelated to a
device), 128 + signal number for a signal (130 SIGINT, 129 SIGHUP, 143 SIGTERM; the shell's
convention).
"""

from __future__ import annotations

import argparse
import logging
import math
import signal
import sys
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from hexapod_gym.backends.base import ServoBackend
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.params import GAITS
from hexapod_gym.control.posture import (
    body_height,
    foot_positions_from_ticks,
    roll_pitch_from_quaternion,
)
from hexapod_gym.episode.backends import BACKENDS, SIM_BACKENDS, open_backend
from hexapod_gym.episode.core import Episode, SensorReading, Task
from hexapod_gym.episode.experiments import apply_plant, plant_overrides
from hexapod_gym.episode.force_source import FORCE_SOURCES, make_force_source
from hexapod_gym.policies.robot import Policy, PolicyLoadError, load_rollout_policy
from hexapod_gym.real.backend import PREFLIGHT_RETRIES, RealBackend, SensorError
from hexapod_gym.real.bus import BusError, ServoNotAnswering
from hexapod_gym.real.config import ConfigError, SafetySection, load_config
from hexapod_gym.real.imu import ImuError
from hexapod_gym.real.optoforce import OptoForceError
from hexapod_gym.real.safety import (
    GoalGuard,
    LostCommunication,
    PreflightFailed,
    RateGuard,
    RateStop,
    SafetyStop,
    Watchdog,
    check_tilt,
    pose_ticks,
    ramp_goal,
)
from hexapod_gym.robot import geometry
from hexapod_gym.rollout.log import McapLogger

#: Named, not __name__: run as ``python -m hexapod_gym.rollout.run`` this module is __main__, and
#: its records must still reach the package logger the front-end shows.
logger = logging.getLogger("hexapod_gym.rollout.run")

#: Device failures that end a run as lost communication.
DEVICE_ERRORS = (BusError, ImuError, OptoForceError, SensorError, OSError)

EXIT_OK = 0
EXIT_SAFETY_STOP = 1
EXIT_USAGE = 2
EXIT_LOST_COMMUNICATION = 3
EXIT_INTERNAL_ERROR = 4
#: After a tick on which the controller could not control the support (too few valid stance
#: feet), the gait stands this long [s] before the command applies again (a hysteresis: a
#: flickering force reading does not start and stop the gait every tick).
DEGRADED_STAND_S = 0.5
#: A masked control tick (some foot forces invalid, left out) still counts as a tick without
#: usable readings for the watchdog when fewer legs than this have a valid force (a dead DAQ
#: stops the run like any lost device, after safety.max_invalid_ticks).
MIN_VALID_FORCE_LEGS = 3
#: Signals that stop a rollout (the CLI installs handlers for them).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Terminated(BaseException):
    """SIGTERM or SIGHUP arrived (raised by the CLI's handler, like KeyboardInterrupt for
    SIGINT; a BaseException so that no ``except Exception`` swallows it)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def validate_rollout_command(command) -> tuple[float, float, float]:
    """A gait command (vx [m/s], vy [m/s], yaw rate [rad/s]) checked before torque on: the
    environment's bounds (:func:`hexapod_gym.episode.tasks.validate_command`: 3 finite numbers)
    and, for vx and vy, the gait's full speed (``GaitParams.full_speed_m_s``, 0.082 m/s, the
    MAX_METERS_PER_SEC of hexapod_ros): a faster command only drives every servo into the
    slew limit. Raises ValueError naming the bound."""
    from hexapod_gym.control.params import walking_gait
    from hexapod_gym.episode.tasks import validate_command

    vx, vy, wz = validate_command(command)
    full = walking_gait().full_speed_m_s
    if abs(vx) > full or abs(vy) > full:
        raise ValueError(f"command (vx, vy) = ({vx:g}, {vy:g}) m/s exceeds the gait's full speed "
                         f"{full:g} m/s")
    return vx, vy, wz


def signal_exit(exc: BaseException) -> tuple[str, int]:
    """(stop reason, exit code) of a KeyboardInterrupt or Terminated."""
    if isinstance(exc, Terminated):
        name = signal.Signals(exc.signum).name
        return f"interrupted ({name})", 128 + exc.signum
    return "interrupted (Ctrl-C)", 128 + signal.SIGINT


#: The CLI's signal state: the first stop signal (None: none yet) and the later ones, which
#: are recorded, never raised (a second Ctrl-C must not interrupt the shutdown).
_SIGNALS: dict = {"first": None, "later": []}


def _on_stop_signal(signum, _frame) -> None:
    if _SIGNALS["first"] is not None:
        _SIGNALS["later"].append(signal.Signals(signum).name)
        return
    _SIGNALS["first"] = signum
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def install_signal_handlers() -> None:
    """The first of SIGINT, SIGTERM, SIGHUP raises KeyboardInterrupt (SIGINT, even when the
    shell started us with it ignored) or :class:`Terminated`; later ones are only recorded.
    Main thread only."""
    _SIGNALS["first"] = None
    _SIGNALS["later"] = []
    for s in STOP_SIGNALS:
        signal.signal(s, _on_stop_signal)


@dataclass
class RolloutResult:
    """What a rollout did. exit_code: 0 ok, 1 stopped/error, 130 Ctrl-C."""

    ticks: int = 0
    control_ticks: int = 0
    stop_reason: str = "completed"
    exit_code: int = 0
    torque_off_sent: bool = False
    #: Control ticks on which the policy was not run because a servo or IMU reading was
    #: invalid (the last goal was held).
    held_ticks: int = 0
    #: Control ticks run with some legs' foot forces left out (their readings invalid).
    masked_ticks: int = 0
    #: Control ticks on which the controller could not control the support (fewer than 3
    #: valid stance legs); the gait then stands for DEGRADED_STAND_S.
    degraded_ticks: int = 0
    #: Control ticks run standing because the control rate was off its target
    #: (:class:`~hexapod_gym.real.safety.RateGuard`).
    rate_degraded_ticks: int = 0
    #: Signals that arrived during shutdown and were deferred (names).
    deferred_signals: list[str] = field(default_factory=list)
    loop_dt_s: list[float] = field(default_factory=list)
    work_s: list[float] = field(default_factory=list)
    invalid: dict = field(default_factory=dict)
    log_path: str | None = None

    def loop_summary(self) -> dict:
        dt = np.asarray(self.loop_dt_s[1:] if len(self.loop_dt_s) > 1 else self.loop_dt_s)
        work = np.asarray(self.work_s)
        if dt.size == 0:
            return {"ticks": self.ticks}
        return {
            "ticks": self.ticks,
            "rate_hz": float(1.0 / dt.mean()) if dt.mean() > 0 else math.inf,
            "dt_mean_ms": 1e3 * float(dt.mean()),
            "dt_p99_ms": 1e3 * float(np.percentile(dt, 99)),
            "dt_max_ms": 1e3 * float(dt.max()),
            "work_mean_ms": 1e3 * float(work.mean()) if work.size else float("nan"),
            "work_p99_ms": 1e3 * float(np.percentile(work, 99)) if work.size else float("nan"),
        }


@contextmanager
def signals_deferred(record: list[str] | None = None):
    """Hold off SIGINT, SIGTERM and SIGHUP while torque is being switched off (main thread
    only): a signal that arrives meanwhile is recorded (its name appended to ``record``), not
    raised."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    seen = record if record is not None else []

    def defer(signum, _frame):
        seen.append(signal.Signals(signum).name)

    old = {s: signal.signal(s, defer) for s in STOP_SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def _ages(backend) -> dict:
    """Max age [s] of the servo, IMU and force values this tick (RealBackend only)."""
    ages = getattr(backend, "ages", None)
    if ages is None:
        return {}
    return {"servos_max": float(np.max(ages["servos"])), "imu": float(ages["imu"]),
            "forces_max": float(np.max(ages["forces"]))}


class _SafetyTask(Task):
    """The rollout's safety as the episode's task hooks: the stand-up
    (:meth:`initialize_episode`: on the robot, from where it stands to the sitting pose and
    then the policy's standing pose, when it is not standing already); every goal clamped to
    the joint limits and slew-limited (:class:`~hexapod_gym.real.safety.GoalGuard`,
    :meth:`limit_goal_ticks`); before it is written, the tick logged, the watchdog fed and the
    tilt checked (:meth:`before_step`: a stop raises, and the goal is not written); the
    sit-down (:meth:`finish_episode`: feet down to the standing pose, then sit). The ramps run
    as periods of the same episode, so each of their goals passes the same hooks."""

    def __init__(self, loop: _Loop) -> None:
        self.loop = loop
        #: The policy's standing pose [ticks] (None: no policy, a dry run).
        self.stand: np.ndarray | None = None
        #: Where the stand-up starts (the present position at torque on), None: none.
        self.stand_up_from: np.ndarray | None = None
        #: Sit down at the end (the robot's: hardware only).
        self.sit_down = False

    def initialize_episode(self, episode: Episode) -> None:
        loop, start = self.loop, self.stand_up_from
        if start is None or self.stand is None:
            return
        safety = loop.safety
        sit = pose_ticks(safety.sit_body_height_m)
        n = max(1, round(0.5 * safety.stand_up_s / loop.b.control_period_s))
        loop.event("stand_up", f"max |present - standing pose| "
                               f"{np.abs(start - self.stand).max()} ticks")
        loop.timed_ramp("stand_up", start, sit, n)
        loop.timed_ramp("stand_up", sit, self.stand, n)

    def finish_episode(self, episode: Episode) -> None:
        if not self.sit_down or self.stand is None:
            return
        # Feet down first (a walking gait stops with a tripod in the air), then sit.
        loop = self.loop
        safety = loop.safety
        sit = pose_ticks(safety.sit_body_height_m)
        n = max(1, round(0.5 * safety.sit_down_s / loop.b.control_period_s))
        loop.event("sit_down")
        last = loop.guard.last if loop.guard.last is not None else loop.present
        loop.timed_ramp("sit_down", last, self.stand, n)
        loop.timed_ramp("sit_down", self.stand, sit, n)

    def limit_goal_ticks(self, episode: Episode, goal_ticks: np.ndarray) -> np.ndarray:
        loop = self.loop
        late = loop.rate.last_gap_s
        sent, loop.n_clamped = loop.guard(goal_ticks, late if late > loop.b.control_period_s
                                          else None)
        loop.want = goal_ticks
        return sent

    def before_step(self, episode: Episode, goal_ticks: np.ndarray | None) -> None:
        loop = self.loop
        s = episode.sensors
        validity, phase = s.validity, loop.phase
        roll, pitch = roll_pitch_from_quaternion(s.imu.quaternion_wxyz)
        loop.log_tick(s, goal_ticks, roll, pitch)
        loop.r.ticks += 1
        all_valid = validity is None or validity.all_valid
        if loop.hardware:
            detail = ""
            if not all_valid:
                bad = [n for n, v in zip(geometry.SERVO_NAMES, validity.servos) if not v]
                detail = (f"servos {bad}, "
                          f"imu {'ok' if validity.imu else 'invalid'}, forces "
                          f"{[n for n, v in zip(geometry.LEG_NAMES, validity.forces) if not v]}")
            usable = all_valid
            if not all_valid and phase in ("control_masked", "stand_up", "sit_down"):
                # Foot forces: left out by leg while controlling (enough must remain), not
                # used by the scripted stand-up / sit-down ramps.
                usable = bool(np.all(validity.servos)) and bool(validity.imu) and (
                    phase != "control_masked"
                    or int(np.count_nonzero(validity.forces)) >= MIN_VALID_FORCE_LEGS)
            loop.watchdog.update(usable, detail)
        if phase != "dry_run" and (validity is None or validity.imu):
            # A held IMU value is not checked again; the watchdog bounds how long it is held.
            check_tilt(roll, pitch, loop.safety.max_tilt_deg)


class _Loop:
    """One rollout's per-tick machinery on an :class:`~hexapod_gym.episode.core.Episode`
    (the one robot loop): the rate measured, the period's validity-aware reading, the policy
    (or the held goal), the safety task's hooks, the write and the backend's step."""

    def __init__(self, backend: ServoBackend, policy: Policy | None, safety: SafetySection,
                 log: McapLogger | None, result: RolloutResult, hardware: bool,
                 on_event=None, force_source: str = "sensor") -> None:
        self.b = backend
        self.policy = policy
        self.safety = safety
        self.log = log
        self.r = result
        self.hardware = hardware
        self.on_event = on_event
        self.guard = GoalGuard(safety, backend.control_period_s)
        self.watchdog = Watchdog(safety.max_invalid_ticks)
        #: The control rate, measured on the backend's clock at the start of every tick.
        self.rate = RateGuard(backend.control_period_s)
        #: Set when the rate guard said stop (acted on by the control loop: sit down, stop).
        self.rate_stop: RateStop | None = None
        self._t_prev: float | None = None
        self.present = np.full(geometry.N_SERVOS, geometry.CENTER_TICK, dtype=np.int64)
        # where the policy's foot forces come from (episode.force_source; None = the sensors)
        self.task = _SafetyTask(self)
        self.episode = Episode(backend, None, self.task,
                               force_source=make_force_source(force_source, backend))
        # this tick's phase, command, policy goal and clamped joints (for the task's hooks)
        self.phase, self.command = "dry_run", (0.0, 0.0, 0.0)
        self.want: np.ndarray | None = None
        self.n_clamped = 0

    def event(self, name: str, detail: str = "") -> None:
        if self.log is not None:
            self.log.event(self.b.time_s, name, detail)
        if self.on_event is not None:
            self.on_event(name, detail)

    def begin(self) -> None:
        """Begin the episode (its first reading is the next tick's; the stand-up, when the
        task has one, runs now)."""
        self.episode.begin(reset_controller=False, goal_ticks=self.guard.last)

    def hold(self, goal_ticks: np.ndarray) -> None:
        """The servos hold ``goal_ticks`` (torque just went on there): the guard's slew starts
        from it, and it is the force estimate's last goal."""
        self.guard.reset(goal_ticks)
        if self.episode.begun:
            self.episode.goal_ticks = self.guard.last

    def tick(self, phase: str, goal_fn=None, command=(0.0, 0.0, 0.0), masks: bool = False) -> None:
        """One tick. goal_fn(present, imu, forces) -> wanted goal, or None (dry run); with
        ``masks``, goal_fn(present, imu, forces, force_valid) in the control phase (force_valid
        (6,) bool or None = all valid)."""
        t_start = time.perf_counter()
        if self._t_prev is not None:
            self.r.loop_dt_s.append(t_start - self._t_prev)
        self._t_prev = t_start
        try:
            self.rate.update(self.b.time_s)
        except RateStop as exc:
            self.rate_stop = exc
        ep = self.episode
        if not ep.begun:
            self.begin()
        s = ep.sensors
        present, imu, forces, validity = s.present_ticks, s.imu, s.foot_forces_n, s.validity
        self.present = present
        all_valid = validity is None or validity.all_valid
        force_valid = None
        if goal_fn is not None and phase == "control" and not all_valid:
            servos_imu_ok = bool(np.all(validity.servos)) and bool(validity.imu)
            if servos_imu_ok and masks and self.guard.last is not None:
                # Degrade by leg: only foot forces are missing, so the controller runs with
                # their legs left out of the distribution (their leg force controllers hold);
                # the held values are never used as readings.
                force_valid = np.asarray(validity.forces, dtype=bool).copy()
                phase = "control_masked"
                self.r.masked_ticks += 1
            elif self.guard.last is not None:
                # A servo position or the IMU is missing (held values are not readings): do
                # not run the policy on them; hold the last goal (the gait stops where it is,
                # standing) until the readings return, or the watchdog stops the run.
                phase = "hold"
                self.r.held_ticks += 1
                goal_fn = lambda *_a, **_k: self.guard.last
        self.phase, self.command, self.want, self.n_clamped = phase, command, None, 0
        if goal_fn is None:
            ep.begin_idle_period()
        else:
            want = (goal_fn(present, imu, forces, force_valid) if masks and phase in (
                "control", "control_masked") else goal_fn(present, imu, forces))
            ep.begin_period(goal_ticks=want)
        self.r.work_s.append(time.perf_counter() - t_start)
        self.b.step()
        ep.end_period()

    def timed_ramp(self, phase: str, start: np.ndarray, end: np.ndarray, n_ticks: int) -> None:
        """Move linearly from ``start`` to ``end`` in ``n_ticks`` control periods of the
        backend's clock, one goal a tick (:func:`~hexapod_gym.real.safety.ramp_goal`): on rate
        exactly goals 1..``n_ticks``, one a tick; a loop that runs slow skips ahead to where
        the ramp is due, so a stand-up or sit-down takes its stated
        time whatever the rate (the goal guard's slew scales with the late tick's gap)."""
        period = self.b.control_period_s
        t0 = self.b.time_s
        k = 0
        while k < n_ticks:
            due = int((self.b.time_s - t0) / period + 1e-6) + 1
            k = min(n_ticks, max(k + 1, due))
            goal = ramp_goal(start, end, k, n_ticks)
            self.tick(phase, lambda *_a, _g=goal: _g)

    def log_tick(self, s: SensorReading, sent: np.ndarray | None, roll: float,
                 pitch: float) -> None:
        """This tick's log record (before its goal is written)."""
        if self.log is None:
            return
        present, imu, forces, validity = s.present_ticks, s.imu, s.foot_forces_n, s.validity
        want, command = self.want, self.command
        fz = forces[:, 2]
        contact = fz > 0.5
        feet = foot_positions_from_ticks(present)
        h = body_height(feet, contact) if np.any(contact) else body_height(feet)
        status = self.b.status() if hasattr(self.b, "status") else {}
        self.log.tick({
            "tick": self.r.ticks,
            "t": self.b.time_s,
            "phase": self.phase,
            "command": list(command) if command is not None else [0.0, 0.0, 0.0],
            "goal_ticks": None if sent is None else sent,
            "policy_goal_ticks": None if want is None else np.asarray(want, np.int64),
            "goal_clamped": self.n_clamped,
            "present_ticks": present,
            "present_valid": (np.ones(geometry.N_SERVOS, bool) if validity is None
                              else validity.servos),
            "imu_quaternion_wxyz": imu.quaternion_wxyz,
            "imu_rate_rad_s": imu.angular_rate_rad_s,
            "imu_valid": True if validity is None else bool(validity.imu),
            "roll_deg": math.degrees(roll),
            "pitch_deg": math.degrees(pitch),
            "height_m": h,
            "foot_forces_n": forces,
            "forces_valid": np.ones(geometry.N_LEGS, bool) if validity is None else validity.forces,
            "invalid": status.get("invalid", {}),
            "ages_s": _ages(self.b),
            "loop": {
                "dt_s": self.r.loop_dt_s[-1] if self.r.loop_dt_s else 0.0,
                "mean_period_s": (None if math.isnan(self.rate.mean_period_s)
                                  else self.rate.mean_period_s),
                "work_s": time.perf_counter() - self._t_prev if self._t_prev else 0.0,
                "overrun_s": getattr(self.b, "last_overrun_s", 0.0),
            },
        })


def run_rollout(
    backend: ServoBackend,
    policy: Policy | None,
    *,
    seconds: float,
    command=(0.0, 0.0, 0.0),
    safety: SafetySection | None = None,
    log: McapLogger | None = None,
    dry_run: bool = False,
    stand_up: bool = True,
    sit_down: bool = True,
    on_tick=None,
    on_event=None,
    force_source: str = "sensor",
) -> RolloutResult:
    """Run ``policy`` on ``backend`` for ``seconds`` [s] (module docstring for the sequence).

    Hardware safety (pre-flight, torque, stand-up, sit-down, watchdog) applies when ``backend``
    is a :class:`RealBackend` (the real or the emulated robot). ``on_tick(result)`` is called
    after every control tick (tests use it to inject a Ctrl-C or a fault); ``on_event(name,
    detail)`` with every event (the CLI prints them). The log is closed when the run ends.
    Whatever ends the run (module docstring) ends up in the result: stop reason, exit code;
    nothing is raised, torque is off. ``force_source`` (:mod:`hexapod_gym.episode.force_source`):
    where the policy's foot forces come from, "sensor" (default) or an estimate from the servos.
    """
    safety = safety or (backend.config.safety if isinstance(backend, RealBackend) else SafetySection())
    hardware = isinstance(backend, RealBackend)
    result = RolloutResult(log_path=str(log.path) if log is not None else None)
    loop = _Loop(backend, policy, safety, log, result, hardware, on_event, force_source)
    period = backend.control_period_s
    try:
        cmd = validate_rollout_command(command if command is not None else (0.0, 0.0, 0.0))
    except ValueError as exc:  # nothing has been written yet: no torque, no stop event needed
        result.stop_reason = f"bad command: {exc}"
        result.exit_code = EXIT_USAGE
        if log is not None:
            log.event(backend.time_s, "stop", result.stop_reason)
            log.close()
        return result
    try:
        if hardware:
            assert isinstance(backend, RealBackend)
            if not dry_run:
                # The tilt cut-off needs the IMU whatever the policy; the policy names its own.
                needed = ("imu", *getattr(policy, "sensors", ("imu", "force")))
                missing = backend.missing_sensors(tuple(dict.fromkeys(needed)))
                if missing:
                    raise PreflightFailed(
                        f"the robot config has no {' / '.join(repr(m) for m in missing)} section, "
                        f"but {'the tilt cut-off and ' if 'imu' in missing else ''}policy "
                        f"{getattr(policy, 'name', '?')} need(s) it: refusing to turn torque on "
                        "(add the section, or use --dry-run)")
            backend.bus.require_all(backend.ids, retries=PREFLIGHT_RETRIES)
            loop.event("ping", f"all {len(backend.ids)} servos answer")
            problems = backend.check_servos()
            for p in problems:
                loop.event("preflight_problem", p)
            if problems and not dry_run:
                raise PreflightFailed("pre-flight check failed: " + "; ".join(problems))
            if not dry_run:
                problems = backend.configure_servos()
                if problems:
                    raise PreflightFailed("servo configuration failed: " + "; ".join(problems))
                loop.event("configured", "return delay, compliance, torque limit, moving speed")
            loop.event("bus_reads", backend.choose_redundant_reads())
        if dry_run:
            loop.event("dry_run", "reading sensors only: no torque, no goals")
            t0 = backend.time_s
            while backend.time_s - t0 < seconds - 0.5 * period:
                loop.tick("dry_run")
                if on_tick is not None:
                    on_tick(result)
            return result
        if policy is None:
            raise ValueError("a policy is needed unless dry_run")
        policy.reset()
        task = loop.task
        task.stand = policy.standing_goal_ticks()
        task.sit_down = hardware and sit_down
        if hardware:
            backend.torque_on()
            loop.event("torque_on")
            present = backend.read_present_ticks()
            loop.hold(present)
            if stand_up and np.abs(present - task.stand).max() > \
                    safety.max_following_error_ticks:
                task.stand_up_from = present
        else:
            loop.hold(backend.read_present_ticks())
        loop.begin()  # the stand-up (the task's initialize_episode)
        loop.event("control", f"policy {getattr(policy, 'name', '?')}, command {cmd}")
        # A policy that reports `degraded` takes force masks; while it cannot control the
        # support (too few valid stance legs) the gait is stopped: command zero (stand) until
        # DEGRADED_STAND_S after the last degraded tick.
        masks = hasattr(policy, "degraded")
        stand_until = -math.inf
        standing = False
        loop.rate.reset()
        loop.rate_stop = None
        rate_degraded = False
        t0 = backend.time_s
        while (now := backend.time_s - t0) < seconds - 0.5 * period:  # --seconds is time
            if loop.rate.degraded != rate_degraded:
                rate_degraded = loop.rate.degraded
                loop.event("rate_degraded" if rate_degraded else "rate_resume",
                           f"control period {1e3 * loop.rate.mean_period_s:.1f} ms (limit "
                           f"{1e3 * loop.rate.limit_s:.1f} ms): the gait stops, standing"
                           if rate_degraded else f"on rate again: command {cmd}")
            want_stand = now < stand_until
            if want_stand != standing:
                standing = want_stand
                loop.event("degraded_stand" if standing else "degraded_resume",
                           "too few valid stance feet: the gait stops, standing" if standing
                           else f"command {cmd} again")
            tick_cmd = (0.0, 0.0, 0.0) if standing or rate_degraded else cmd
            if masks:
                loop.tick("control", lambda p, i, f, v, _c=tick_cmd: policy.act(
                    p, i, f, _c, force_valid=v), tick_cmd, masks=True)
                if policy.degraded:
                    stand_until = now + DEGRADED_STAND_S
                    result.degraded_ticks += 1
            else:
                loop.tick("control", lambda p, i, f, _c=tick_cmd: policy.act(p, i, f, _c),
                          tick_cmd)
            result.control_ticks += 1
            if rate_degraded:
                result.rate_degraded_ticks += 1
            if on_tick is not None:
                on_tick(result)
            if loop.rate_stop is not None:
                # Off rate too long: the controller is no longer the one tuned for its period.
                # Stop safely: sit down (the ramps below), then torque off (shutdown).
                result.stop_reason = str(loop.rate_stop)
                result.exit_code = EXIT_SAFETY_STOP
                loop.event("rate_stop", result.stop_reason)
                break
        loop.episode.finish()  # the sit-down (the task's finish_episode)
    except (KeyboardInterrupt, Terminated) as exc:
        result.stop_reason, result.exit_code = signal_exit(exc)
    except LostCommunication as exc:
        result.stop_reason = str(exc)
        result.exit_code = EXIT_LOST_COMMUNICATION
    except (SafetyStop, ServoNotAnswering) as exc:
        result.stop_reason = str(exc)
        result.exit_code = EXIT_SAFETY_STOP
    except DEVICE_ERRORS as exc:
        result.stop_reason = str(LostCommunication(f"lost communication: {exc}"))
        result.exit_code = EXIT_LOST_COMMUNICATION
    except Exception as exc:  # noqa: BLE001 - any other failure still ends safely, and says so
        result.stop_reason = f"error: {type(exc).__name__}: {exc}"
        result.exit_code = EXIT_INTERNAL_ERROR
    finally:
        with signals_deferred(result.deferred_signals):
            _shutdown(backend, hardware, loop, result, log)
    return result


def _shutdown(backend, hardware: bool, loop: _Loop, result: RolloutResult, log) -> None:
    """Torque off (hardware), counters, the stop event, close the log; each step runs even
    when an earlier one fails."""
    try:
        if hardware:
            try:
                backend.torque_off()
                result.torque_off_sent = True
                loop.event("torque_off")
            except Exception as exc:  # noqa: BLE001 - the bus itself may be the failure
                loop.event("torque_off_failed", str(exc))
                if result.exit_code == 0:
                    result.exit_code = EXIT_LOST_COMMUNICATION
                    result.stop_reason = f"torque off failed: {exc}"
        if isinstance(backend, RealBackend):
            result.invalid = backend.status()
    finally:
        if log is not None:
            try:
                log.event(backend.time_s, "stop", result.stop_reason)
            finally:
                log.close()


# ---------------------------------------------------------------------- CLI
def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym rollout``."""
    ap.add_argument("--backend", choices=BACKENDS, default="sim",
                    help="sim: the simulator (PyBullet) directly; mujoco: the same in MuJoCo; "
                         "emulated: the real-robot stack over pseudo-terminals against the "
                         "simulator; real: the robot of --config")
    ap.add_argument("--policy", default="classical",
                    help="a policy name, as the benchmark and evaluate take it: classical | "
                         "uncompensated | a shipped policy (classical_tuned, ppo_residual_tuned, "
                         "...) | a tuned or trained policy's folder | a model .zip")
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="length of the control phase [s] on the backend's clock (time, not "
                         "ticks; stand-up and sit-down come on top)")
    ap.add_argument("--command", type=float, default=0.0, metavar="VX",
                    help="forward velocity command [m/s] (0: stand)")
    ap.add_argument("--params", choices=("standing", "walking"), default=None,
                    help="controller parameter set (default: walking if --command != 0)")
    ap.add_argument("--config", default=None, help="robot YAML config (default: shipped example)")
    ap.add_argument("--log", default=None, metavar="OUT.mcap", help="write an MCAP log")
    ap.add_argument("--dry-run", action="store_true", help="read sensors only: no torque, no goals")
    ap.add_argument("--lockstep", action="store_true",
                    help="emulated: advance the simulator per tick instead of in real time")
    ap.add_argument("--no-stand-up", action="store_true",
                    help="hardware: skip the stand-up ramp (torque on at the present position)")
    ap.add_argument("--no-sit-down", action="store_true",
                    help="hardware: skip the sit-down at the end (torque off where it stands)")
    ap.add_argument("--seed", type=int, default=0, help="simulator seed (sim, emulated)")
    ap.add_argument("--plant", default="", metavar="JSON",
                    help="sim, mujoco, emulated: the simulator's plant, SimConfig overrides as "
                         "a JSON object (a__b nested), e.g. '{\"command_latency_steps\": 2}'; "
                         "logged in the meta (the truth an identification from the log should "
                         "recover)")
    ap.add_argument("--gait", choices=GAITS, default="tripod",
                    help="gait of the classical / uncompensated controller (phase gaits use the "
                         "general force distribution over their stance legs)")
    ap.add_argument("--force-source", choices=FORCE_SOURCES, default="sensor",
                    help="the policy's foot forces: the sensors (default), their z axis only, "
                         "or estimated from the servos' present load / position error")


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="hexapod-gym rollout", description=__doc__.splitlines()[0])
    add_arguments(ap)
    return ap


def _progress(name: str, detail: str = "") -> None:
    logger.info(f"rollout: {name}" + (f": {detail}" if detail else ""))


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.rollout.run``: the same as ``hexapod-gym rollout``."""
    from hexapod_gym._log import show_progress

    show_progress()
    return run(_parser().parse_args(argv))


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym rollout``: the exit codes of :data:`EXIT_OK` and its siblings."""
    params = args.params or ("walking" if args.command != 0.0 else "standing")
    if not (args.seconds >= 0 and math.isfinite(args.seconds)):
        print(f"error: --seconds must be a finite number >= 0, got {args.seconds}", file=sys.stderr)
        return EXIT_USAGE
    if args.seed < 0:
        print(f"error: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return EXIT_USAGE
    try:
        validate_rollout_command((args.command, 0.0, 0.0))
    except ValueError as exc:
        print(f"error: --command: {exc}", file=sys.stderr)
        return EXIT_USAGE
    main_thread = threading.current_thread() is threading.main_thread()
    previous = {sg: signal.getsignal(sg) for sg in STOP_SIGNALS} if main_thread else {}
    if main_thread:
        install_signal_handlers()
    try:
        return _main(args, params)
    finally:
        for sg, h in previous.items():  # a caller's own handlers (tests, an embedding app)
            signal.signal(sg, h if h is not None else signal.SIG_DFL)


def _main(args, params: str) -> int:
    rig = None
    backend: ServoBackend | None = None
    log: McapLogger | None = None
    res: RolloutResult | None = None
    deferred: list[str] = []
    code = EXIT_OK
    try:
        try:
            config = (load_config(args.config)
                      if (args.backend not in SIM_BACKENDS or args.config) else None)
            period = config.control_period_s if config else 0.01
            # the simulator's period is the robot config's (0.01 s without one); behind the
            # emulators the rig sets it from the config
            simulated = args.backend in SIM_BACKENDS
            sc = SimConfig(control_period_s=period) if simulated else SimConfig()
            if params == "walking":
                sc = replace(sc, initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M)
            plant = plant_overrides(args.plant)
            if plant and args.backend == "real":
                raise ConfigError("--plant: a plant is a simulator's; the real robot has its own")
            sc = apply_plant(sc, plant)
            policy = None if args.dry_run else load_rollout_policy(
                args.policy, params, period, args.gait, sim_config=sc if simulated else None)
        except (ConfigError, PolicyLoadError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return EXIT_USAGE
        if args.log:
            try:
                # simulated and emulated robots: messages at simulated time
                log = McapLogger(args.log, time_source="wall" if args.backend == "real"
                                 else "sim")
            except OSError as exc:
                print(f"error: --log: cannot write {args.log!r}: {exc.strerror or exc}",
                      file=sys.stderr)
                return EXIT_USAGE
            log.meta(backend=args.backend, policy=args.policy, params=params, command=args.command,
                     gait=args.gait, force_source=args.force_source,
                     seconds=args.seconds, dry_run=args.dry_run, control_period_s=period,
                     config=str(config.source) if config else None, plant=plant)
        _progress("start-up", f"opening the {args.backend} robot")
        try:
            backend, rig = open_backend(args.backend, sim_config=sc, seed=args.seed,
                                        real_config=config,
                                        hil_mode="lockstep" if args.lockstep else "realtime")
        except DEVICE_ERRORS + (ConfigError,) as exc:
            print(f"error: {exc}", file=sys.stderr)
            if log is not None:
                log.event(0.0, "stop", f"start-up failed: {exc}")
            return EXIT_USAGE
        res = run_rollout(backend, policy, seconds=args.seconds, command=(args.command, 0.0, 0.0),
                          log=log, dry_run=args.dry_run, stand_up=not args.no_stand_up,
                          sit_down=not args.no_sit_down, on_event=_progress,
                          force_source=args.force_source)
        code = res.exit_code
    except (KeyboardInterrupt, Terminated) as exc:
        # Outside run_rollout: during start-up (or after the run had ended).
        reason, code = signal_exit(exc)
        if res is None:
            reason += " during start-up, before torque on"
            if log is not None:
                with signals_deferred(deferred):
                    log.event(backend.time_s if backend is not None else 0.0, "stop", reason)
            print(f"stopped: {reason}", file=sys.stderr)
        else:
            code = res.exit_code
    finally:
        with signals_deferred(deferred):
            _close_all(backend, rig, log, res)
    if res is None:
        return code
    later = res.deferred_signals + deferred + _SIGNALS["later"]
    if later:
        print(f"note: signal(s) {later} during shutdown ignored until torque was off",
              file=sys.stderr)
    s = res.loop_summary()
    print(f"{args.backend} / {'dry run' if args.dry_run else args.policy}: {res.stop_reason}; "
          f"{res.ticks} ticks" + (f", {s['rate_hz']:.1f} Hz (dt p99 {s['dt_p99_ms']:.2f} ms)"
                                  if "rate_hz" in s else ""))
    if res.invalid:
        print(f"invalid readings: {res.invalid.get('invalid')}, bus: {res.invalid.get('bus')}")
    if args.log:
        print(f"log: {args.log}")
    if res.exit_code != EXIT_OK:
        print(f"stopped: {res.stop_reason} (exit code {res.exit_code})", file=sys.stderr)
    return code


def _close_all(backend, rig, log, res) -> None:
    """Close backend (torque off again, best effort), report the emulated servos' torque,
    close the rig and the log; each runs even if another fails."""
    try:
        if backend is not None:
            backend.close()
    finally:
        try:
            if rig is not None:
                emu = rig.bus_emu
                emu.wait_drained(1.0, getattr(getattr(backend, "bus", None), "bytes_written", None))
                on = [i for i, v in rig.torque_states().items() if v]
                logger.info(f"emulated servos: torque on for {len(on)} of "
                         f"{len(rig.torque_states())}" + (f" (ids {on})" if on else ""))
                rig.close()
        finally:
            if log is not None:
                log.close()


if __name__ == "__main__":
    sys.exit(main())
