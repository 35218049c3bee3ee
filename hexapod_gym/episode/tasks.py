"""The posture task of ``PhantomXPosture-v0``: setpoint schedule, reward, termination, metrics.

:class:`PostureTask` is the :class:`~hexapod_gym.episode.core.Task` that the Gymnasium env runs
(any experiment of :mod:`hexapod_gym.episode.experiments`, episodic form): after every control
period it takes the readings into the observation layout (proprioceptive height, feet in
contact, gait phase), reads the state source (simulator truth or the robot's estimates), applies
the setpoints due at the next period, evaluates the reward terms
(:mod:`hexapod_gym.episode.rewards`), the fall test and the crossing of a block field, and
accumulates the SPEC §5 metrics. Numpy only.

The checks of commands and setpoints against :mod:`~hexapod_gym.episode.bounds` live here.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from hexapod_gym.control.gait import GaitCommand, TripodGait
from hexapod_gym.control.params import PostureParams
from hexapod_gym.episode.bounds import (
    MAX_ANGLE_SETPOINT_RAD,
    MAX_HEIGHT_SETPOINT_M,
    MAX_LINEAR_COMMAND_M_S,
    MAX_YAW_COMMAND_RAD_S,
)
from hexapod_gym.episode.core import Episode, Task
from hexapod_gym.episode.observation import ObservationBuilder
from hexapod_gym.episode.rewards import RewardFunction, StepState
from hexapod_gym.episode.schedules import StepSchedule
from hexapod_gym.metrics import FALL_TILT_RAD, PostureTrace, RunningPostureSummary
from hexapod_gym.metrics.steps import characterise_steps, summarise_steps

#: One schedule entry: from ``t_s`` on, the setpoints are (height [m], roll [rad], pitch [rad]).
ScheduleEntry = tuple[float, float, float, float]


def validate_schedule(schedule: Sequence[Sequence[float]]) -> list[ScheduleEntry]:
    """Check a setpoint schedule [(t_s, h_m, roll_rad, pitch_rad), ...] and return it as tuples.

    Times must be >= 0 and increasing; setpoints finite and within the observation bounds
    (0 <= h <= 0.3 m, |roll|, |pitch| <= 0.5 rad). TypeError when it is no list of entries
    (a string, a number), ValueError for a bad entry.
    """
    if isinstance(schedule, (str, bytes)) or not isinstance(schedule, Iterable):
        raise TypeError(f"must be a list of (t_s, h_m, roll_rad, pitch_rad) entries from t on, "
                        f"got {schedule!r:.80}")
    out: list[ScheduleEntry] = []
    last_t = -math.inf
    for entry in schedule:
        try:
            e = np.asarray(entry, dtype=float)
        except (TypeError, ValueError):
            e = np.full(0, np.nan)  # not numbers: the message below
        if e.shape != (4,) or not np.all(np.isfinite(e)):
            raise ValueError(f"schedule entries must be 4 finite numbers (t, h, roll, pitch), "
                             f"got {entry!r}")
        t, h, r, pt = (float(v) for v in e)
        if t < 0 or t <= last_t:
            raise ValueError(f"schedule times must be >= 0 and increasing, got {t} after {last_t}")
        if not 0.0 <= h <= MAX_HEIGHT_SETPOINT_M:
            raise ValueError(f"height setpoint {h} m outside [0, {MAX_HEIGHT_SETPOINT_M}]")
        if abs(r) > MAX_ANGLE_SETPOINT_RAD or abs(pt) > MAX_ANGLE_SETPOINT_RAD:
            raise ValueError(f"roll/pitch setpoints ({r}, {pt}) outside +-{MAX_ANGLE_SETPOINT_RAD}")
        out.append((t, h, r, pt))
        last_t = t
    return out


def validate_command(command: Sequence[float]) -> tuple[float, float, float]:
    """Check a gait command (vx [m/s], vy [m/s], yaw rate [rad/s]) against the bounds."""
    try:
        c = np.asarray(command, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"command must be 3 finite numbers (vx, vy, yaw_rate), "
                         f"got {command!r}") from None
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"command must be 3 finite numbers (vx, vy, yaw_rate), got {command!r}")
    if abs(c[0]) > MAX_LINEAR_COMMAND_M_S or abs(c[1]) > MAX_LINEAR_COMMAND_M_S:
        raise ValueError(f"|vx|, |vy| must be <= {MAX_LINEAR_COMMAND_M_S} m/s, got {command!r}")
    if abs(c[2]) > MAX_YAW_COMMAND_RAD_S:
        raise ValueError(f"|yaw_rate| must be <= {MAX_YAW_COMMAND_RAD_S} rad/s, got {command!r}")
    return float(c[0]), float(c[1]), float(c[2])


#: The env's per-step ``info`` keys after the reward terms (:meth:`PostureTask.step_info`),
#: with what each holds; the env card's Info table is generated from it.
INFO_CONTENT = {
    "time_s": "episode time at the end of the step [s]",
    "roll_rad": "roll of {B} [rad] (the state source's: true in the simulator)",
    "pitch_rad": "pitch of {B} [rad] (likewise)",
    "height_m": "estimated body height, eq 5.19 / 7.1 [m]",
    "setpoints": "(h_d [m], phi_d [rad], theta_d [rad]) in force during the step",
    "base_position_m": "position of {B} (3,) [m] (simulator truth; the robot estimates no x, y)",
    "velocity_along_command_m_s": "velocity of {B} along the commanded direction [m/s]",
    "feet_in_contact": "number of feet whose force reads above the contact threshold",
    "body_contacts": "number of contact points of the body ({B}) with anything (None on the robot)",
    "energy_j": "servo motor work sum \\|tau omega\\| dt during the step [J] (None on the robot)",
    "fell": "the fall test: \\|roll\\| or \\|pitch\\| > 30 deg, or the body on the terrain",
    "crossed": "{B} is past the finish line (a block field's far edge + 0.25 m)",
    "ground_truth": "True where the state comes from the simulator, False on the robot",
    "metrics": "SPEC §5 metrics of the episode so far (max/RMS roll and pitch, fraction within "
               "+-2 deg, height error RMS/max, feet in contact, fall, distance)",
    "clipped_actions": "steps of the episode so far whose action was clipped to [-1, 1]",
}


def info_table() -> str:
    """Markdown table of the env's per-step ``info`` (:data:`INFO_CONTENT`)."""
    rows = ["| key | content [unit] |", "|---|---|",
            "| `reward_<term>` | each active reward term's value (the Reward table) |"]
    rows += [f"| `{k}` | {v} |" for k, v in INFO_CONTENT.items()]
    return "\n".join(rows) + ("\n\nThe last step of an episode adds `episode_metrics`: the "
                              "SPEC §5 metrics of the whole episode, the step tests' "
                              "characterisation (`step_*`), `clipped_actions` and the simulated "
                              "seconds per wall second.\n")


class PostureTask(Task):
    """Setpoints, reward, termination and metrics of one env episode (see the module docstring).

    params: the controller's parameter set (nominal setpoints). command: the gait command.
    schedule: validated setpoint schedule entries; step_schedule: the same as a one-axis
        :class:`StepSchedule` when it is one (for the step-response metrics), else None.
    observation: the observation layout (its per-period state is updated here).
    reward: the reward function. episode_steps: the episode length [control periods].
    ref_gait: servo mode's reference gait engine (the gait phase observation), else None.
    keep_trace: keep every period's sample (the episode metrics are then the trace's summary
        and step tests get their characterisation); False keeps only the running metrics, so
        memory stays flat however long the episode (the episode metrics are then the running
        ones, equal to the summary's to rounding).
    """

    def __init__(
        self,
        params: PostureParams,
        command: GaitCommand,
        schedule: list[ScheduleEntry],
        step_schedule: StepSchedule | None,
        observation: ObservationBuilder,
        reward: RewardFunction,
        episode_steps: int,
        ref_gait: TripodGait | None = None,
        keep_trace: bool = True,
    ) -> None:
        if step_schedule is not None and not keep_trace:
            raise ValueError("a step test's characterisation needs the trace: keep_trace=True")
        self.keep_trace = bool(keep_trace)
        self.params = params
        self.command = command
        self._command_tuple = (command.vx_m_s, command.vy_m_s, command.yaw_rate_rad_s)
        self._command_speed = math.hypot(command.vx_m_s, command.vy_m_s)
        self.schedule = schedule
        self.step_schedule = step_schedule
        self.observation = observation
        self.reward_function = reward
        self.episode_steps = int(episode_steps)
        self.ref_gait = ref_gait
        self.state: Any = None  # the state source of the episode (SimTruth / RobotEstimate)
        self.finish_x_m: float | None = None
        self.action = np.zeros(0)
        self._trace = PostureTrace()
        #: Called before the trace is read: a batched episode layer that keeps this task's
        #: samples in its own arrays appends them (PhantomXVectorEnv); None: none pending.
        self.pending_trace: Any = None

    @property
    def trace(self) -> PostureTrace:
        """The episode's samples (keep_trace)."""
        if self.pending_trace is not None:
            self.pending_trace()
        return self._trace

    @trace.setter
    def trace(self, value: PostureTrace) -> None:
        self._trace = value
        self.pending_trace = None

    # ------------------------------------------------------------------ hooks
    def initialize_episode(self, episode: Episode) -> None:
        if self.ref_gait is not None:
            self.ref_gait.reset()
        nominal = self.params.setpoints
        self.setpoints = (nominal.height_m, nominal.roll_rad, nominal.pitch_rad)
        self._schedule_index = 0
        self._advance_schedule(episode)
        self.observation.reset()
        self._sense(episode)
        self._prev_xy = (self.position_m[0], self.position_m[1])
        self._prev_roll_pitch = self.roll_pitch_rad
        self._last_energy = self.state.energy_j()
        self.trace = PostureTrace()
        self.running = RunningPostureSummary()
        self.reward, self.reward_info = 0.0, {}
        self.velocity_along_command_m_s = 0.0
        self.energy_j: float | None = None
        self.fell = self.crossed = False
        self._record(episode)

    def before_step(self, episode: Episode, goal_ticks: np.ndarray | None) -> None:
        self.observation.record_action(self.action)
        if self.ref_gait is not None:
            out = self.ref_gait.step(episode.control_period_s, self.command)
            self._gait = (out.phase, out.active, out.swing)
        else:
            # the controller's gait of this period: its diagnostics, read in after_step (the
            # same ones: nothing steps the controller in between), or by a batched episode
            # layer from the controller's arrays
            self._gait = None

    def after_step(self, episode: Episode) -> None:
        gait = self._gait
        if gait is None:
            d = episode.diagnostics
            gait = (d.gait_phase, d.gait_active, d.gait_swing)
        self.observation.update_gait(*gait)
        self._sense(episode)
        self._advance_schedule(episode)
        roll, pitch = self.roll_pitch_rad
        sp_h, sp_r, sp_p = self.setpoints_in_force
        fell = (abs(roll) > FALL_TILT_RAD or abs(pitch) > FALL_TILT_RAD
                or bool(self.body_contacts))
        dt = episode.control_period_s
        x, y = self.position_m[0], self.position_m[1]
        dx, dy = x - self._prev_xy[0], y - self._prev_xy[1]
        self._prev_xy = (x, y)
        speed = self._command_speed
        if speed > 0.0:
            cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
            vx, vy = self._command_tuple[0] / speed, self._command_tuple[1] / speed
            v_along = (dx * (cy * vx - sy * vy) + dy * (sy * vx + cy * vy)) / dt
        else:
            v_along = (dx * math.cos(self.yaw_rad) + dy * math.sin(self.yaw_rad)) / dt
        energy = self.state.energy_j()
        d_energy = energy - self._last_energy if energy is not None else None
        self._last_energy = energy
        prev_roll, prev_pitch = self._prev_roll_pitch
        self._prev_roll_pitch = (roll, pitch)
        self.reward, self.reward_info = self.reward_function(StepState(
            roll - sp_r, pitch - sp_p, self.height_m - sp_h, v_along, speed, self.action,
            d_energy, dt, fell, (roll - prev_roll) / dt, (pitch - prev_pitch) / dt))
        self.velocity_along_command_m_s = v_along
        self.energy_j = d_energy
        self.fell = bool(fell)
        self.crossed = bool(self.finish_x_m is not None and self.position_m[0] >= self.finish_x_m)
        self._record(episode)

    def get_reward(self, episode: Episode) -> float:
        return self.reward

    def should_terminate_episode(self, episode: Episode) -> bool:
        return self.fell

    def should_truncate_episode(self, episode: Episode) -> bool:
        """The run is over (time limit, or the block field crossed), the MDP is not."""
        return not self.fell and (episode.tick >= self.episode_steps or self.crossed)

    # ------------------------------------------------------------------ pieces
    def _sense(self, episode: Episode) -> None:
        s = episode.sensors
        self.height_m, self.feet_in_contact = self.observation.read_sensors(
            s.present_ticks, s.imu, s.foot_forces_n)
        (self.position_m, roll, pitch, self.yaw_rad,
         self.body_contacts) = self.state.read(s.imu, self.height_m)
        self.roll_pitch_rad = (roll, pitch)
        # The setpoints that were in force for the period just simulated.
        self.setpoints_in_force = self.setpoints

    def _advance_schedule(self, episode: Episode) -> None:
        """Apply the setpoints due at the next control period (tick ``episode.tick``)."""
        sched = self.schedule
        t = episode.tick * episode.control_period_s
        changed = False
        while self._schedule_index < len(sched) and t >= sched[self._schedule_index][0] - 1e-9:
            _, h, r, pt = sched[self._schedule_index]
            self.setpoints = (h, r, pt)
            self._schedule_index += 1
            changed = True
        if changed and episode.controller is not None:
            episode.controller.set_setpoints(*self.setpoints)

    def _record(self, episode: Episode) -> None:
        roll, pitch = self.roll_pitch_rad
        sp = self.setpoints_in_force
        t = episode.tick * episode.control_period_s
        x, y = float(self.position_m[0]), float(self.position_m[1])
        on_ground = bool(self.body_contacts)
        if self.keep_trace:
            self.trace.append(t, roll, pitch, self.height_m, sp, self.feet_in_contact, (x, y),
                              on_ground)
        self.running.add(t, roll - sp[1], pitch - sp[2], self.height_m - sp[0],
                         self.feet_in_contact, x, y,
                         abs(roll) > FALL_TILT_RAD or abs(pitch) > FALL_TILT_RAD or on_ground)

    def step_info(self, time_s: float, metrics: dict[str, Any],
                  clipped_actions: int) -> dict[str, Any]:
        """The env's per-step ``info`` after :meth:`after_step` (the env card's Info): the
        reward terms, then the period's state; ``time_s`` [s], ``metrics`` (SPEC §5 so far)
        and ``clipped_actions`` are the caller's."""
        return {
            **self.reward_info,
            "time_s": time_s,
            "roll_rad": self.roll_pitch_rad[0],
            "pitch_rad": self.roll_pitch_rad[1],
            "height_m": self.height_m,
            "setpoints": self.setpoints_in_force,
            "base_position_m": self.position_m.copy(),
            "velocity_along_command_m_s": self.velocity_along_command_m_s,
            "feet_in_contact": self.feet_in_contact,
            "body_contacts": self.body_contacts,
            "energy_j": self.energy_j,
            "fell": self.fell,
            "crossed": self.crossed,
            "ground_truth": self.state.ground_truth,
            "metrics": metrics,
            "clipped_actions": clipped_actions,
        }

    # ------------------------------------------------------------------ metrics
    def episode_metrics(self, episode: Episode) -> dict[str, Any]:
        """SPEC §5 over the episode, the steps, whether the field was crossed and, for a step
        test, its characterisation (§6.3.1, :mod:`hexapod_gym.metrics.steps`)."""
        out: dict[str, Any] = dict(self.trace.summary() if self.keep_trace
                                   else self.running.metrics())
        out["steps"] = episode.tick
        out["crossed"] = bool(self.finish_x_m is not None and self.position_m[0] >= self.finish_x_m)
        out.update(self.step_metrics())
        return out

    def step_metrics(self) -> dict[str, Any]:
        """Characterisation of the completed steps of a one-axis step schedule, ``step_``
        prefixed (rise time, overshoot, steady-state error, cross-axis disturbance; the
        height is the proprioceptive estimate, roll and pitch the state source's), and
        ``step_responses``: each step in display units (mm or deg)."""
        if self.step_schedule is None:
            return {}
        a = self.trace.arrays()
        steps = characterise_steps(
            self.step_schedule, a["t_s"],
            {"height": a["height_m"], "roll": a["roll_rad"], "pitch": a["pitch_rad"]},
            {"height": a["height_setpoint_m"], "roll": a["roll_setpoint_rad"],
             "pitch": a["pitch_setpoint_rad"]})
        if not steps:
            return {}
        scale = 1e3 if self.step_schedule.axis == "height" else 180.0 / math.pi
        out: dict[str, Any] = {f"step_{k}": v for k, v in summarise_steps(steps).items()}
        out["step_responses"] = [
            {"t_s": s.t_step_s, "step": (s.setpoint - s.setpoint_before) * scale,
             "rise_time_s": s.rise_time_s, "overshoot": s.overshoot,
             "steady_state_error": s.steady_state_error * scale} for s in steps]
        return out
