"""Every option of ``PhantomXPosture-v0`` in one frozen, self-validating config.

:class:`EnvConfig` holds the env's options (Gymnasium ant_v5's keyword arguments, MuJoCo
Playground's one config object): each is checked once, here, when the config is made, and
:meth:`EnvConfig.from_kwargs` is how ``gym.make("PhantomXPosture-v0", **kwargs)`` and
``PhantomXPostureEnv(**kwargs)`` reach it. What needs the experiment (its episode options, its
default parameter set, terrain, command and schedule) is resolved by the env from the config.

Numpy only: no engine here.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.params import GAITS, PostureParams
from hexapod_gym.envs.randomization import DomainRandomization
from hexapod_gym.episode.backends import BACKENDS, HIL_MODES, SIM_BACKENDS
from hexapod_gym.episode.experiments import get_experiment
from hexapod_gym.episode.force_source import ESTIMATED_SOURCES, check_force_source
from hexapod_gym.episode.observation import MAX_OBSERVATION_HISTORY
from hexapod_gym.episode.rewards import RewardWeights
from hexapod_gym.terrain.base import Terrain
from hexapod_gym.terrain.registry import TERRAINS
from hexapod_gym.terrain.seeds import parse_seeds

__all__ = ["EPISODE_OPTIONS", "MAX_RESIDUAL_LIMIT_M", "RENDER_MODES", "EnvConfig"]

#: Experiment options that shape the episodic form (the others belong to the scenario form or
#: have env keyword arguments of their own).
EPISODE_OPTIONS = ("hold_s", "lead_s", "max_offset", "first_offset", "increment",
                   "duration_s", "rest_s")
#: Largest ``residual_limit_m`` [m]: the standing controller's own foot z authority, the
#: +-5 cm saturation on Δz of §6.1.4.1 (``standing_params().leg.z_upper_m / z_lower_m``). A
#: larger residual would move a foot further from its nominal stance height than the classical
#: controller itself may (the walking set allows only -2 cm below it, §7.3.2), so out of the
#: band of foot positions the controller and its IK are used in.
MAX_RESIDUAL_LIMIT_M = 0.05
#: The render modes of the env class (the env's own metadata lists those that work here).
RENDER_MODES = ("human", "rgb_array")
#: Options of an estimated force source (``force_source_options``).
FORCE_SOURCE_OPTIONS = ("filter_hz", "weight_calibration", "back_emf")


def _flag(name: str, value: Any) -> bool:
    """A keyword that must be a bool (a string "False" is truthy: refuse it)."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _number(name: str, value: Any, low: float | None = None, *, strict: bool = True) -> float:
    """A keyword that must be a finite real number (above ``low``, or at least it when not
    ``strict``)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer,
                                                                      np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (low is not None and (v <= low if strict else v < low)):
        bound = "" if low is None else f" and {'>' if strict else '>='} {low:g}"
        raise ValueError(f"{name} must be finite{bound}, got {value!r}")
    return v


def _integer(name: str, value: Any, low: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    return int(value)


def _max_episode_steps(value: Any) -> int | None:
    """``max_episode_steps``: a positive integer (control periods) or None."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < 1:
        raise ValueError(f"max_episode_steps must be a positive integer (control periods) or "
                         f"None, got {value!r}")
    return int(value)


@dataclass(frozen=True)
class EnvConfig:
    """The options of :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv`.

    task: an experiment of :mod:`hexapod_gym.episode.experiments` ("walk_table_e1",
        "walk_flat", "walk_random_blocks", "height_step", "roll_step", "pitch_step",
        "rocks", "rocks_height_step", "balance_board", "stand"); it gives the parameter set,
        terrain, command, setpoint schedule and length.
    task_options: options of the experiment that shape its episode (:data:`EPISODE_OPTIONS`):
        ``hold_s``, ``lead_s``, ``max_offset``, ``first_offset``, ``increment`` (step tests),
        ``duration_s`` (stand, rocks), ``rest_s`` (balance board); e.g.
        ``{"hold_s": 1.75, "lead_s": 0.75}``.
    terrain: "flat", "table_e1", "random_blocks", "rocks", "balance_board" (any name of
        :data:`hexapod_gym.terrain.registry.TERRAINS`: block fields are SPX 45 foam, the
        dissertation's, and ``<name>_rigid`` the rigid boxes), or a :class:`Terrain`; None = the
        task's.
    terrain_seed: seed of "random_blocks" / "rocks" (default 0) when no pool is drawn from; an
        error with any other terrain.
    terrain_seeds: a pool of terrain seeds to draw one from per episode - a list, a range or a
        string like "0-9999,20000" (:func:`~hexapod_gym.terrain.seeds.parse_seeds`); e.g.
        training seeds; evaluate on disjoint ones such as
        ``randomization.VALIDATION_TERRAIN_SEEDS``. With domain randomisation on and no pool,
        ``TRAIN_TERRAIN_SEEDS`` ([0, 10000)). ``reset(options={"terrain_seed": s})`` picks one
        explicitly.
    command: (vx [m/s], vy [m/s], yaw rate [rad/s]); None = the task's.
    episode_seconds: episode length [s]; None = the task's (walks 20 s, step tests their
        schedule's duration, the balance board its profile's 26.1 s, stand and rocks 10 s).
    max_episode_steps: the episode length in control periods instead (a positive integer or
        None; not together with ``episode_seconds``). ``gym.make`` keeps a
        ``max_episode_steps`` of its own for Gymnasium's TimeLimit wrapper and never passes it
        on (there -1 means no wrapper, Gymnasium's convention, and the env's own limit still
        ends the episode); the constructor and ``gym.make_vec``'s vector entry point pass it
        here.
    setpoint_schedule: [(t_s, h_m, roll_rad, pitch_rad), ...] from t on; None = the task's.
    control_mode: "residual" or "servo". controller_mode: "compensated" or "uncompensated".
    controller_params: a PostureParams, "standing"/"walking", or a tuned classical policy
        (a name under ``baselines/`` such as "classical_tuned", or a folder / params.json of
        ``hexapod-gym tune``: its set for the task's mode); None = the task's set.
    gait: the gait engine, "tripod" (the dissertation's hexapod_ros tripod), "ripple", "wave"
        or "tetrapod" (phase gaits, §8.3.1, :class:`~hexapod_gym.control.gait.PhaseGait`);
        None = the parameter set's (tripod). Sets ``controller_params.gait.gait``; the force
        distribution stays the set's (for 4-5 stance legs the dissertation's rule uses all six;
        ``distribution__method="general"`` in the parameter set uses the stance legs).
    residual_limit_m: bound of the foot z residual [m] (default 0.01), in (0, 0.05]: at most
        the standing controller's own +-5 cm foot z saturation (§6.1.4.1,
        :data:`MAX_RESIDUAL_LIMIT_M`).
    sensor_noise: False gives noiseless sensors (SimConfig.noiseless()); domain randomisation's
        noise and bias draws replace the configured values.
    domain_randomization: False (default), True (default ranges) or a
        :class:`DomainRandomization` / dict of its fields (coerced to a DomainRandomization or
        None here).
    sim_config: base SimConfig (the env sets the initial pose and gui); TypeError for
        anything else.
    start_xy_m, start_yaw_rad: initial pose; None = (-0.7, 0) on block fields, else (0, 0).
        The start must lie on the terrain (:meth:`Terrain.extent_xy_m`: the 2.4 m x 1.2 m
        platform of a block field, a heightfield's grid, the balance board), or within
        +-10 m of the origin on an infinite plane; ValueError naming the extent otherwise.
    finish_x_m: x of {B} at which a walking run has crossed; "auto" = 0.25 m past a block
        field, None = never.
    reward_weights: RewardWeights or dict (coerced to RewardWeights here).
    privileged_observations: append ground truth.
    privileged_plant: append the episode's plant parameters (``plant_parameters``, the last
        slice: command latency, compliance, friction, payload, ...), for an asymmetric critic
        (:mod:`hexapod_gym.rl.asymmetric`); simulated backends only.
    observation_history: append the last k control periods' readings and the actions applied
        after them (0 = none, at most 20; the observation's ``history_*`` slices): the memory
        from which a memoryless policy can infer the plant's command latency and compliance.
    render_mode: None, "rgb_array" (ER_TINY_RENDERER, works headless) or "human" (PyBullet
        GUI, paced to real time). render_width, render_height [px], camera_distance_m.
    backend: "sim" (PyBullet), "mujoco", "emulated" or "real" (the env's Backends).
        backend_config: the robot's YAML (emulated, real). hil_mode: "lockstep" or
        "realtime" (emulated).
    force_source: where the controller's foot forces come from
        (:mod:`hexapod_gym.episode.force_source`): "sensor" (the 3-axis foot sensors, the
        default), "sensor_z" (their z axis only; the controller uses only z, so the same
        episode), "estimated_load" (no foot sensors: the servos' Present Load through the leg
        Jacobians) or "estimated_position" (no foot sensors: goal minus present position
        through the AX-12A compliance law). ValueError for another value.
    force_source_options: for an estimated source: ``filter_hz`` (first-order low-pass of the
        estimate [Hz], default none), ``weight_calibration`` (scale to the robot's weight at
        the first, standing reading, default False) and ``back_emf`` (subtract the motors'
        back-EMF, speed from the present ticks, default True).
    keep_trace: keep every period's posture sample for the episode metrics (True), or only the
        running metrics so memory stays flat on long episodes (False); None = True up to 10
        min and for step tests. The step characterisation needs the trace.

    Bad values raise TypeError or ValueError naming the option; numbers come back as floats,
    flags as bools, ``terrain_seeds`` as a tuple, ``start_xy_m`` as a pair of floats.
    """

    task: str = "walk_table_e1"
    task_options: Mapping[str, Any] | None = None
    terrain: str | Terrain | None = None
    terrain_seed: int | None = None
    terrain_seeds: Sequence[int] | str | None = None
    command: Sequence[float] | None = None
    episode_seconds: float | None = None
    max_episode_steps: int | None = None
    setpoint_schedule: Sequence[Sequence[float]] | None = None
    control_mode: str = "residual"
    controller_mode: str = "compensated"
    controller_params: PostureParams | str | os.PathLike | None = None
    gait: str | None = None
    residual_limit_m: float = 0.01
    sensor_noise: bool = True
    domain_randomization: bool | DomainRandomization | Mapping[str, Any] | None = False
    sim_config: SimConfig | None = None
    start_xy_m: Sequence[float] | None = None
    start_yaw_rad: float = 0.0
    finish_x_m: float | str | None = "auto"
    reward_weights: RewardWeights | Mapping[str, float] | None = None
    privileged_observations: bool = False
    privileged_plant: bool = False
    observation_history: int = 0
    render_mode: str | None = None
    render_width: int = 320
    render_height: int = 240
    camera_distance_m: float = 0.9
    backend: str = "sim"
    backend_config: Any = None
    hil_mode: str = "lockstep"
    keep_trace: bool | None = None
    force_source: str = "sensor"
    force_source_options: Mapping[str, Any] | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        check_force_source(self.force_source)
        fs_opts = dict(self.force_source_options or {})
        bad_fs = sorted(set(fs_opts) - set(FORCE_SOURCE_OPTIONS))
        if bad_fs or (fs_opts and self.force_source not in ESTIMATED_SOURCES):
            raise ValueError(f"force_source_options {sorted(fs_opts)}: only filter_hz, "
                             f"weight_calibration and back_emf, and only with an estimated "
                             f"force_source {ESTIMATED_SOURCES}")
        put(self, "force_source_options", fs_opts)
        try:
            get_experiment(self.task)
        except ValueError as exc:
            raise ValueError(f"task={self.task!r}: {exc}") from None
        if self.task_options is not None and not isinstance(self.task_options, Mapping):
            raise TypeError(f"task_options must be a dict, got "
                            f"{type(self.task_options).__name__}")
        bad = sorted(set(self.task_options or {}) - set(EPISODE_OPTIONS))
        if bad:
            raise ValueError(f"task_options {bad} do not shape the episode of {self.task!r}; "
                             f"the env takes {list(EPISODE_OPTIONS)} (the rest belong to the "
                             f"scenario form, python -m hexapod_gym.scenarios, or have env "
                             f"keyword arguments)")
        backend = self.backend
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend in SIM_BACKENDS and self.backend_config is not None:
            raise ValueError("backend_config is the robot's YAML for backend='emulated' or "
                             "'real'; backend='sim' takes sim_config")
        if self.hil_mode not in HIL_MODES:
            raise ValueError(f"hil_mode must be 'lockstep' or 'realtime', got "
                             f"{self.hil_mode!r}")
        if self.control_mode not in ("residual", "servo"):
            raise ValueError(f"control_mode must be 'residual' or 'servo', got "
                             f"{self.control_mode!r}")
        if self.controller_mode not in ("compensated", "uncompensated"):
            raise ValueError(f"controller_mode must be 'compensated' or 'uncompensated', "
                             f"got {self.controller_mode!r}")
        if self.render_mode is not None and self.render_mode not in RENDER_MODES:
            raise ValueError(f"render_mode must be None or one of {list(RENDER_MODES)}, got "
                             f"{self.render_mode!r}")
        limit = _number("residual_limit_m", self.residual_limit_m, 0.0)
        if limit > MAX_RESIDUAL_LIMIT_M:
            raise ValueError(f"residual_limit_m must be <= {MAX_RESIDUAL_LIMIT_M} m (the "
                             f"standing controller's +-5 cm foot z saturation, §6.1.4.1), "
                             f"got {self.residual_limit_m!r}")
        put(self, "residual_limit_m", limit)
        put(self, "max_episode_steps", _max_episode_steps(self.max_episode_steps))
        if self.max_episode_steps is not None and self.episode_seconds is not None:
            raise ValueError(f"give episode_seconds ({self.episode_seconds!r}) or "
                             f"max_episode_steps ({self.max_episode_steps}), not both")
        if self.episode_seconds is not None:
            put(self, "episode_seconds", _number("episode_seconds", self.episode_seconds, 0.0))
        if self.sim_config is not None and not isinstance(self.sim_config, SimConfig):
            raise TypeError(f"sim_config must be a SimConfig (hexapod_gym.backends.config."
                            f"SimConfig) or None, got {self.sim_config!r:.80}")
        put(self, "render_width", _integer("render_width", self.render_width, 1))
        put(self, "render_height", _integer("render_height", self.render_height, 1))
        put(self, "camera_distance_m", _number("camera_distance_m", self.camera_distance_m,
                                               0.0))
        put(self, "privileged_observations",
            _flag("privileged_observations", self.privileged_observations))
        put(self, "privileged_plant", _flag("privileged_plant", self.privileged_plant))
        put(self, "observation_history", _integer("observation_history",
                                                  self.observation_history, 0))
        if self.observation_history > MAX_OBSERVATION_HISTORY:
            raise ValueError(f"observation_history must be at most {MAX_OBSERVATION_HISTORY} "
                             f"control periods, got {self.observation_history}")
        put(self, "sensor_noise", _flag("sensor_noise", self.sensor_noise))
        put(self, "reward_weights", RewardWeights.coerce(self.reward_weights))
        put(self, "domain_randomization", DomainRandomization.coerce(self.domain_randomization))
        if backend == "mujoco" and self.render_mode == "human":
            raise ValueError("render_mode='human' is PyBullet's GUI window; backend='mujoco' "
                             "renders with render_mode='rgb_array'")
        if backend not in SIM_BACKENDS:
            for what, asked in (("rendering (render_mode)", self.render_mode is not None),
                                ("domain randomisation", self.domain_randomization is not None),
                                ("privileged observations", self.privileged_observations),
                                ("the plant parameters (privileged_plant)",
                                 self.privileged_plant)):
                if asked:
                    raise ValueError(f"{what} needs the simulator: only with backend='sim', "
                                     f"not backend={backend!r}")
        if self.gait is not None and self.gait not in GAITS:
            raise ValueError(f"gait must be one of {GAITS} or None, got {self.gait!r}")
        if not isinstance(self.terrain, Terrain) and self.terrain is not None \
                and self.terrain not in TERRAINS:
            raise ValueError(f"terrain must be one of {TERRAINS} or a Terrain, got "
                             f"{self.terrain!r}")
        if self.terrain_seed is not None:
            put(self, "terrain_seed", _integer("terrain_seed", self.terrain_seed, 0))
        if self.terrain_seeds is not None:
            try:
                put(self, "terrain_seeds", tuple(parse_seeds(self.terrain_seeds)))
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"terrain_seeds: {exc}") from None
        if self.start_xy_m is not None:
            try:
                start = tuple(_number("start_xy_m", v) for v in self.start_xy_m)
            except TypeError:
                raise TypeError(f"start_xy_m must be 2 finite numbers, got "
                                f"{self.start_xy_m!r}") from None
            if len(start) != 2:
                raise ValueError(f"start_xy_m must be 2 finite numbers, got "
                                 f"{self.start_xy_m!r}")
            put(self, "start_xy_m", start)
        put(self, "start_yaw_rad", _number("start_yaw_rad", self.start_yaw_rad))
        f = self.finish_x_m
        if not (f is None or f == "auto" or (isinstance(f, (int, float)) and math.isfinite(f))):
            raise ValueError(f"finish_x_m must be a number, 'auto' or None, got {f!r}")
        if self.keep_trace is not None and not isinstance(self.keep_trace, bool):
            raise TypeError(f"keep_trace must be True, False or None, got {self.keep_trace!r}")

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> EnvConfig:
        """The config of the keyword arguments ``gym.make`` or the constructor got; TypeError
        naming an unknown one (with the options there are)."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(kwargs) - known)
        if unknown:
            raise TypeError(f"PhantomXPostureEnv got unexpected keyword argument(s) {unknown}; "
                            f"its options: {', '.join(sorted(known))}")
        return cls(**kwargs)
