"""``PhantomXPosture-v0``: the simulated PhantomX MK-II and the Tikam (2018) posture controller as
a Gymnasium environment - a thin front-end on the episode core.

The robot (a servo backend with the Figure 7.4 controller and its residual hook), the arena
(the terrain) and the task (:class:`~hexapod_gym.episode.tasks.PostureTask`: setpoints,
reward terms, termination, metrics) are the pieces of :mod:`hexapod_gym.episode`; the
experiment comes from its registry (:mod:`hexapod_gym.episode.experiments`). One config
(:class:`~hexapod_gym.envs.config.EnvConfig`) says what to build, :func:`hexapod_gym.envs.
build.build` builds it; this class, after Gymnasium's ``ant_v5``, holds the spaces and turns
actions into the episode's control periods and its state into observations and ``info``.
"""

from __future__ import annotations

import math
import time
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.posture_controller import (
    ControllerDiagnostics,
    PostureController,
    foot_z_residual,
)
from hexapod_gym.envs import actions, render
from hexapod_gym.envs.build import action_size, build
from hexapod_gym.envs.config import EnvConfig
from hexapod_gym.episode.backends import BACKENDS
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.observation import GYRO_RANGE_RAD_S, HALF_TICK_RANGE
from hexapod_gym.episode.rewards import RewardWeights

__all__ = ["BACKENDS", "GYRO_RANGE_RAD_S", "HALF_TICK_RANGE", "PhantomXPostureEnv",
           "RewardWeights"]

#: Re-exported: the clip warning's cadence (:mod:`hexapod_gym.envs.actions`) and the render
#: modes that work here (:mod:`hexapod_gym.envs.render`).
CLIP_WARN_EVERY = actions.CLIP_WARN_EVERY
render_modes_here = render.render_modes_here


class PhantomXPostureEnv(gym.Env):
    """The PhantomX MK-II on uneven terrain, with the dissertation's posture controller inside.

    Defaults: the headline experiment of Tikam (2018) §7.3, ``task="walk_table_e1"`` - walking
    forward at full speed (0.082 m/s) with the walking parameter set (Tables 7.1-7.4) from the
    flat platform at x = -0.7 m across the Table E.1 block field; 20 s (2000 control periods of
    10 ms); truncated at the time limit or once {B} is 0.25 m past the field's far edge. The env
    owns its time limit (``episode_seconds``): ``gym.make`` adds no TimeLimit of its own.

    Action (``docs/ENV_CARD.md``, "Action"): ``control_mode="residual"`` (default), (6,) in
    [-1, 1], one per leg (RR, RM, RF, LR, LM, LF): the classical controller
    (:class:`~hexapod_gym.control.PostureController`, ``controller_mode`` "compensated" or
    "uncompensated") runs inside every 10 ms and ``residual_limit_m * action`` (default +-1 cm)
    is added to its foot z references after the leg force controllers, before IK.
    ``control_mode="servo"``, (18,) in [-1, 1]: the 18 goal positions, the real robot's own
    interface (tick = rint((a + 1) * 511.5)); :meth:`classical_policy` is the controller as a
    policy. Out-of-range actions are clipped and counted (``info["clipped_actions"]``, a
    warning at the first and every ``CLIP_WARN_EVERY``-th clipped step); NaN, inf, complex,
    non-numeric and wrongly shaped actions raise ValueError.

    Observation: a float32 Box, every entry clipped to its bound; ``observation_slices`` names
    the slices (the card's generated "Observation" table: what the robot measures, what the
    task asks for, the height estimate of eq 5.19 / 7.1, the gait phase).

    Reward: the terms of :mod:`hexapod_gym.episode.rewards` with a non-zero weight
    (``reward_weights``), each in ``info["reward_<term>"]`` (the card's "Reward" table).

    Termination: ``terminated`` on a fall (|roll| or |pitch| > 30 deg, or the body on the
    terrain); ``truncated`` at the episode length or once a block field is crossed.

    Info: the reward terms and the period's state (:meth:`~hexapod_gym.episode.tasks.
    PostureTask.step_info`; the card's "Info"); the last step's ``episode_metrics``. ``reset``
    returns the seeds, terrain, the domain randomisation draws, ``backend``, ``ground_truth``.
    Reset options: ``terrain_seed`` (a random terrain's seed), ``ladder_level`` (a ladder
    terrain's level for this episode: a curriculum's, :mod:`hexapod_gym.envs.curriculum`).

    Backends: ``"sim"`` (PyBullet, the default) and ``"mujoco"`` simulate, with ground truth;
    ``"emulated"`` and ``"real"`` are the real robot's stack (the card's "Backends": what the
    reward reads there, and why ``hexapod-gym rollout``, not the env, is the safety layer).

    Options: every keyword argument is a field of :class:`~hexapod_gym.envs.config.EnvConfig`,
    which documents and validates them (``PhantomXPostureEnv(config=EnvConfig(...))`` or
    ``gym.make("PhantomXPosture-v0", **fields)``).

    Deterministic: the same ``reset(seed=s)`` gives the same episode. Without domain
    randomisation the backend is seeded with ``s`` itself, so the zero-action residual
    episode equals ``PostureController`` run directly on ``SimBackend(env.sim_config,
    env.terrain, seed=s)``; with it, the backend seed is drawn from ``np_random`` first, then
    the randomised parameters, then the terrain seed
    (:meth:`~hexapod_gym.envs.build.EnvEpisodes.draw`).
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
        if config.render_mode == "human" and "human" not in render_modes_here():
            raise RuntimeError("render_mode='human' opens a PyBullet GUI window and needs a "
                               "display; use render_mode='rgb_array' headless")
        self._episodes = episodes = build(config)
        self.config = cfg = config
        self.plan = plan = episodes.plan
        # The config's and the plan's values, under the names callers read.
        self.experiment, self.task, self.task_options = plan.experiment, plan.experiment.name, (
            plan.task_options)
        self.backend_name, self.hil_mode, self.render_mode = cfg.backend, cfg.hil_mode, (
            cfg.render_mode)
        self.control_mode, self.controller_mode = cfg.control_mode, cfg.controller_mode
        self.force_source = cfg.force_source
        self.force_source_options = dict(cfg.force_source_options)
        self.residual_limit_m = cfg.residual_limit_m
        self.render_width, self.render_height = cfg.render_width, cfg.render_height
        self.camera_distance_m = cfg.camera_distance_m
        self.privileged_observations = cfg.privileged_observations
        self.reward_weights, self.domain_randomization = cfg.reward_weights, (
            cfg.domain_randomization)
        self.controller_params, self.command = plan.params, plan.command
        self._command_array = self.command.as_array()
        self.setpoint_schedule = plan.setpoint_schedule
        self.terrain_name, self.terrain_seed = plan.terrain_name, plan.terrain_seed
        self.terrain_seeds = plan.terrain_seeds
        self.start_xy_m, self.start_yaw_rad = plan.start_xy_m, plan.start_yaw_rad
        self.base_sim_config = self.sim_config = plan.base_sim_config
        self.control_period_s = self.dt = self.base_sim_config.control_period_s
        self.episode_steps = plan.episode_steps
        self.episode_seconds = self.episode_steps * self.control_period_s
        self.real_config = plan.real_config
        # This env's own metadata: a frame per control period, and only the render modes that
        # work here (gymnasium's check_env makes the env in each one it lists).
        fps = 1.0 / self.dt
        self.metadata = {**type(self).metadata,
                         "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 else fps,
                         "render_modes": render_modes_here(cfg.backend)}

        # --- spaces and the episode's pieces (the backend is opened at the first reset)
        self._obs, self._task, self._slot = episodes.observation, episodes.task, episodes.slot
        self.action_space = spaces.Box(-1.0, 1.0, (action_size(cfg.control_mode),),
                                       dtype=np.float32)
        self.observation_slices: dict[str, slice] = self._obs.slices
        self.observation_space = self._obs.space()
        self.backend = None
        self.terrain = None
        self._episode: Episode | None = None
        self._closed = False
        self._needs_reset = True
        self._last_obs: np.ndarray | None = None
        self._pacer = render.Pacer(self.dt)
        self.clipped_actions = 0
        self.episode_index = -1
        self.elapsed_steps = 0

    # ------------------------------------------------------------------ public helpers
    @property
    def controller(self) -> PostureController | None:
        """The posture controller the episodes run (None in servo mode); a vector env may
        give each robot its view of one batch controller."""
        return self._episodes.controller

    @controller.setter
    def controller(self, controller: PostureController | None) -> None:
        self._episodes.controller = controller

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

    ticks_to_action = staticmethod(actions.ticks_to_action)
    action_to_ticks = staticmethod(actions.action_to_ticks)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self._closed:
            raise RuntimeError("environment is closed: make a new one")
        self._episode, draw = self._episodes.open(self.np_random, seed, dict(options or {}))
        self.backend, self.terrain = self._episode.backend, self._episodes.terrain
        self.sim_config = draw.sim_config
        self.episode_index += 1
        self.elapsed_steps = 0
        self.clipped_actions = 0
        self._needs_reset = False
        self._wall_start = time.perf_counter()
        obs = self._observe(None)
        info = {"task": self.task, "terrain": self._episodes.terrain_name,
                "terrain_seed": draw.terrain_seed, "backend_seed": draw.backend_seed,
                "domain_randomization": draw.drawn, "time_s": 0.0,
                "backend": self.backend_name, "ground_truth": self._task.state.ground_truth}
        if self.render_mode == "human":
            self._follow_camera()
        return obs, info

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
        ep = self._episode
        assert ep is not None
        self._task.action = a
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
        info = task.step_info(ep.tick * self.dt, task.running.metrics(), self.clipped_actions)
        if terminated or truncated:
            self._needs_reset = True
            info["episode_metrics"] = self._episode_metrics()
        if self.render_mode == "human":
            self._follow_camera()
            self._pacer.wait()
        return obs, float(task.get_reward(ep)), terminated, truncated, info

    def _check_action(self, action, count: bool = False) -> np.ndarray:
        """The action checked and clipped (:func:`~hexapod_gym.envs.actions.check_action`);
        with ``count`` (the env's own step) a clipped one is counted and warned about."""
        a, out_of_range = actions.check_action(action, self.action_space.shape,
                                               self.control_mode)
        if out_of_range is not None and count:
            self.clipped_actions += 1
            actions.warn_clipped(self.clipped_actions, out_of_range, self.elapsed_steps + 1,
                                 self.episode_index)
        return a

    # ------------------------------------------------------------------ observation, metrics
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

    # ------------------------------------------------------------------ rendering, close
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode= to make")
            return None
        if self.backend is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "human":
            self._follow_camera()
            return None
        return render.rgb_array(self.backend, self.backend_name, self._task.position_m,
                                self.camera_distance_m, self.start_yaw_rad, self.render_width,
                                self.render_height)

    def _follow_camera(self) -> None:
        render.follow_camera(self.backend, self.backend_name, self._task.position_m,
                             self.camera_distance_m, self.start_yaw_rad)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._episodes.close()
        self.backend = None

    def __repr__(self) -> str:
        return (f"PhantomXPostureEnv(task={self.task!r}, terrain={self.terrain_name!r}, "
                f"control_mode={self.control_mode!r}, controller_mode={self.controller_mode!r})")
