"""The episode core: the one control loop behind the env, the scenarios, the rollouts and tools.

The split is dm_control ``composer``'s. The *robot* is a servo backend
(:class:`~hexapod_gym.backends.base.ServoBackend`: simulator, emulated or real) with the Figure 7.4
controller (:class:`~hexapod_gym.control.PostureController`) and its residual hook; the *arena*
is the terrain the backend was built on; the *task* (:class:`Task`) is what the robot is asked
to do - command, setpoint schedule, termination, reward, metrics - through the composer hooks
``initialize_episode``, ``before_step``, ``after_step``, ``get_reward``,
``should_terminate_episode`` and (Gymnasium's truncation, which composer folds into its time
limit) ``should_truncate_episode``; a safety layer also limits the goals
(``limit_goal_ticks``) and may move the robot at the start and the end (the robot rollout's
stand-up in ``initialize_episode``, its sit-down in ``finish_episode``).

One control period (:meth:`Episode.step`), the loop of every front-end:

1. the controller turns the sensor readings of the last period into 18 goal ticks (or a
   servo-mode caller gives them), with the residual foot z correction when there is one;
2. ``task.before_step``: the goal is known, the physics has not moved (what a recorder of the
   commanded state samples);
3. the goals are written and the backend advances one control period;
4. ``task.after_step``: the task reads the new state, sets the next period's setpoints and
   command, and accumulates its metrics.

The sensors (present ticks, IMU, foot forces) are read once per period, when first needed after
the backend advanced: by the task through :attr:`Episode.sensors`, or else by the next step
(so a bare loop makes exactly one reading per period, as the robot's SYNC_READ schedule does).

The dissertation's own main loop (hexapod_ros' blocking interpolation, §6.1.4.2) has a variable
period and lives in :mod:`hexapod_gym.control.hexapod_ros_loop`; the scenario runner drives it
with the same task hooks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hexapod_gym.backends.base import ImuReading, ServoBackend
from hexapod_gym.control.gait import GaitCommand
from hexapod_gym.control.posture_controller import ControllerDiagnostics, PostureController


@dataclass(frozen=True)
class SensorReading:
    """What the robot measures in one control period.

    present_ticks: (18,) servo present positions [ticks], leg-major (coxa, femur, tibia).
    imu: the IMU sample (orientation of {B}, angular rate).
    foot_forces_n: (6, 3) foot forces in the sensor frames [N].
    validity: which of these readings are real this period, on a robot whose drivers judge
        them (:class:`~hexapod_gym.real.backend.Validity`: per servo, the IMU, per leg; an
        invalid reading holds its last valid value and must not be acted on as a reading);
        None where every reading is valid (the simulators).
    """

    present_ticks: np.ndarray
    imu: ImuReading
    foot_forces_n: np.ndarray
    validity: Any = None


def read_sensors(backend: ServoBackend) -> SensorReading:
    """Read the backend's present ticks, IMU and foot forces, in that order, with their
    validity (a snapshot of the backend's ``validity`` after the reads, where it has one)."""
    reading = SensorReading(backend.read_present_ticks(), backend.read_imu(),
                            backend.read_foot_forces_n())
    validity = getattr(backend, "validity", None)
    if validity is None:
        return reading
    return replace(reading, validity=replace(validity, servos=np.array(validity.servos),
                                             forces=np.array(validity.forces)))


class Task:
    """What the robot is asked to do in an :class:`Episode` (dm_control composer hooks).

    Every hook is optional; the defaults do nothing, give no reward and never terminate.
    """

    def initialize_episode(self, episode: Episode) -> None:
        """The episode has begun: controller reset, first sensor reading taken, tick 0."""

    def limit_goal_ticks(self, episode: Episode, goal_ticks: np.ndarray) -> np.ndarray:
        """The goals to write for the goals asked: a safety layer clamps them to the joint
        limits and limits their slew here (the rollout's). Default: as asked."""
        return goal_ticks

    def before_step(self, episode: Episode, goal_ticks: np.ndarray | None) -> None:
        """This period's goals are known (None: a period that writes none, a dry run); the
        physics has not advanced yet, nothing is written."""

    def after_step(self, episode: Episode) -> None:
        """The backend advanced one control period and the new readings are in."""

    def get_reward(self, episode: Episode) -> float:
        """Reward of the period just run."""
        return 0.0

    def should_terminate_episode(self, episode: Episode) -> bool:
        """True when the episode must end now."""
        return False

    def should_truncate_episode(self, episode: Episode) -> bool:
        """True when the run is over (a time limit, a goal reached) but the MDP is not: the
        env's ``truncated``, as against ``terminated``."""
        return False

    def finish_episode(self, episode: Episode) -> None:
        """The caller's last period has run (:meth:`Episode.finish`); a task may still move
        the robot here, through the episode's periods (the robot rollout sits down)."""


class Episode:
    """A robot (backend + controller) doing a :class:`Task`, one control period per :meth:`step`.

    backend: the servo interface (its terrain is the arena).
    controller: the posture controller, or None when the caller gives goal ticks (servo mode).
    task: the task; None runs the bare loop.
    command: the gait command of the next period (vx, vy [m/s], yaw rate [rad/s]); tasks may
        change it between periods. None stands.
    force_source: where the controller's foot forces come from
        (:class:`~hexapod_gym.episode.force_source.ForceSource`: z only, or estimated from the
        servos); None = the backend's foot sensors, unchanged.
    """

    def __init__(
        self,
        backend: ServoBackend,
        controller: PostureController | None,
        task: Task | None = None,
        command: GaitCommand | Any = None,
        force_source: Any = None,
    ) -> None:
        self.backend = backend
        self.force_source = force_source
        if force_source is not None:
            force_source.check_backend(backend)
        self.controller = controller
        self.task = task if task is not None else Task()
        self.command = command
        self.tick = 0
        self._sensors: SensorReading | None = None
        self._stale = True
        self._begun = False
        self.goal_ticks: np.ndarray | None = None

    @property
    def sensors(self) -> SensorReading:
        """This period's sensor reading (read from the backend on first use after a step)."""
        if self._stale:
            reading = read_sensors(self.backend)
            if self.force_source is not None:
                reading = self.force_source.substitute(self, reading)
            self._sensors = reading
            self._stale = False
        return self._sensors  # type: ignore[return-value]

    @property
    def begun(self) -> bool:
        """Whether :meth:`begin` has run (a loop may begin lazily, at its first period)."""
        return self._begun

    @property
    def control_period_s(self) -> float:
        """The backend's control period [s]."""
        return float(self.backend.control_period_s)

    @property
    def time_s(self) -> float:
        """Episode time at the start of the next period [s] (tick x control period)."""
        return self.tick * self.control_period_s

    @property
    def diagnostics(self) -> ControllerDiagnostics | None:
        """The controller's internal signals of the last period (None without a controller)."""
        return None if self.controller is None else self.controller.diagnostics

    def begin(self, reset_controller: bool = True,
              goal_ticks: np.ndarray | None = None) -> SensorReading:
        """Start the episode on the backend as it is now: reset the controller (unless
        ``reset_controller`` is False: it goes on from its state), read the sensors, then
        ``task.initialize_episode``. ``goal_ticks``: the goals the servos hold at the start,
        where the caller knows them (the force estimate's last goal before the first write).
        Returns the first reading."""
        if self.controller is not None and reset_controller:
            self.controller.reset()
        self.tick = 0
        self.goal_ticks = goal_ticks
        self._stale = True
        self._begun = True
        if self.force_source is not None:
            self.force_source.reset()
        first = self.sensors
        self.task.initialize_episode(self)
        return first

    def step(
        self,
        delta_z_residual_m: np.ndarray | None = None,
        goal_ticks: np.ndarray | None = None,
    ) -> np.ndarray:
        """Run one control period; returns the goal ticks written.

        delta_z_residual_m: (6,) foot z corrections added after the leg force controllers [m]
            (the controller's residual hook), or None for none.
        goal_ticks: (18,) goals to write instead of the controller's (servo mode; required
            when the episode has no controller).

        The period's three parts, for a caller that advances N robots' backends at once
        (:class:`~hexapod_gym.envs.vector.PhantomXVectorEnv` on a batched engine):
        :meth:`begin_period` for each, then the backends, then :meth:`end_period` for each.
        """
        goal_ticks = self.begin_period(delta_z_residual_m, goal_ticks)
        self.backend.step()
        self.end_period()
        return goal_ticks

    def begin_period(
        self,
        delta_z_residual_m: np.ndarray | None = None,
        goal_ticks: np.ndarray | None = None,
        write: bool = True,
    ) -> np.ndarray:
        """Steps 1-3 of :meth:`step` up to the backend's advance: the controller's goals (or
        the caller's) through ``task.limit_goal_ticks``, ``task.before_step``, the goals
        written (``write=False``: the caller writes them, e.g. N robots' goals in one batched
        write). Returns them."""
        if not self._begun:
            raise RuntimeError("Episode.begin() before step()")
        s = self.sensors
        if goal_ticks is None:
            if self.controller is None:
                raise ValueError("an episode without a controller needs goal_ticks")
            goal_ticks = self.controller.step(s.present_ticks, s.imu, s.foot_forces_n,
                                              self.command,
                                              delta_z_residual_m=delta_z_residual_m)
        elif delta_z_residual_m is not None:
            raise ValueError("delta_z_residual_m acts through the controller: not with goal_ticks")
        goal_ticks = self.task.limit_goal_ticks(self, goal_ticks)
        self.goal_ticks = goal_ticks
        self.task.before_step(self, goal_ticks)
        if write:
            self.backend.write_goal_ticks(goal_ticks)
        return goal_ticks

    def begin_idle_period(self) -> None:
        """:meth:`begin_period` of a period that writes no goal (a dry run reads only):
        ``task.before_step`` with None; the servos keep what they had."""
        if not self._begun:
            raise RuntimeError("Episode.begin() before step()")
        self.sensors  # noqa: B018 - the period's reading, taken now as in begin_period
        self.task.before_step(self, None)

    def end_period(self) -> None:
        """Step 4 of :meth:`step`, after the backend advanced one period: the tick counted,
        the readings due, ``task.after_step``."""
        self.tick += 1
        self._stale = True
        self.task.after_step(self)

    def finish(self) -> None:
        """End the episode: ``task.finish_episode`` (which may run more periods)."""
        if not self._begun:
            raise RuntimeError("Episode.begin() before finish()")
        self.task.finish_episode(self)

    def run(self, max_ticks: int) -> int:
        """Step until the task terminates or ``max_ticks`` periods have run; returns the
        number of periods run. The task is asked before each period (so a task that is
        done at the start runs none)."""
        if max_ticks < 0:
            raise ValueError(f"max_ticks must be >= 0, got {max_ticks}")
        n = 0
        while n < max_ticks and not self.task.should_terminate_episode(self):
            self.step()
            n += 1
        return n


class _CallbackTask(Task):
    """The bare loop's task: the command as a function of time, a callback after each period."""

    def __init__(self, command: Any, callback: Callable | None) -> None:
        self._command = command
        self._callback = callback
        self.log: list[ControllerDiagnostics] = []

    def _set_command(self, episode: Episode) -> None:
        c = self._command
        episode.command = c(episode.controller.time_s) if callable(c) else c

    def initialize_episode(self, episode: Episode) -> None:
        self._set_command(episode)

    def after_step(self, episode: Episode) -> None:
        diag = episode.diagnostics
        assert diag is not None
        self.log.append(diag)
        if self._callback is not None:
            self._callback(episode.controller, diag)
        self._set_command(episode)


def run_controller(
    controller: PostureController,
    backend: ServoBackend,
    seconds: float,
    command: GaitCommand | Any | Callable[[float], Any] = None,
    callback: Callable[[PostureController, ControllerDiagnostics], None] | None = None,
) -> list[ControllerDiagnostics]:
    """Run the controller on the backend for ``seconds`` [s], one :class:`Episode` from the
    backend's present state; returns the diagnostics of every period.

    command: a fixed gait command or a function of controller time [s] returning one.
    callback(controller, diagnostics): after each period, e.g. to change setpoints.
    The backend's control period must equal the controller's. The controller goes on from
    its current state (it is not reset).
    """
    period = float(backend.control_period_s)
    if not math.isclose(period, controller.control_period_s, rel_tol=1e-9, abs_tol=1e-12):
        raise ValueError(f"backend control_period_s {period} != controller control_period_s "
                         f"{controller.control_period_s}")
    if not (seconds >= 0 and math.isfinite(seconds)):
        raise ValueError(f"seconds must be finite and >= 0, got {seconds}")
    task = _CallbackTask(command, callback)
    episode = Episode(backend, controller, task)
    episode.begin(reset_controller=False)
    episode.run(round(seconds / controller.control_period_s))
    return task.log
