"""What an :class:`~hexapod_gym.envs.config.EnvConfig` means once its experiment is known.

:func:`plan_env` resolves a config against its experiment (:mod:`hexapod_gym.episode.
experiments`): the episode options, the controller's parameter set, the command and setpoint
schedule, the terrain and start pose, the simulator configuration, the episode length and, on
the robot backends, the robot's config file. The env is built from the :class:`EnvPlan`;
errors that need the experiment (a schedule, a start off the terrain, an episode shorter than
one period) are raised here, naming the option.

Numpy only: no engine here (the terrain descriptions are numpy).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, replace
from typing import Any

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.gait import GaitCommand
from hexapod_gym.control.params import PostureParams, replace_nested
from hexapod_gym.control.params_io import named_params
from hexapod_gym.envs.config import EnvConfig
from hexapod_gym.envs.randomization import TRAIN_TERRAIN_SEEDS
from hexapod_gym.episode.backends import SIM_BACKENDS
from hexapod_gym.episode.experiments import Experiment, calibrated_params, get_experiment
from hexapod_gym.episode.schedules import StepSchedule
from hexapod_gym.episode.tasks import validate_command, validate_schedule
from hexapod_gym.terrain.base import Terrain
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.registry import BLOCK_FIELDS, SEEDED_TERRAINS, make_terrain

__all__ = ["BLOCK_FIELD_START_XY_M", "TRACE_LIMIT_S", "UNBOUNDED_START_LIMIT_M", "EnvPlan",
           "controller_params", "plan_env"]

#: Start of the walking runs on a block field: on the flat platform before the field [m].
BLOCK_FIELD_START_XY_M = (-0.7, 0.0)
#: Episodes up to this long keep their per-period trace by default (``keep_trace=None``); longer
#: ones keep only the running metrics, so that memory stays flat [s].
TRACE_LIMIT_S = 600.0
#: A start on a terrain whose ground is an infinite plane (flat, rocks, steps) must lie within
#: this distance of the origin in x and y [m]: the bound of the privileged ``base_position``
#: observation (``episode/observation.py``: +-10 m), beyond which the position saturates.
UNBOUNDED_START_LIMIT_M = 10.0


@dataclass(frozen=True)
class EnvPlan:
    """A config resolved against its experiment (units in the field names; see EnvConfig).

    experiment, task_options (resolved, with the experiment's defaults); params: the
    controller's parameter set (the gait applied; on a simulated backend the simulator's
    force-loop calibration too, ``SimConfig.force_loop``); command; setpoint_schedule: the validated
    [(t_s, h_m, roll_rad, pitch_rad), ...]; step_schedule: the step test's, or one derived from
    a given schedule that ends before the episode; terrain_name, fixed_terrain (a Terrain
    given as such), random_terrain (a seeded one), terrain_seed, terrain_seeds (the pool drawn
    from, None on a fixed terrain); start_xy_m, start_yaw_rad; base_sim_config (the initial
    pose and gui set); episode_steps; keep_trace; real_config (emulated / real backends).
    """

    experiment: Experiment
    task_options: dict[str, Any]
    params: PostureParams
    command: GaitCommand
    setpoint_schedule: list
    step_schedule: StepSchedule | None
    terrain_name: str
    fixed_terrain: Terrain | None
    random_terrain: bool
    terrain_seed: int
    terrain_seeds: list[int] | None
    start_xy_m: tuple[float, float]
    start_yaw_rad: float
    base_sim_config: SimConfig
    episode_steps: int
    keep_trace: bool
    real_config: Any

    def make_terrain(self, seed: int, name: str | None = None) -> Terrain:
        """The episode's terrain for terrain seed ``seed`` (the fixed one when given); ``name``:
        another registry terrain than the config's (a ladder level a curriculum picked)."""
        return _terrain(self.fixed_terrain, name or self.terrain_name, self.task_options, seed,
                        self.start_xy_m, self.start_yaw_rad, self.params)


def _terrain(fixed: Terrain | None, name: str, task_options: dict, seed: int,
             start_xy_m: tuple[float, float], start_yaw_rad: float,
             params: PostureParams) -> Terrain:
    if fixed is not None:
        return fixed
    rest = task_options.get("rest_s")
    return make_terrain(name, seed, robot_xy_m=start_xy_m, robot_yaw_rad=start_yaw_rad,
                        body_height_gait_m=params.gait.body_height_m,
                        board_rest_s=None if rest is None or rest == 1.0 else rest)


def _check_start(terrain: Terrain, name: str, start_xy_m: tuple[float, float]) -> None:
    """ValueError when ``start_xy_m`` is off ``terrain`` (its :meth:`Terrain.extent_xy_m`;
    +-UNBOUNDED_START_LIMIT_M on an infinite plane). The extent does not depend on the
    seed: one description (the first seed the env would use) tells."""
    extent = terrain.extent_xy_m()
    x, y = start_xy_m
    if extent is None:
        lim = UNBOUNDED_START_LIMIT_M
        if abs(x) > lim or abs(y) > lim:
            raise ValueError(
                f"start_xy_m {start_xy_m} is off the terrain {name!r}: "
                f"its ground is an infinite plane, and a start must lie within +-{lim:g} m "
                f"of the origin (the base_position observation's bound)")
        return
    (x0, x1), (y0, y1) = extent
    if not (x0 <= x <= x1 and y0 <= y <= y1):
        raise ValueError(
            f"start_xy_m {start_xy_m} is off the terrain {name!r}: it "
            f"spans x in [{x0:g}, {x1:g}] m, y in [{y0:g}, {y1:g}] m")


def controller_params(value: PostureParams | str | os.PathLike | None, mode: str,
                      gait: str | None = None) -> PostureParams:
    """The controller's parameter set of the env option ``controller_params``, resolved once
    (everything downstream - the controller, the observation, the task, the reference gait -
    takes the result): None, the experiment's ``mode`` set ("standing" / "walking", Tables
    7.1-7.4); a name or folder, what :func:`~hexapod_gym.control.params_io.named_params` says
    it is (the resolver of policy names, :func:`hexapod_gym.policies.resolve`, reads a tuned
    policy's gains through it too); a PostureParams as given. ``gait``: the gait applied on
    top (None: the set's own)."""
    given = mode if value is None else value
    params = named_params(given, mode) if isinstance(given, (str, os.PathLike)) else given
    if not isinstance(params, PostureParams):
        raise TypeError(f"controller_params must be a PostureParams, 'standing'/'walking' or "
                        f"a tuned policy's name or folder, got {value!r}")
    if gait is not None and gait != params.gait.gait:
        params = replace_nested(params, gait__gait=gait)
    return params


def plan_env(cfg: EnvConfig) -> EnvPlan:
    """Resolve ``cfg`` against its experiment (module docstring)."""
    experiment = get_experiment(cfg.task)
    task_options = experiment.resolve(dict(cfg.task_options or {}))
    spec = experiment.episodic

    # --- controller parameters, command, schedule
    params = controller_params(cfg.controller_params, spec.params, cfg.gait)
    command = GaitCommand(*validate_command(spec.command if cfg.command is None else cfg.command))
    nominal = (params.setpoints.height_m, params.setpoints.roll_rad, params.setpoints.pitch_rad)
    validate_schedule([(0.0, *nominal)])
    if cfg.setpoint_schedule is None:
        step_schedule = experiment.step_schedule(task_options)
        entries = [] if step_schedule is None else step_schedule.entries(nominal)
    else:
        try:
            entries = validate_schedule(cfg.setpoint_schedule)
        except (TypeError, ValueError) as exc:
            raise type(exc)(f"setpoint_schedule: {exc}") from None
        step_schedule = None  # derived below, once the episode length is known
    setpoint_schedule = validate_schedule(entries)

    # --- terrain and start pose
    terrain = cfg.terrain
    fixed = terrain if isinstance(terrain, Terrain) else None
    name = type(terrain).__name__ if fixed is not None else (
        spec.terrain if terrain is None else terrain)
    random_terrain = name in SEEDED_TERRAINS
    if cfg.terrain_seed is not None and not random_terrain:
        raise ValueError(f"terrain_seed applies to the seeded terrains {SEEDED_TERRAINS}, "
                         f"not terrain {name!r}")
    terrain_seed = 0 if cfg.terrain_seed is None else cfg.terrain_seed
    terrain_seeds = None if cfg.terrain_seeds is None else list(cfg.terrain_seeds)
    dr = cfg.domain_randomization
    if terrain_seeds is None and dr is not None and dr.terrain_seed:
        terrain_seeds = TRAIN_TERRAIN_SEEDS  # type: ignore[assignment]
    block_field = name in BLOCK_FIELDS or isinstance(terrain, BlockField)
    start = cfg.start_xy_m
    if start is None:
        start = BLOCK_FIELD_START_XY_M if block_field else (0.0, 0.0)
    first_seed = terrain_seed if not terrain_seeds else int(terrain_seeds[0])
    _check_start(_terrain(fixed, name, task_options, first_seed, start, cfg.start_yaw_rad,
                          params), name, start)

    # --- simulator configuration and the episode's length
    base_cfg = cfg.sim_config if cfg.sim_config is not None else SimConfig()
    if not cfg.sensor_noise:
        base_cfg = base_cfg.noiseless()
    base_sim_config = replace(base_cfg, initial_body_height_gait_m=params.gait.body_height_m,
                              initial_xy_m=start, initial_yaw_rad=cfg.start_yaw_rad,
                              gui=cfg.render_mode == "human")
    period = base_sim_config.control_period_s
    if cfg.max_episode_steps is not None:
        seconds = cfg.max_episode_steps * period
    elif cfg.episode_seconds is None:
        seconds = experiment.episode_seconds(task_options)
    else:
        seconds = cfg.episode_seconds
    if seconds < period - 1e-12:
        raise ValueError(f"episode_seconds={seconds:g} is shorter than one control period "
                         f"({period:g} s)")
    episode_steps = max(1, round(seconds / period))
    episode_seconds = episode_steps * period
    if cfg.setpoint_schedule is not None and entries and entries[-1][0] < episode_seconds:
        step_schedule = StepSchedule.from_entries(entries, nominal, episode_seconds)
    keep_trace = cfg.keep_trace
    if keep_trace is None:
        keep_trace = step_schedule is not None or episode_seconds <= TRACE_LIMIT_S

    # --- the simulator's force-loop calibration: simulated backends only (the robot's stack
    # runs the tables' gains)
    if cfg.backend in SIM_BACKENDS:
        params = calibrated_params(params, base_sim_config)

    # --- robot configuration of the emulated / real backend (read now: a missing or bad file
    # is an error at construction; the devices are opened at the first reset)
    real_config = None
    if cfg.backend not in SIM_BACKENDS:
        from hexapod_gym.real.config import RealConfig, load_config

        real_config = (cfg.backend_config if isinstance(cfg.backend_config, RealConfig)
                       else load_config(cfg.backend_config))
        if abs(real_config.control_period_s - period) > 1e-12:
            raise ValueError(
                f"{real_config.source}: control_period_s {real_config.control_period_s} "
                f"differs from the env's {period} s (sim_config.control_period_s)")
    return EnvPlan(experiment, task_options, params, command, setpoint_schedule, step_schedule,
                   name, fixed, random_terrain, terrain_seed,
                   terrain_seeds if random_terrain else None, start, cfg.start_yaw_rad,
                   base_sim_config, episode_steps, keep_trace, real_config)
