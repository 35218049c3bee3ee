"""One config in, the env's episodes out: the assembly behind ``PhantomXPosture-v0``.

:func:`build` turns an :class:`~hexapod_gym.envs.config.EnvConfig` into :class:`EnvEpisodes`:
the config resolved against its experiment (:func:`~hexapod_gym.envs.plan.plan_env`), the
observation layout, the controller (residual mode), the task
(:class:`~hexapod_gym.episode.tasks.PostureTask`) and the backend slot, each made once.
:meth:`EnvEpisodes.open` then starts one :class:`~hexapod_gym.episode.core.Episode` per reset:
it draws the episode's seeds and randomised plant in a fixed order, builds or reuses the
terrain, (re)opens the backend and begins the episode. The env
(:class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv`) is the Gymnasium front-end on
it: spaces, actions, observations and ``info``.

The config lives with the env (``envs``), so this assembly does too: the episode core it
assembles (``hexapod_gym.episode``) knows nothing of the env's options.

Numpy only: no engine until the first :meth:`~EnvEpisodes.open` opens the backend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.gait import make_gait
from hexapod_gym.control.posture_controller import PostureController
from hexapod_gym.envs.config import EnvConfig, _integer
from hexapod_gym.envs.plan import EnvPlan, plan_env
from hexapod_gym.episode.backends import BackendSlot
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.force_source import make_force_source
from hexapod_gym.episode.observation import ObservationBuilder
from hexapod_gym.episode.rewards import RewardFunction
from hexapod_gym.episode.tasks import PostureTask
from hexapod_gym.robot import geometry
from hexapod_gym.terrain.base import Terrain
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.ladder import N_LEVELS, check_level
from hexapod_gym.terrain.registry import LADDER_TERRAINS

__all__ = ["CROSSED_MARGIN_M", "RESET_OPTIONS", "EnvEpisodes", "ResetDraw", "build"]

#: The env's reset options: a terrain seed (random terrains), a ladder level (ladder terrains).
RESET_OPTIONS = ("terrain_seed", "ladder_level")

#: How far past the block field's far edge {B} must get to have crossed it [m]: the rear feet
#: stand 0.22 m behind {B} (geometry.initial_foot_positions_body).
CROSSED_MARGIN_M = 0.25


@dataclass(frozen=True)
class ResetDraw:
    """What one reset drew: the backend's seed, the episode's simulator configuration (the
    domain randomisation applied), the randomised parameters (``drawn``, name -> value) and
    the terrain seed (None on a fixed terrain) and the terrain's name (the config's, or the
    ladder level a ``ladder_level`` reset option picked)."""

    backend_seed: int
    sim_config: SimConfig
    drawn: dict[str, Any]
    terrain_seed: int | None
    terrain_name: str = ""


class EnvEpisodes:
    """The env's episodes of one config (module docstring); made by :func:`build`.

    plan: the config resolved (:class:`~hexapod_gym.envs.plan.EnvPlan`); observation: the
    layout; controller: the posture controller (None in servo mode); task: the episode's
    task; slot: the backend of the episodes; terrain, terrain_seed: the current episode's;
    sim_config: the current episode's simulator configuration.
    """

    def __init__(self, config: EnvConfig) -> None:
        self.config = cfg = config
        self.plan: EnvPlan = plan_env(cfg)
        plan = self.plan
        params = plan.params
        period = plan.base_sim_config.control_period_s
        self.observation = ObservationBuilder(
            cfg.control_mode, params, force_range_n=plan.base_sim_config.foot_force.range_n,
            privileged=cfg.privileged_observations, history=cfg.observation_history,
            plant=cfg.privileged_plant)
        self.controller = (PostureController(params, cfg.controller_mode, period)
                           if cfg.control_mode == "residual" else None)
        ref_gait = (make_gait(params.gait, params.distribution.stance_threshold_m)
                    if cfg.control_mode == "servo" else None)
        self.task = PostureTask(params, plan.command, plan.setpoint_schedule, plan.step_schedule,
                                self.observation, RewardFunction(cfg.reward_weights),
                                plan.episode_steps, ref_gait, plan.keep_trace)
        self.slot = BackendSlot(cfg.backend, plan.real_config, cfg.hil_mode)
        self.terrain: Terrain | None = None
        self.terrain_seed: int | None = None
        self.terrain_name = plan.terrain_name
        self.sim_config = plan.base_sim_config

    def draw(self, rng: np.random.Generator, seed: int | None,
             options: dict[str, Any]) -> ResetDraw:
        """The reset's draws, in a fixed order: the backend seed (``seed`` itself without
        domain randomisation, else from ``rng``), the randomised parameters, the terrain seed
        (``options["terrain_seed"]``, else one of the pool, else the config's). On a ladder
        terrain (``ladder_<level>``), ``options["ladder_level"]`` picks the episode's level
        instead of the config's (a curriculum's, :mod:`hexapod_gym.envs.curriculum`; no draw).
        ValueError on an unknown option, a terrain seed for a fixed terrain or a level off a
        ladder or out of its range."""
        unknown = set(options) - set(RESET_OPTIONS)
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; known: "
                             f"{list(RESET_OPTIONS)}")
        plan, dr = self.plan, self.config.domain_randomization
        if seed is not None and dr is None:
            backend_seed = int(seed)
        else:
            backend_seed = int(rng.integers(0, 2**31 - 1))
        cfg, drawn = (plan.base_sim_config, {}) if dr is None else dr.sample(
            rng, plan.base_sim_config)
        terrain_seed = None
        if plan.random_terrain:
            if "terrain_seed" in options:
                terrain_seed = _integer("options['terrain_seed']", options["terrain_seed"], 0)
            elif plan.terrain_seeds is not None:
                pool = plan.terrain_seeds
                terrain_seed = int(pool[int(rng.integers(0, len(pool)))])
            else:
                terrain_seed = plan.terrain_seed
        elif "terrain_seed" in options:
            raise ValueError(f"terrain_seed only applies to random terrains, not "
                             f"{plan.terrain_name!r}")
        name = plan.terrain_name
        if "ladder_level" in options:
            material = name.removesuffix("_rigid")
            if plan.fixed_terrain is not None or material not in LADDER_TERRAINS:
                raise ValueError(f"ladder_level only applies to a ladder terrain "
                                 f"(ladder_0 .. ladder_{N_LEVELS - 1}, or _rigid), not "
                                 f"{name!r}")
            name = (f"ladder_{check_level(options['ladder_level'])}"
                    + name[len(material):])
        return ResetDraw(backend_seed, cfg, drawn, terrain_seed, name)

    def open(self, rng: np.random.Generator, seed: int | None,
             options: dict[str, Any]) -> tuple[Episode, ResetDraw]:
        """A new episode, begun (:meth:`draw`, the terrain - rebuilt only when its seed
        changed -, the backend (re)opened on it, the task's state source and finish line, the
        force source): (episode, draw)."""
        d = self.draw(rng, seed, options)
        if self.terrain is None or d.terrain_seed != self.terrain_seed or \
                d.terrain_name != self.terrain_name:
            self.terrain = self.plan.make_terrain(
                d.terrain_seed if d.terrain_seed is not None else 0, d.terrain_name)
            self.terrain_seed, self.terrain_name = d.terrain_seed, d.terrain_name
        self.sim_config = d.sim_config
        if self.observation.plant:
            self.observation.set_plant(d.sim_config)
        backend, state = self.slot.open(d.sim_config, self.terrain, d.backend_seed,
                                        self.plan.start_xy_m)
        task = self.task
        task.state = state
        # Crossing is judged on the true position: sim only (the estimate has no x, y).
        task.finish_x_m = finish_x_m(self.config.finish_x_m, self.terrain) if (
            state.ground_truth) else None
        task.action = np.zeros(action_size(self.config.control_mode))
        cfg = self.config
        episode = Episode(backend, self.controller, task, self.plan.command,
                          force_source=make_force_source(cfg.force_source, backend,
                                                         **dict(cfg.force_source_options)))
        episode.begin()
        return episode, d

    def close(self) -> None:
        """Close the backend (and the emulated robot's rig)."""
        self.slot.close()


def finish_x_m(finish: Any, terrain: Terrain) -> float | None:
    """The x [m] past which the run has crossed its terrain: ``finish`` ("auto": the block
    field's far edge + :data:`CROSSED_MARGIN_M`, none elsewhere; None: none; else a number)."""
    if finish == "auto":
        return terrain.x_range_m[1] + CROSSED_MARGIN_M if isinstance(terrain, BlockField) else None
    return None if finish is None else float(finish)


def action_size(control_mode: str) -> int:
    """The action's length: one foot z residual per leg, or one goal per servo."""
    return geometry.N_LEGS if control_mode == "residual" else geometry.N_SERVOS


def build(config: EnvConfig) -> EnvEpisodes:
    """The env's episodes of ``config`` (module docstring)."""
    if not isinstance(config, EnvConfig):
        raise TypeError(f"config must be an EnvConfig, got {type(config).__name__}")
    return EnvEpisodes(config)
