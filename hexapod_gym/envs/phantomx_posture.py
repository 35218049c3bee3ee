"""``PhantomXPosture-v0``: the simulated PhantomX MK-II and the Tikam (2018) posture controller as
a Gymnasium environment - a thin front-end on the episode core.

The robot (a servo backend with the Figure 7.4 controller and its residual hook), the arena
(the terrain) and the task (:class:`~hexapod_gym.episode.tasks.PostureTask`: setpoints,
reward terms, termination, metrics) are the pieces of :mod:`hexapod_gym.episode`; the
experiment comes from its registry (:mod:`hexapod_gym.episode.experiments`). This class
follows Gymnasium's ``ant_v5``: one env, configured through constructor keyword arguments (all
reachable from ``gym.make``), every reward term in ``info``; it validates its configuration,
builds the spaces, and turns actions into the episode's control periods and its state into
observations and ``info``.
"""

from __future__ import annotations

import math
import os
import sys
import time
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.gait import make_gait
from hexapod_gym.control.posture_controller import (
    ControllerDiagnostics,
    PostureController,
    foot_z_residual,
)
from hexapod_gym.envs.config import EnvConfig, _integer
from hexapod_gym.envs.plan import plan_env
from hexapod_gym.episode.backends import BACKENDS, SIM_BACKENDS, BackendSlot
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.force_source import (
    make_force_source,
)
from hexapod_gym.episode.observation import GYRO_RANGE_RAD_S, HALF_TICK_RANGE, ObservationBuilder
from hexapod_gym.episode.rewards import RewardFunction, RewardWeights
from hexapod_gym.episode.tasks import PostureTask
from hexapod_gym.robot import geometry
from hexapod_gym.terrain.base import Terrain
from hexapod_gym.terrain.blocks import BlockField

__all__ = ["BACKENDS", "GYRO_RANGE_RAD_S", "HALF_TICK_RANGE", "PhantomXPostureEnv",
           "RewardWeights"]

#: How far past the block field's far edge {B} must get to have crossed it [m]: the rear feet
#: stand 0.22 m behind {B} (geometry.initial_foot_positions_body).
CROSSED_MARGIN_M = 0.25
#: Out-of-range actions are clipped and counted; the warning comes at the first clipped step
#: of an episode and then at every this-many-th (with the count so far).
CLIP_WARN_EVERY = 100


def render_modes_here(backend: str = "sim") -> list[str]:
    """The render modes of ``backend`` that work in this process: "rgb_array" on the
    simulators (an offscreen camera), "human" only on PyBullet ("sim") where a GUI window can
    open (on Linux: DISPLAY or WAYLAND_DISPLAY set); none on the robot backends."""
    if backend not in SIM_BACKENDS:
        return []
    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return ["rgb_array"] if headless or backend != "sim" else ["human", "rgb_array"]


class PhantomXPostureEnv(gym.Env):
    """The PhantomX MK-II on uneven terrain, with the dissertation's posture controller inside.

    Defaults: the headline experiment of Tikam (2018) §7.3, ``task="walk_table_e1"`` - walking
    forward at full speed (0.082 m/s) with the walking parameter set (Tables 7.1-7.4) from the
    flat platform at x = -0.7 m across the Table E.1 block field; 20 s (2000 control periods of
    10 ms); truncated at the time limit or once {B} is 0.25 m past the field's far edge. The env
    owns its time limit (``episode_seconds``): ``gym.make`` adds no TimeLimit of its own.

    Control modes
    -------------
    Actions outside [-1, 1] are clipped (the Gymnasium convention) and counted:
    ``info["clipped_actions"]`` is the number of steps of the episode so far whose action was
    clipped, ``info["episode_metrics"]["clipped_actions"]`` the episode's total. A warning
    (``gym.logger.warn``) names the first clipped step of each episode and then every
    ``CLIP_WARN_EVERY``-th (100) with the count so far. NaN, inf, complex, non-numeric and
    wrongly shaped actions raise ValueError.

    ``control_mode="residual"`` (default): the classical controller
    (:class:`~hexapod_gym.control.PostureController`, ``controller_mode`` "compensated" or
    "uncompensated") runs inside the env every 10 ms and the action corrects its foot z
    references: ``action`` (6,) in [-1, 1], one per leg (RR, RM, RF, LR, LM, LF), adds
    ``residual_limit_m * action`` (default +-1 cm) to z_r = z_d + Δz after the leg force
    controllers, before IK (the controller's ``delta_z_residual_m`` hook).

    Why foot z (and not a force-setpoint or VMC-wrench residual): ``docs/ENV_CARD.md``,
    "Why the residual acts on foot z".

    ``control_mode="servo"``: the action is the 18 goal positions, the real robot's own
    interface: ``action`` (18,) in [-1, 1], leg-major (coxa, femur, tibia), goal tick =
    rint((a + 1) * 511.5), i.e. 0..1023. No controller runs inside;
    :meth:`classical_policy` gives the classical controller as an obs -> action policy.

    Observation: a float32 Box, every entry clipped to its bound; ``observation_slices`` names
    the slices, :func:`hexapod_gym.episode.observation.observation_table` lists them (slice,
    size, content, bound; ``docs/ENV_CARD.md`` holds that table). The sensor slices are what
    the real robot measures (the backend's noisy 100 Hz samples); the command, setpoints and
    gait phase are what the task asks for at the next control period; the height estimate is
    eq 5.19 / 7.1 (mean -z of the feet in contact, all six for the standing set). The gait phase
    comes from the controller's gait engine (residual) or an identical reference gait engine
    (servo); the full-cycle phase is (k/N + tripod) / 2 with tripod 0 while RR, RF, LM swing.

    Reward: the sum of the terms of :mod:`hexapod_gym.episode.rewards` with a non-zero weight
    (``reward_weights``, :class:`RewardWeights`); each active term is in
    ``info["reward_<term>"]``; :func:`hexapod_gym.episode.rewards.reward_table` lists the terms
    with their values and default weights.

    Termination: ``terminated`` on a fall - |roll| or |pitch| > 30 deg (true attitude) or the
    body touching the terrain; ``truncated`` at the episode length or, on a block field, once
    the robot has crossed it (the run is over, the MDP is not: the platform continues).

    Info: ``reward_*``; the step's ``time_s``, true ``roll_rad``, ``pitch_rad``,
    ``base_position_m``, estimated ``height_m``, ``setpoints``, ``feet_in_contact``,
    ``body_contacts``, ``energy_j``, ``fell``, ``crossed``, ``ground_truth``,
    ``clipped_actions``; ``metrics`` (SPEC §5 over the episode so far: max/RMS roll and pitch,
    fraction within +-2 deg, height error RMS/max, feet in contact, fall, distance); on the
    last step ``episode_metrics`` (the :meth:`PostureTrace.summary`, step-test rise times and
    steady-state errors, the episode's ``clipped_actions`` and its simulated seconds per wall
    second). ``reset`` returns the seeds, terrain, the domain randomisation draws, ``backend``
    and ``ground_truth``.

    Backends: ``backend="sim"`` (PyBullet, the default) and ``"mujoco"`` are the simulated
    robot with its ground truth; ``"emulated"`` (the real robot's stack over pty emulators
    driven by the simulator) and ``"real"`` (the robot of ``backend_config``) have none: what
    the reward, the metrics and ``info`` read there, and why the env is no safety layer on
    hardware (``hexapod-gym rollout`` is), is in ``docs/ENV_CARD.md``, "Backends".

    Options: every keyword argument is a field of :class:`~hexapod_gym.envs.config.EnvConfig`,
    which documents and validates them (``PhantomXPostureEnv(config=EnvConfig(...))`` or
    ``gym.make("PhantomXPosture-v0", **fields)``).

    Deterministic: the same ``reset(seed=s)`` gives the same episode. Without domain
    randomisation the backend is seeded with ``s`` itself, so the zero-action residual
    episode equals ``PostureController`` run directly on ``SimBackend(env.sim_config,
    env.terrain, seed=s)``; with it, the backend seed is drawn from ``np_random`` first, then
    the randomised parameters, then the terrain seed.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"],
                                          "render_fps": 100}

    def __init__(self, task: str = "walk_table_e1", *, config: EnvConfig | None = None,
                 **options: Any) -> None:
        """``config``: an :class:`~hexapod_gym.envs.config.EnvConfig`, or its fields as
        keyword arguments (``task`` and ``**options``, what ``gym.make`` passes); not both."""
        super().__init__()
        if config is None:
            config = EnvConfig.from_kwargs(task=task, **options)
        elif options or task != EnvConfig.task:
            raise TypeError("give the env an EnvConfig (config=) or its options as keyword "
                            "arguments, not both")
        elif not isinstance(config, EnvConfig):
            raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
        self.config = cfg = config
        self.force_source = cfg.force_source
        self.force_source_options = dict(cfg.force_source_options)
        self.plan = plan = plan_env(cfg)  # what the config means with its experiment
        self.experiment = experiment = plan.experiment
        self.task = experiment.name
        self.task_options = plan.task_options
        backend, render_mode = cfg.backend, cfg.render_mode
        self.backend_name = backend
        self.hil_mode = cfg.hil_mode
        if render_mode == "human" and "human" not in render_modes_here():
            raise RuntimeError("render_mode='human' opens a PyBullet GUI window and needs a "
                               "display; use render_mode='rgb_array' headless")
        self.control_mode = control_mode = cfg.control_mode
        self.controller_mode = controller_mode = cfg.controller_mode
        self.residual_limit_m = cfg.residual_limit_m
        self.render_mode = render_mode
        self.render_width = cfg.render_width
        self.render_height = cfg.render_height
        self.camera_distance_m = cfg.camera_distance_m
        self.privileged_observations = cfg.privileged_observations
        self.reward_weights = cfg.reward_weights
        self.domain_randomization = cfg.domain_randomization

        self.controller_params = params = plan.params
        self.command = plan.command
        self._command_array = self.command.as_array()
        self.setpoint_schedule = plan.setpoint_schedule
        self.terrain_name = plan.terrain_name
        self._fixed_terrain: Terrain | None = plan.fixed_terrain
        self._random_terrain = plan.random_terrain
        self.terrain_seed = plan.terrain_seed
        self.terrain_seeds = plan.terrain_seeds
        self.start_xy_m = plan.start_xy_m
        self.start_yaw_rad = plan.start_yaw_rad
        self.base_sim_config = self.sim_config = plan.base_sim_config
        self.control_period_s = self.dt = self.base_sim_config.control_period_s
        # This env's own metadata: a frame per control period, and only the render modes that
        # work here (gymnasium's check_env makes the env in each one it lists).
        fps = 1.0 / self.dt
        self.metadata = {**type(self).metadata,
                         "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 else fps,
                         "render_modes": render_modes_here(backend)}
        self.episode_steps = plan.episode_steps
        self.episode_seconds = self.episode_steps * self.control_period_s
        self._step_schedule = step_schedule = plan.step_schedule
        self._finish_arg = cfg.finish_x_m
        self.real_config = plan.real_config

        # --- spaces
        n_act = geometry.N_LEGS if control_mode == "residual" else geometry.N_SERVOS
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)
        self._obs = ObservationBuilder(control_mode, params,
                                       force_range_n=self.base_sim_config.foot_force.range_n,
                                       privileged=self.privileged_observations)
        self.observation_slices: dict[str, slice] = self._obs.slices
        self.observation_space = self._obs.space()

        # --- the episode's pieces (the backend is opened at the first reset)
        self._slot = BackendSlot(backend, self.real_config, cfg.hil_mode)
        self.backend = None
        self.terrain: Terrain | None = None
        self.controller: PostureController | None = (
            PostureController(params, controller_mode, self.control_period_s)
            if control_mode == "residual" else None)
        ref_gait = (make_gait(params.gait, params.distribution.stance_threshold_m)
                    if control_mode == "servo" else None)
        self._task = PostureTask(params, self.command, self.setpoint_schedule, step_schedule,
                                 self._obs, RewardFunction(self.reward_weights),
                                 self.episode_steps, ref_gait, plan.keep_trace)
        self._episode: Episode | None = None
        self._closed = False
        self.clipped_actions = 0
        self.episode_index = -1
        self.elapsed_steps = 0
        self._needs_reset = True
        self._last_obs: np.ndarray | None = None
        self._current_terrain_seed: int | None = None

    # ------------------------------------------------------------------ public helpers
    @property
    def current_setpoints(self) -> tuple[float, float, float]:
        """(h_d [m], phi_d [rad], theta_d [rad]) for the next control period."""
        return self._task.setpoints

    @property
    def last_sensor_reading(self) -> tuple[np.ndarray, ImuReading, np.ndarray]:
        """Full-precision (present ticks, IMU reading, foot forces) behind the last observation."""
        if self._episode is None:
            raise RuntimeError("call reset() first")
        s = self._episode.sensors
        return s.present_ticks.copy(), s.imu, s.foot_forces_n.copy()

    @property
    def last_diagnostics(self) -> ControllerDiagnostics | None:
        """The controller's diagnostics of the last control period (residual mode)."""
        return None if self.controller is None else self.controller.diagnostics

    def classical_policy(self):
        """The classical controller as an obs -> action policy for this env.

        Residual mode: the zero action. Servo mode: a
        :class:`~hexapod_gym.envs.policies.ClassicalServoPolicy` that runs its own
        PostureController on this env's sensor readings.
        """
        from hexapod_gym.envs.policies import ClassicalServoPolicy, ZeroResidualPolicy

        if self.control_mode == "residual":
            return ZeroResidualPolicy(self.action_space.shape)
        return ClassicalServoPolicy(self)

    @staticmethod
    def ticks_to_action(ticks: np.ndarray) -> np.ndarray:
        """Servo-mode action (18,) float32 of goal ticks 0..1023 (exact inverse of the env's)."""
        return (np.asarray(ticks, dtype=float) / HALF_TICK_RANGE - 1.0).astype(np.float32)

    @staticmethod
    def action_to_ticks(action: np.ndarray) -> np.ndarray:
        """Goal ticks (18,) int64 of a servo-mode action in [-1, 1]."""
        a = np.asarray(action, dtype=float)
        return np.clip(np.rint((a + 1.0) * HALF_TICK_RANGE), geometry.MIN_TICK,
                       geometry.MAX_TICK).astype(
            np.int64)

    # ------------------------------------------------------------------ terrain
    def _make_terrain(self, seed: int) -> Terrain:
        return self.plan.make_terrain(seed)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self._closed:
            raise RuntimeError("environment is closed: make a new one")
        options = dict(options or {})
        unknown = set(options) - {"terrain_seed"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: ['terrain_seed']")
        dr = self.domain_randomization
        rng = self.np_random
        # Fixed draw order: backend seed, randomised parameters, terrain seed.
        if seed is not None and dr is None:
            backend_seed = int(seed)
        else:
            backend_seed = int(rng.integers(0, 2**31 - 1))
        drawn: dict[str, Any] = {}
        cfg = self.base_sim_config
        if dr is not None:
            cfg, drawn = dr.sample(rng, cfg)
        terrain_seed = None
        if self._random_terrain:
            if "terrain_seed" in options:
                terrain_seed = _integer("options['terrain_seed']", options["terrain_seed"], 0)
            elif self.terrain_seeds is not None:
                pool = self.terrain_seeds
                terrain_seed = int(pool[int(rng.integers(0, len(pool)))])
            else:
                terrain_seed = self.terrain_seed
        elif "terrain_seed" in options:
            raise ValueError(f"terrain_seed only applies to random terrains, not "
                             f"{self.terrain_name!r}")
        if self.terrain is None or terrain_seed != self._current_terrain_seed:
            self.terrain = self._make_terrain(terrain_seed if terrain_seed is not None else 0)
            self._current_terrain_seed = terrain_seed
        self.sim_config = cfg
        self.backend, state = self._slot.open(cfg, self.terrain, backend_seed, self.start_xy_m)
        task = self._task
        task.state = state
        # Crossing is judged on the true position: sim only (the estimate has no x, y).
        task.finish_x_m = self._resolve_finish_x() if state.ground_truth else None
        task.action = np.zeros(self.action_space.shape)
        self._episode = Episode(self.backend, self.controller, task, self.command,
                                force_source=make_force_source(
                                    self.force_source, self.backend, **self.force_source_options))
        self.episode_index += 1
        self.elapsed_steps = 0
        self.clipped_actions = 0
        self._needs_reset = False
        self._episode.begin()
        self._wall_start = time.perf_counter()
        obs = self._observe(None)
        info = {
            "task": self.task,
            "terrain": self.terrain_name,
            "terrain_seed": terrain_seed,
            "backend_seed": backend_seed,
            "domain_randomization": drawn,
            "time_s": 0.0,
            "backend": self.backend_name,
            "ground_truth": state.ground_truth,
        }
        if self.render_mode == "human":
            self._follow_camera()
        return obs, info

    def _resolve_finish_x(self) -> float | None:
        if self._finish_arg == "auto":
            if isinstance(self.terrain, BlockField):
                return self.terrain.x_range_m[1] + CROSSED_MARGIN_M
            return None
        return None if self._finish_arg is None else float(self._finish_arg)

    # ------------------------------------------------------------------ step
    def step(self, action):
        self._begin_period(action)
        self.backend.step()
        return self._end_period()

    def _begin_period(self, action, write: bool = True) -> np.ndarray:
        """:meth:`step` up to the backend's advance (the vector env advances N backends at
        once between this and :meth:`_end_period`); returns the period's goal ticks, written
        to the backend unless ``write`` is False (the vector env then writes all robots'
        goals in one call)."""
        if self._closed:
            raise RuntimeError("environment is closed: make a new one")
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (the episode has ended or not begun)")
        a = self._check_action(action, count=True)
        ep, task = self._episode, self._task
        assert ep is not None
        task.action = a
        if self.controller is not None:
            return ep.begin_period(delta_z_residual_m=foot_z_residual(a, self.residual_limit_m),
                                   write=write)
        return ep.begin_period(goal_ticks=self.action_to_ticks(a), write=write)

    def _end_period(self):
        """:meth:`step` after the backend's advance: the task's new state, the observation,
        reward, termination, truncation and info."""
        ep, task = self._episode, self._task
        ep.end_period()
        self.elapsed_steps = ep.tick
        terminated = bool(task.should_terminate_episode(ep))
        truncated = bool(task.should_truncate_episode(ep))
        obs = self._observe(ep.diagnostics)
        info = {
            **task.reward_info,
            "time_s": ep.tick * self.dt,
            "roll_rad": task.roll_pitch_rad[0],
            "pitch_rad": task.roll_pitch_rad[1],
            "height_m": task.height_m,
            "setpoints": task.setpoints_in_force,
            "base_position_m": task.position_m.copy(),
            "velocity_along_command_m_s": task.velocity_along_command_m_s,
            "feet_in_contact": task.feet_in_contact,
            "body_contacts": task.body_contacts,
            "energy_j": task.energy_j,
            "fell": task.fell,
            "crossed": task.crossed,
            "ground_truth": task.state.ground_truth,
            "metrics": task.running.metrics(),
            "clipped_actions": self.clipped_actions,
        }
        if terminated or truncated:
            self._needs_reset = True
            info["episode_metrics"] = self._episode_metrics()
        if self.render_mode == "human":
            self._follow_camera()
            self._pace()
        return obs, float(task.get_reward(ep)), terminated, truncated, info

    def _check_action(self, action, count: bool = False) -> np.ndarray:
        """The action as float (6,) / (18,): wrong shape, non-numbers, complex, NaN and inf
        raise ValueError; values outside [-1, 1] are clipped. With ``count`` (the env's own
        step) a clipped action is counted in ``info["clipped_actions"]`` (steps with a clipped
        action this episode) and warned about at the episode's first and every
        ``CLIP_WARN_EVERY``-th clipped step."""
        shape = self.action_space.shape
        a = np.asarray(action)
        if a.dtype.kind not in "biuf":
            raise ValueError(f"action must be numeric (real numbers) with shape {shape}, got dtype "
                             f"{a.dtype} ({action!r:.80})")
        a = a.astype(float)
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape} ({self.control_mode} mode), "
                             f"got {a.shape}")
        lo, hi = float(a.min()), float(a.max())  # NaN propagates into min/max
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"action contains NaN or inf: {a}")
        if lo < -1.0 or hi > 1.0:
            if count:
                self.clipped_actions += 1
                n = self.clipped_actions
                if n == 1 or n % CLIP_WARN_EVERY == 0:
                    gym.logger.warn(
                        f"action outside [-1, 1] (min {lo:g}, max {hi:g}) clipped: {n} clipped "
                        f"step(s) of {self.elapsed_steps + 1} in episode {self.episode_index} "
                        f"(warned at the first and every {CLIP_WARN_EVERY}th; "
                        f"info['clipped_actions'] counts them)")
            a = np.clip(a, -1.0, 1.0)
        return a

    # ------------------------------------------------------------------ observation, metrics
    @property
    def _pos(self) -> np.ndarray:
        return self._task.position_m

    def _observe(self, diag: ControllerDiagnostics | None) -> np.ndarray:
        priv = None
        task = self._task
        if self.privileged_observations:
            lin, ang = task.state.base_velocity()
            priv = (task.position_m, lin, ang, task.roll_pitch_rad)
        obs = self._obs.observe(self._command_array, task.setpoints, diag, priv)
        self._last_obs = obs
        return obs

    def _episode_metrics(self) -> dict[str, Any]:
        wall = time.perf_counter() - self._wall_start
        out = self._task.episode_metrics(self._episode)
        out["clipped_actions"] = self.clipped_actions
        out["sim_s_per_wall_s"] = self.elapsed_steps * self.dt / wall if wall > 0 else math.inf
        return out

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make")
            return None
        if self.backend is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "human":
            self._follow_camera()
            return None
        return self._rgb_array()

    def _camera_target(self) -> list[float]:
        pos = self._pos
        return [float(pos[0]), float(pos[1]), float(pos[2]) - 0.05]

    def _rgb_array(self) -> np.ndarray:
        if not hasattr(self.backend, "camera_rgb"):
            raise RuntimeError(f"backend {self.backend_name!r} has no camera (sim only)")
        return self.backend.camera_rgb(self._camera_target(), self.camera_distance_m,
                                       math.degrees(self.start_yaw_rad) + 35.0, -25.0,
                                       self.render_width, self.render_height)

    def _follow_camera(self) -> None:
        if not hasattr(self.backend, "follow_camera"):
            raise RuntimeError(f"backend {self.backend_name!r} has no GUI camera (sim only)")
        self.backend.follow_camera(self._camera_target(), self.camera_distance_m,
                                   math.degrees(self.start_yaw_rad) + 35.0, -25.0)

    def _pace(self) -> None:
        now = time.perf_counter()
        due = getattr(self, "_next_frame", now)
        if due > now:
            time.sleep(due - now)
        self._next_frame = max(due, now) + self.dt

    # ------------------------------------------------------------------ close
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._slot.close()
        self.backend = None

    def __repr__(self) -> str:
        return (f"PhantomXPostureEnv(task={self.task!r}, terrain={self.terrain_name!r}, "
                f"control_mode={self.control_mode!r}, controller_mode={self.controller_mode!r})")
