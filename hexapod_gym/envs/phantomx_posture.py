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
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.gait import GaitCommand, make_gait
from hexapod_gym.control.params import GAITS, PostureParams, replace_nested
from hexapod_gym.control.params_io import named_params
from hexapod_gym.control.posture_controller import (
    ControllerDiagnostics,
    PostureController,
    foot_z_residual,
)
from hexapod_gym.envs.randomization import TRAIN_TERRAIN_SEEDS, DomainRandomization
from hexapod_gym.episode.backends import BACKENDS, SIM_BACKENDS, BackendSlot
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.experiments import get_experiment
from hexapod_gym.episode.force_source import (
    ESTIMATED_SOURCES,
    check_force_source,
    make_force_source,
)
from hexapod_gym.episode.observation import GYRO_RANGE_RAD_S, HALF_TICK_RANGE, ObservationBuilder
from hexapod_gym.episode.rewards import RewardFunction, RewardWeights
from hexapod_gym.episode.schedules import StepSchedule
from hexapod_gym.episode.tasks import PostureTask, validate_command, validate_schedule
from hexapod_gym.robot import geometry
from hexapod_gym.terrain.base import Terrain
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.registry import BLOCK_FIELDS, SEEDED_TERRAINS, TERRAINS, make_terrain
from hexapod_gym.terrain.seeds import parse_seeds

__all__ = ["BACKENDS", "GYRO_RANGE_RAD_S", "HALF_TICK_RANGE", "PhantomXPostureEnv",
           "RewardWeights"]

#: How far past the block field's far edge {B} must get to have crossed it [m]: the rear feet
#: stand 0.22 m behind {B} (geometry.initial_foot_positions_body).
CROSSED_MARGIN_M = 0.25
#: Start of the walking runs on a block field: on the flat platform before the field [m].
BLOCK_FIELD_START_XY_M = (-0.7, 0.0)
#: Episodes up to this long keep their per-period trace by default (``keep_trace=None``); longer
#: ones keep only the running metrics, so that memory stays flat [s].
TRACE_LIMIT_S = 600.0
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
#: Out-of-range actions are clipped and counted; the warning comes at the first clipped step
#: of an episode and then at every this-many-th (with the count so far).
CLIP_WARN_EVERY = 100
#: A start on a terrain whose ground is an infinite plane (flat, rocks, steps) must lie within
#: this distance of the origin in x and y [m]: the bound of the privileged ``base_position``
#: observation (``episode/observation.py``: +-10 m), beyond which the position saturates.
UNBOUNDED_START_LIMIT_M = 10.0


def render_modes_here(backend: str = "sim") -> list[str]:
    """The render modes of ``backend`` that work in this process: "rgb_array" on the
    simulators (an offscreen camera), "human" only on PyBullet ("sim") where a GUI window can
    open (on Linux: DISPLAY or WAYLAND_DISPLAY set); none on the robot backends."""
    if backend not in SIM_BACKENDS:
        return []
    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return ["rgb_array"] if headless or backend != "sim" else ["human", "rgb_array"]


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


def _max_episode_steps(value: Any) -> int | None:
    """``max_episode_steps``: a positive integer (control periods) or None."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
            or value < 1:
        raise ValueError(f"max_episode_steps must be a positive integer (control periods) or "
                         f"None, got {value!r}")
    return int(value)


def _integer(name: str, value: Any, low: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if value < low:
        raise ValueError(f"{name} must be >= {low}, got {value}")
    return int(value)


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

    Why foot z: it is the last signal before the servos, so an action acts on the next servo
    period through one leg's IK, with a local, monotonic and immediate effect (lower a foot and
    that corner rises), which gives the shortest credit assignment. A force-setpoint residual
    acts only through the leg force PI (walking K_P = 2e-4 m/N: 10 N moves the foot 2 mm at
    once, the rest by integration), is wound back by the compliance feedback in swing, is cut
    by the [-5, 45] N setpoint limits and does nothing in the uncompensated mode; a VMC wrench
    residual has only 3 DOF, updates at 20 Hz and is reshaped
    by the distribution's tripod/fallback cases. z corrections work on top of either controller
    mode, can place a foot on a block the gait does not know about, and are bounded in metres:
    +-1 cm is the terrain's height step (whole cm) and well inside the walking z saturation
    (+8 / -2 cm) and tracking-error limit (1.5 cm), so a policy cannot drive the legs far from
    where the classical controller keeps them. A zero action passes no residual at all
    (``delta_z_residual_m=None``), so it reproduces the classical controller bit for bit.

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

    Backends
    --------
    ``backend="sim"`` (default): the :class:`SimBackend`; everything above, with simulator
    ground truth (``info["ground_truth"]`` True).

    ``backend="mujoco"``: the same simulated robot in MuJoCo (:class:`~hexapod_gym.backends.
    mujoco_backend.MujocoBackend`, the optional ``mujoco`` extra; same SimConfig, terrains,
    ground truth and randomisation; rendering rgb_array only).

    ``backend="emulated"``: the real robot's stack - :class:`~hexapod_gym.real.backend.
    RealBackend`, dynamixel-sdk and the IMU/DAQ drivers - over the pty emulators driven by the
    simulator (:class:`~hexapod_gym.real.hil.HilRig`, ``hil_mode`` "lockstep" (default: the
    simulator advances per step) or "realtime"); a fresh rig per episode, seeded like the sim
    backend. ``backend="real"``: the robot of ``backend_config`` (a YAML path or
    :class:`~hexapod_gym.real.config.RealConfig`; None: the shipped example); the file is read
    in the constructor (ConfigError naming it), the devices are opened at the first reset
    (BusError / ImuError / OptoForceError naming the missing port); ``reset`` cannot move the
    real robot anywhere, it restarts its clock. The emulated backend reads the same config
    (its ports are replaced by the emulators').

    On both there is no simulator ground truth (``info["ground_truth"]`` False): roll, pitch
    and yaw for the reward, the fall test, ``info`` and the metrics are the IMU's; height is the
    FK estimate (as on the sim); the position is unknown - ``base_position_m`` holds the start
    x, y and the estimated height, so the progress reward, velocity and distances are 0 and
    the crossing truncation is off; the body contact is unknown (``body_contacts`` None, a fall
    is the tilt test alone); the energy is unknown (``energy_j`` None, the energy term 0).
    Rendering, domain randomisation and privileged observations need the simulator and raise
    ValueError with another backend. ``sim_config``, ``sensor_noise`` and the terrain describe
    the simulator (behind the emulators); on the real robot they only set the task.

    ``backend="real"`` is for evaluation rollouts of a policy through the env's interface. The
    env is not a safety layer: it writes the goals as they come from the first step, with no
    pre-flight check, stand-up, slew limit, tilt cut-off or sit-down (and does not switch the
    torque on itself); closing it switches the torque off. The safe way to run on hardware is
    ``hexapod-gym rollout --backend real --policy classical|MODEL`` (:mod:`hexapod_gym.rollout.
    run`), which does all of that and runs trained models through the same observation.

    Keyword arguments
    -----------------
    task: an experiment of :mod:`hexapod_gym.episode.experiments` ("walk_table_e1",
        "walk_flat", "walk_random_blocks", "height_step", "roll_step", "pitch_step",
        "rocks", "rocks_height_step", "balance_board", "stand"); it gives the parameter set,
        terrain, command, setpoint schedule and length.
    task_options: options of the experiment that shape its episode: ``hold_s``, ``lead_s``,
        ``max_offset``, ``first_offset``, ``increment`` (step tests), ``duration_s`` (stand,
        rocks), ``rest_s`` (balance board); e.g. ``{"hold_s": 1.75, "lead_s": 0.75}``.
    terrain: "flat", "table_e1", "random_blocks", "rocks", "balance_board" (any name of
        :data:`hexapod_gym.terrain.registry.TERRAINS`: block fields are SPX 45 foam, the
        dissertation's, and ``<name>_rigid`` the rigid boxes), or a :class:`Terrain`; None = the
        task's.
    terrain_seed: seed of "random_blocks" / "rocks" (default 0) when no pool is drawn from; an
        error with any other terrain.
    terrain_seeds: a pool of terrain seeds to draw one from per episode - a list, a range or a
        string like "0-9999,20000" (:func:`~hexapod_gym.terrain.seeds.parse_seeds`); e.g.
        training seeds; evaluate on disjoint ones such as ``randomization.VALIDATION_TERRAIN_SEEDS``. With domain
        randomisation on and no pool, ``TRAIN_TERRAIN_SEEDS`` ([0, 10000)). ``reset(options=
        {"terrain_seed": s})`` picks one explicitly.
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
        ``MAX_RESIDUAL_LIMIT_M``).
    sensor_noise: False gives noiseless sensors (SimConfig.noiseless()); domain randomisation's
        noise and bias draws replace the configured values.
    domain_randomization: False (default), True (default ranges) or a
        :class:`DomainRandomization` / dict of its fields.
    sim_config: base SimConfig (the env sets the initial pose and gui); TypeError for
        anything else.
    start_xy_m, start_yaw_rad: initial pose; None = (-0.7, 0) on block fields, else (0, 0).
        The start must lie on the terrain (:meth:`Terrain.extent_xy_m`: the 2.4 m x 1.2 m
        platform of a block field, a heightfield's grid, the balance board), or within
        +-10 m of the origin on an infinite plane; ValueError naming the extent otherwise.
    finish_x_m: x of {B} at which a walking run has crossed; "auto" = 0.25 m past a block
        field, None = never.
    reward_weights: RewardWeights or dict. privileged_observations: append ground truth.
    render_mode: None, "rgb_array" (ER_TINY_RENDERER, works headless) or "human" (PyBullet
        GUI, paced to real time). render_width, render_height [px], camera_distance_m.
    backend: "sim" (PyBullet), "mujoco", "emulated" or "real" (see Backends). backend_config:
        the robot's YAML (emulated, real). hil_mode: "lockstep" or "realtime" (emulated).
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

    Deterministic: the same ``reset(seed=s)`` gives the same episode. Without domain
    randomisation the backend is seeded with ``s`` itself, so the zero-action residual
    episode equals ``PostureController`` run directly on ``SimBackend(env.sim_config,
    env.terrain, seed=s)``; with it, the backend seed is drawn from ``np_random`` first, then
    the randomised parameters, then the terrain seed.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"],
                                          "render_fps": 100}

    def __init__(
        self,
        task: str = "walk_table_e1",
        *,
        task_options: Mapping[str, Any] | None = None,
        terrain: str | Terrain | None = None,
        terrain_seed: int | None = None,
        terrain_seeds: Sequence[int] | None = None,
        command: Sequence[float] | None = None,
        episode_seconds: float | None = None,
        max_episode_steps: int | None = None,
        setpoint_schedule: Sequence[Sequence[float]] | None = None,
        control_mode: str = "residual",
        controller_mode: str = "compensated",
        controller_params: PostureParams | str | None = None,
        gait: str | None = None,
        residual_limit_m: float = 0.01,
        sensor_noise: bool = True,
        domain_randomization: bool | DomainRandomization | Mapping[str, Any] = False,
        sim_config: SimConfig | None = None,
        start_xy_m: Sequence[float] | None = None,
        start_yaw_rad: float = 0.0,
        finish_x_m: float | str | None = "auto",
        reward_weights: RewardWeights | Mapping[str, float] | None = None,
        privileged_observations: bool = False,
        render_mode: str | None = None,
        render_width: int = 320,
        render_height: int = 240,
        camera_distance_m: float = 0.9,
        backend: str = "sim",
        backend_config: Any = None,
        hil_mode: str = "lockstep",
        keep_trace: bool | None = None,
        force_source: str = "sensor",
        force_source_options: Mapping[str, Any] | None = None,
    ) -> None:
        super().__init__()
        self.force_source = check_force_source(force_source)
        fs_opts = dict(force_source_options or {})
        bad_fs = sorted(set(fs_opts) - {"filter_hz", "weight_calibration", "back_emf"})
        if bad_fs or (fs_opts and force_source not in ESTIMATED_SOURCES):
            raise ValueError(f"force_source_options {sorted(fs_opts)}: only filter_hz, "
                             f"weight_calibration and back_emf, and only with an estimated "
                             f"force_source {ESTIMATED_SOURCES}")
        self.force_source_options = fs_opts
        try:
            experiment = get_experiment(task)
        except ValueError as exc:
            raise ValueError(f"task={task!r}: {exc}") from None
        self.task = experiment.name
        self.experiment = experiment
        if task_options is not None and not isinstance(task_options, Mapping):
            raise TypeError(f"task_options must be a dict, got {type(task_options).__name__}")
        bad = sorted(set(task_options or {}) - set(EPISODE_OPTIONS))
        if bad:
            raise ValueError(f"task_options {bad} do not shape the episode of {self.task!r}; "
                             f"the env takes {list(EPISODE_OPTIONS)} (the rest belong to the "
                             f"scenario form, python -m hexapod_gym.scenarios, or have env "
                             f"keyword arguments)")
        self.task_options = experiment.resolve(dict(task_options or {}))
        spec = experiment.episodic
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend in SIM_BACKENDS and backend_config is not None:
            raise ValueError("backend_config is the robot's YAML for backend='emulated' or "
                             "'real'; backend='sim' takes sim_config")
        if hil_mode not in ("lockstep", "realtime"):
            raise ValueError(f"hil_mode must be 'lockstep' or 'realtime', got {hil_mode!r}")
        self.backend_name = backend
        self.hil_mode = hil_mode
        if control_mode not in ("residual", "servo"):
            raise ValueError(f"control_mode must be 'residual' or 'servo', got {control_mode!r}")
        if controller_mode not in ("compensated", "uncompensated"):
            raise ValueError(f"controller_mode must be 'compensated' or 'uncompensated', "
                             f"got {controller_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of "
                             f"{self.metadata['render_modes']}, got {render_mode!r}")
        if render_mode == "human" and "human" not in render_modes_here():
            raise RuntimeError("render_mode='human' opens a PyBullet GUI window and needs a "
                               "display; use render_mode='rgb_array' headless")
        self.control_mode = control_mode
        self.controller_mode = controller_mode
        self.residual_limit_m = _number("residual_limit_m", residual_limit_m, 0.0)
        if self.residual_limit_m > MAX_RESIDUAL_LIMIT_M:
            raise ValueError(f"residual_limit_m must be <= {MAX_RESIDUAL_LIMIT_M} m (the "
                             f"standing controller's +-5 cm foot z saturation, §6.1.4.1), "
                             f"got {residual_limit_m!r}")
        max_episode_steps = _max_episode_steps(max_episode_steps)
        if max_episode_steps is not None and episode_seconds is not None:
            raise ValueError(f"give episode_seconds ({episode_seconds!r}) or max_episode_steps "
                             f"({max_episode_steps}), not both")
        if sim_config is not None and not isinstance(sim_config, SimConfig):
            raise TypeError(f"sim_config must be a SimConfig (hexapod_gym.backends.sim."
                            f"SimConfig) or None, got {sim_config!r:.80}")
        self.render_mode = render_mode
        self.render_width = _integer("render_width", render_width, 1)
        self.render_height = _integer("render_height", render_height, 1)
        self.camera_distance_m = _number("camera_distance_m", camera_distance_m, 0.0)
        self.privileged_observations = _flag("privileged_observations", privileged_observations)
        sensor_noise = _flag("sensor_noise", sensor_noise)
        self.reward_weights = RewardWeights.coerce(reward_weights)
        self.domain_randomization = DomainRandomization.coerce(domain_randomization)
        if backend == "mujoco" and render_mode == "human":
            raise ValueError("render_mode='human' is PyBullet's GUI window; backend='mujoco' "
                             "renders with render_mode='rgb_array'")
        if backend not in SIM_BACKENDS:
            for what, asked in (("rendering (render_mode)", render_mode is not None),
                                ("domain randomisation", self.domain_randomization is not None),
                                ("privileged observations", self.privileged_observations)):
                if asked:
                    raise ValueError(f"{what} needs the simulator: only with backend='sim', "
                                     f"not backend={backend!r}")

        # --- controller parameters, command, schedule
        if controller_params is None:
            controller_params = spec.params
        if isinstance(controller_params, (str, os.PathLike)):
            # a mode's own set, or the task mode's set of a tuned policy (params.json)
            params = named_params(controller_params, spec.params)
        else:
            params = controller_params
        if not isinstance(params, PostureParams):
            raise TypeError(f"controller_params must be a PostureParams, 'standing'/'walking' or "
                            f"a tuned policy's name or folder, got {controller_params!r}")
        if gait is not None:
            if gait not in GAITS:
                raise ValueError(f"gait must be one of {GAITS} or None, got {gait!r}")
            if gait != params.gait.gait:
                params = replace_nested(params, gait__gait=gait)
        self.controller_params = params
        self.command = GaitCommand(*validate_command(
            spec.command if command is None else command))
        self._command_array = self.command.as_array()
        nominal = (params.setpoints.height_m, params.setpoints.roll_rad, params.setpoints.pitch_rad)
        validate_schedule([(0.0, *nominal)])
        if setpoint_schedule is None:
            step_schedule = experiment.step_schedule(self.task_options)
            entries = [] if step_schedule is None else step_schedule.entries(nominal)
        else:
            try:
                entries = validate_schedule(setpoint_schedule)
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"setpoint_schedule: {exc}") from None
            step_schedule = None  # derived below, once the episode length is known
        self.setpoint_schedule = validate_schedule(entries)

        # --- terrain and start pose
        if isinstance(terrain, Terrain):
            self.terrain_name = type(terrain).__name__
            self._fixed_terrain: Terrain | None = terrain
        else:
            name = spec.terrain if terrain is None else terrain
            if name not in TERRAINS:
                raise ValueError(f"terrain must be one of {TERRAINS} or a Terrain, got {name!r}")
            self.terrain_name = name
            self._fixed_terrain = None
        self._random_terrain = self.terrain_name in SEEDED_TERRAINS
        if terrain_seed is not None and not self._random_terrain:
            raise ValueError(f"terrain_seed applies to the seeded terrains {SEEDED_TERRAINS}, "
                             f"not terrain {self.terrain_name!r}")
        self.terrain_seed = 0 if terrain_seed is None else _integer("terrain_seed", terrain_seed, 0)
        if terrain_seeds is not None:
            try:
                terrain_seeds = parse_seeds(terrain_seeds)
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"terrain_seeds: {exc}") from None
        elif self.domain_randomization is not None and self.domain_randomization.terrain_seed:
            terrain_seeds = TRAIN_TERRAIN_SEEDS  # type: ignore[assignment]
        self.terrain_seeds = terrain_seeds if self._random_terrain else None
        block_field = self.terrain_name in BLOCK_FIELDS or isinstance(terrain, BlockField)
        if start_xy_m is None:
            start_xy_m = BLOCK_FIELD_START_XY_M if block_field else (0.0, 0.0)
        try:
            start = tuple(_number("start_xy_m", v) for v in start_xy_m)
        except TypeError:
            raise TypeError(f"start_xy_m must be 2 finite numbers, got {start_xy_m!r}") from None
        if len(start) != 2:
            raise ValueError(f"start_xy_m must be 2 finite numbers, got {start_xy_m!r}")
        self.start_xy_m = start
        self.start_yaw_rad = _number("start_yaw_rad", start_yaw_rad)
        self._check_start(terrain_seeds)

        # --- simulator configuration
        base_cfg = sim_config if sim_config is not None else SimConfig()
        if not sensor_noise:
            base_cfg = base_cfg.noiseless()
        self.base_sim_config = replace(
            base_cfg,
            initial_body_height_gait_m=params.gait.body_height_m,
            initial_xy_m=start,
            initial_yaw_rad=self.start_yaw_rad,
            gui=render_mode == "human",
        )
        self.sim_config = self.base_sim_config
        self.control_period_s = self.base_sim_config.control_period_s
        self.dt = self.control_period_s
        # This env's own metadata: a frame per control period, and only the render modes that
        # work here (gymnasium's check_env makes the env in each one it lists).
        fps = 1.0 / self.dt
        self.metadata = {**type(self).metadata,
                         "render_fps": round(fps) if abs(fps - round(fps)) < 1e-9 else fps,
                         "render_modes": render_modes_here(backend)}
        if max_episode_steps is not None:
            seconds = max_episode_steps * self.control_period_s
        elif episode_seconds is None:
            seconds = experiment.episode_seconds(self.task_options)
        else:
            seconds = _number("episode_seconds", episode_seconds, 0.0)
        if seconds < self.control_period_s - 1e-12:
            raise ValueError(f"episode_seconds={seconds:g} is shorter than one control period "
                             f"({self.control_period_s:g} s)")
        self.episode_steps = max(1, round(seconds / self.control_period_s))
        self.episode_seconds = self.episode_steps * self.control_period_s
        if setpoint_schedule is not None and entries and entries[-1][0] < self.episode_seconds:
            step_schedule = StepSchedule.from_entries(entries, nominal, self.episode_seconds)
        self._step_schedule = step_schedule
        self._finish_arg = finish_x_m
        if not (finish_x_m is None or finish_x_m == "auto" or (
                isinstance(finish_x_m, (int, float)) and math.isfinite(finish_x_m))):
            raise ValueError(f"finish_x_m must be a number, 'auto' or None, got {finish_x_m!r}")

        # --- robot configuration of the emulated / real backend (read now: a missing or bad
        # file is an error at construction; the devices are opened at the first reset)
        self.real_config = None
        if backend not in SIM_BACKENDS:
            from hexapod_gym.real.config import RealConfig, load_config

            self.real_config = (backend_config if isinstance(backend_config, RealConfig)
                                else load_config(backend_config))
            if abs(self.real_config.control_period_s - self.control_period_s) > 1e-12:
                raise ValueError(
                    f"{self.real_config.source}: control_period_s "
                    f"{self.real_config.control_period_s} differs from the env's "
                    f"{self.control_period_s} s (sim_config.control_period_s)")

        # --- spaces
        n_act = geometry.N_LEGS if control_mode == "residual" else geometry.N_SERVOS
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)
        self._obs = ObservationBuilder(control_mode, params,
                                       force_range_n=self.base_sim_config.foot_force.range_n,
                                       privileged=self.privileged_observations)
        self.observation_slices: dict[str, slice] = self._obs.slices
        self.observation_space = self._obs.space()

        # --- the episode's pieces (the backend is opened at the first reset)
        self._slot = BackendSlot(backend, self.real_config, hil_mode)
        self.backend = None
        self.terrain: Terrain | None = None
        self.controller: PostureController | None = (
            PostureController(params, controller_mode, self.control_period_s)
            if control_mode == "residual" else None)
        ref_gait = (make_gait(params.gait, params.distribution.stance_threshold_m)
                    if control_mode == "servo" else None)
        if keep_trace is None:
            keep_trace = step_schedule is not None or self.episode_seconds <= TRACE_LIMIT_S
        if not isinstance(keep_trace, bool):
            raise TypeError(f"keep_trace must be True, False or None, got {keep_trace!r}")
        self._task = PostureTask(params, self.command, self.setpoint_schedule, step_schedule,
                                 self._obs, RewardFunction(self.reward_weights),
                                 self.episode_steps, ref_gait, keep_trace)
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
    def _check_start(self, terrain_seeds: Sequence[int] | None) -> None:
        """ValueError when ``start_xy_m`` is off the terrain (its :meth:`Terrain.extent_xy_m`;
        +-UNBOUNDED_START_LIMIT_M on an infinite plane). The extent does not depend on the
        seed: one description (the first seed the env would use) tells."""
        seed = self.terrain_seed if not terrain_seeds else int(terrain_seeds[0])
        extent = self._make_terrain(seed).extent_xy_m()
        x, y = self.start_xy_m
        if extent is None:
            lim = UNBOUNDED_START_LIMIT_M
            if abs(x) > lim or abs(y) > lim:
                raise ValueError(
                    f"start_xy_m {self.start_xy_m} is off the terrain {self.terrain_name!r}: "
                    f"its ground is an infinite plane, and a start must lie within +-{lim:g} m "
                    f"of the origin (the base_position observation's bound)")
            return
        (x0, x1), (y0, y1) = extent
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise ValueError(
                f"start_xy_m {self.start_xy_m} is off the terrain {self.terrain_name!r}: it "
                f"spans x in [{x0:g}, {x1:g}] m, y in [{y0:g}, {y1:g}] m")

    def _make_terrain(self, seed: int) -> Terrain:
        if self._fixed_terrain is not None:
            return self._fixed_terrain
        rest = self.task_options.get("rest_s")
        return make_terrain(
            self.terrain_name, seed, robot_xy_m=self.start_xy_m,
            robot_yaw_rad=self.start_yaw_rad,
            body_height_gait_m=self.controller_params.gait.body_height_m,
            board_rest_s=None if rest is None or rest == 1.0 else rest)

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
