"""``PhantomXPosture-v0``: the simulated PhantomX MK-II and the Tikam (2018) posture controller as
a Gymnasium environment.

The layout follows dm_control's separation: the *robot* is a :class:`SimBackend` behind the
real robot's servo interface, the *arena* a terrain (:mod:`hexapod_gym.terrain`), the *task*
(:mod:`hexapod_gym.envs.tasks`) the command, setpoint schedule, reward and termination. The
class itself follows Gymnasium's ``ant_v5``: one env, configured through constructor keyword
arguments (all reachable from ``gym.make``), every reward term in ``info``. The same env runs on
the real robot's stack (``backend="emulated"`` / ``"real"``); the observation is built by
:mod:`~hexapod_gym.envs.observation` and the reward's view of the robot comes from a state
source (:mod:`~hexapod_gym.envs.state`): simulator truth or the robot's own estimates.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from hexapod_gym.backends.base import ImuReading, ServoBackend
from hexapod_gym.backends.sim import SimBackend, SimConfig
from hexapod_gym.control.gait import GaitCommand, TripodGait
from hexapod_gym.control.params import PostureParams, params_for
from hexapod_gym.control.posture_controller import ControllerDiagnostics, PostureController
from hexapod_gym.envs import tasks as T
from hexapod_gym.envs.observation import GYRO_RANGE_RAD_S, HALF_TICK_RANGE, ObservationBuilder
from hexapod_gym.envs.randomization import TRAIN_TERRAIN_SEEDS, DomainRandomization
from hexapod_gym.envs.state import RobotEstimate, SimTruth
from hexapod_gym.metrics import FALL_TILT_RAD, WITHIN_BAND_RAD, PostureTrace, step_response
from hexapod_gym.robot import geometry as g
from hexapod_gym.terrain.balance_board import BalanceBoard
from hexapod_gym.terrain.base import FlatTerrain, Terrain
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.rocks import RockTerrain

__all__ = ["BACKENDS", "GYRO_RANGE_RAD_S", "HALF_TICK_RANGE", "PhantomXPostureEnv",
           "RewardWeights"]

#: What ``backend=`` accepts: the simulator, the real backend over the simulator-driven
#: emulators (hardware in the loop), the real robot.
BACKENDS = ("sim", "emulated", "real")
#: How far past the block field's far edge {B} must get to have crossed it [m]: the rear feet
#: stand 0.22 m behind {B} (geometry.initial_foot_positions_body).
CROSSED_MARGIN_M = 0.25
#: Start of the walking runs on a block field: on the flat platform before the field [m].
BLOCK_FIELD_START_XY_M = (-0.7, 0.0)


@dataclass(frozen=True)
class RewardWeights:
    """Weights and scales of the reward terms (see :class:`PhantomXPostureEnv`)."""

    progress: float = 1.0
    posture: float = 0.5
    height: float = 0.25
    action: float = 0.1
    energy: float = 0.01
    alive: float = 0.0
    fall: float = 10.0
    #: Width of the posture kernel [rad]: the +-2 deg band of SPEC §5.
    posture_sigma_rad: float = float(WITHIN_BAND_RAD)
    #: Width of the height kernel [m].
    height_sigma_m: float = 0.01

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"reward weight {f.name} must be finite and >= 0, got {v}")
        if self.posture_sigma_rad <= 0 or self.height_sigma_m <= 0:
            raise ValueError("reward kernel widths must be > 0")

    @classmethod
    def coerce(cls, value: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            return cls(**dict(value))
        raise TypeError(f"reward_weights must be a dict or RewardWeights, got {type(value).__name__}")


REWARD_TERMS = ("progress", "posture", "height", "action", "energy", "alive", "fall")


class PhantomXPostureEnv(gym.Env):
    """The PhantomX MK-II on uneven terrain, with the dissertation's posture controller inside.

    Defaults: the headline experiment of Tikam (2018) §7.3 - walking forward at full speed
    (0.082 m/s) with the walking parameter set (Tables 7.1-7.4) from the flat platform at
    x = -0.7 m across the Table E.1 block field; 20 s (2000 control periods of 10 ms);
    truncated at the time limit or once {B} is 0.25 m past the field's far edge.

    Control modes
    -------------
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

    Observation (float32 Box, every entry clipped to its bound; ``observation_slices`` names
    the slices)
    ------------------------------------------------------------------------------------------
    ==========================  ====  ========================================  ==============
    slice                       size  content [unit]                            bound
    ==========================  ====  ========================================  ==============
    present_ticks               18    present positions, ticks / 511.5 - 1      [-1, 1]
    imu_quaternion              4     IMU orientation of {B}, w x y z           [-1, 1]
    imu_roll_pitch              2     roll, pitch from the IMU [rad] (§5.2.1)   +-pi, +-pi/2
    imu_angular_rate            3     body angular rate in {B} [rad/s]          +-5.24 (gyro)
    foot_forces                 18    6 x (x, y, z) sensor frames [N]           +-40 (range)
    command                     3     vx, vy [m/s], yaw rate [rad/s]            +-0.5, +-2
    setpoints                   3     h_d [m], phi_d, theta_d [rad] in force    [0, .3], +-.5
    height_estimate             1     h from FK of the present positions [m]    [-0.3, 0.3]
    gait_phase                  3     sin, cos of the full-cycle phase, active  [-1, 1]
    gait_swing                  6     legs in swing from the gait z (§7.2.3.1)  {0, 1}
    --- residual mode only: the controller's outputs of the last control period ----------
    vmc_output                  3     F_VMC [N], M_phi, M_theta [N m]           +-200, +-20
    force_setpoints             6     foot z force setpoints [N]                +-100
    delta_z                     6     leg force controller Δz [m]               +-0.1
    leg_swing                   6     phases the leg controllers use            {0, 1}
    --- privileged_observations=True only (simulator ground truth) -----------------------
    base_position               3     {B} origin in the world [m]               +-10
    base_linear_velocity        3     body COM velocity, world [m/s]            +-5
    base_angular_velocity       3     world [rad/s]                             +-30
    true_roll_pitch             2     [rad]                                     +-pi, +-pi/2
    ==========================  ====  ========================================  ==============

    Sizes: 61 (servo), 82 (residual), +11 privileged. The sensor slices are what the real robot
    measures (SimBackend's noisy 100 Hz samples); the command, setpoints and gait phase are what
    the task asks for at the next control period; the height estimate is eq 5.19 / 7.1 (mean
    -z of the feet in contact, all six for the standing set). The gait phase comes from the
    controller's gait engine (residual) or an identical reference gait engine (servo); the
    full-cycle phase is (k/N + tripod) / 2 with tripod 0 while RR, RF, LM swing.

    Reward (every weighted term is in ``info["reward_<term>"]``; the reward is their sum)
    ----------------------------------------------------------------------------------------
    progress  w * clip(v_cmd_dir / |v_cmd|, -2, 2): body velocity along the commanded direction
              (rotated by the body yaw) over the commanded speed, 1 at full speed; 0 standing
    posture   w * exp(-((phi - phi_d)^2 + (theta - theta_d)^2) / sigma^2), true roll/pitch,
              sigma = 2 deg
    height    w * exp(-((h - h_d) / 1 cm)^2), h the proprioceptive estimate
    action    -w * mean(a^2)
    energy    -w * servo mechanical power [W] (SimBackend.mechanical_energy_j per period)
    alive     w while not fallen (0 by default: posture and height are positive already)
    fall      -w on the step that falls
    Weights: ``reward_weights`` (:class:`RewardWeights`: 1, 0.5, 0.25, 0.1, 0.01, 0, 10).

    Termination: ``terminated`` on a fall - |roll| or |pitch| > 30 deg (true attitude) or the
    body touching the terrain; ``truncated`` at the episode length or, on a block field, once
    the robot has crossed it (the run is over, the MDP is not: the platform continues).

    Info: ``reward_*``; the step's ``time_s``, true ``roll_rad``, ``pitch_rad``,
    ``base_position_m``, estimated ``height_m``, ``setpoints``, ``feet_in_contact``,
    ``body_contacts``, ``energy_j``, ``fell``, ``crossed``, ``ground_truth``; ``metrics`` (SPEC
    §5 over the episode so far: max/RMS roll and pitch, fraction within +-2 deg, height error
    RMS/max, feet in contact, fall, distance); on the last step ``episode_metrics`` (the
    :meth:`PostureTrace.summary`, step-test rise times and steady-state errors, and the
    episode's simulated seconds per wall second). ``reset`` returns the seeds, terrain, the
    domain randomisation draws, ``backend`` and ``ground_truth``.

    Backends
    --------
    ``backend="sim"`` (default): the :class:`SimBackend`; everything above, with simulator
    ground truth (``info["ground_truth"]`` True).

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
    ``hexapod-gym rollout --backend real --policy classical|MODEL`` (:mod:`hexapod_gym.real.
    rollout`), which does all of that and runs trained models through the same observation.

    Keyword arguments
    -----------------
    task: "walk", "height_step", "roll_step", "pitch_step", "rocks", "balance_board", "stand"
        (:mod:`hexapod_gym.envs.tasks`).
    terrain: "flat", "table_e1", "random_blocks", "rocks", "balance_board", or a
        :class:`Terrain`; None = the task's.
    terrain_seed: seed of "random_blocks" / "rocks" (default 0) when no pool is drawn from.
    terrain_seeds: a pool of terrain seeds to draw one from per episode (e.g. training seeds;
        evaluate on disjoint ones such as ``randomization.EVAL_TERRAIN_SEEDS``). With domain
        randomisation on and no pool, ``TRAIN_TERRAIN_SEEDS`` ([0, 10000)). ``reset(options=
        {"terrain_seed": s})`` picks one explicitly.
    command: (vx [m/s], vy [m/s], yaw rate [rad/s]); None = the task's.
    episode_seconds: episode length [s]; None = the task's (at most 20 s = 2000 steps, the
        registered ``max_episode_steps``). ``gym.make`` wraps the env in a TimeLimit of
        ``max_episode_steps``, which the env cannot see: for longer episodes pass both, e.g.
        ``gym.make(..., episode_seconds=26.14, max_episode_steps=2614)``.
    setpoint_schedule: [(t_s, h_m, roll_rad, pitch_rad), ...] from t on; None = the task's.
    control_mode: "residual" or "servo". controller_mode: "compensated" or "uncompensated".
    controller_params: a PostureParams or "standing"/"walking"; None = the task's set.
    residual_limit_m: bound of the foot z residual [m] (default 0.01).
    sensor_noise: False gives noiseless sensors (SimConfig.noiseless()); domain randomisation's
        noise and bias draws replace the configured values.
    domain_randomization: False (default), True (default ranges) or a
        :class:`DomainRandomization` / dict of its fields.
    sim_config: base SimConfig (the env sets the initial pose and gui).
    start_xy_m, start_yaw_rad: initial pose; None = (-0.7, 0) on block fields, else (0, 0).
    finish_x_m: x of {B} at which a walking run has crossed; "auto" = 0.25 m past a block
        field, None = never.
    reward_weights: RewardWeights or dict. privileged_observations: append ground truth.
    render_mode: None, "rgb_array" (ER_TINY_RENDERER, works headless) or "human" (PyBullet
        GUI, paced to real time). render_width, render_height [px], camera_distance_m.
    backend: "sim", "emulated" or "real" (see Backends). backend_config: the robot's YAML
        (emulated, real). hil_mode: "lockstep" or "realtime" (emulated).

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
        task: str = "walk",
        *,
        terrain: str | Terrain | None = None,
        terrain_seed: int = 0,
        terrain_seeds: Sequence[int] | None = None,
        command: Sequence[float] | None = None,
        episode_seconds: float | None = None,
        setpoint_schedule: Sequence[Sequence[float]] | None = None,
        control_mode: str = "residual",
        controller_mode: str = "compensated",
        controller_params: PostureParams | str | None = None,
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
    ) -> None:
        super().__init__()
        spec = T.task_spec(task)
        self.task = spec.name
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if backend == "sim" and backend_config is not None:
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
        if render_mode == "human" and sys.platform.startswith("linux") and not (
                os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise RuntimeError("render_mode='human' opens a PyBullet GUI window and needs a "
                               "display; use render_mode='rgb_array' headless")
        if not (math.isfinite(residual_limit_m) and residual_limit_m > 0):
            raise ValueError(f"residual_limit_m must be finite and > 0, got {residual_limit_m}")
        self.control_mode = control_mode
        self.controller_mode = controller_mode
        self.residual_limit_m = float(residual_limit_m)
        self.render_mode = render_mode
        self.render_width, self.render_height = int(render_width), int(render_height)
        if self.render_width < 1 or self.render_height < 1:
            raise ValueError("render_width and render_height must be >= 1")
        self.camera_distance_m = float(camera_distance_m)
        self.privileged_observations = bool(privileged_observations)
        self.reward_weights = RewardWeights.coerce(reward_weights)
        self.domain_randomization = DomainRandomization.coerce(domain_randomization)
        if backend != "sim":
            for what, asked in (("rendering (render_mode)", render_mode is not None),
                                ("domain randomisation", self.domain_randomization is not None),
                                ("privileged observations", self.privileged_observations)):
                if asked:
                    raise ValueError(f"{what} needs the simulator: only with backend='sim', "
                                     f"not backend={backend!r}")

        # --- controller parameters, command, schedule
        if controller_params is None:
            controller_params = spec.params
        params = params_for(controller_params) if isinstance(controller_params, str) \
            else controller_params
        if not isinstance(params, PostureParams):
            raise TypeError(f"controller_params must be a PostureParams or 'standing'/'walking', "
                            f"got {controller_params!r}")
        self.controller_params = params
        self.command = GaitCommand(*T.validate_command(
            spec.command if command is None else command))
        self._command_array = self.command.as_array()
        self._command_tuple = (self.command.vx_m_s, self.command.vy_m_s, self.command.yaw_rate_rad_s)
        self._command_speed = math.hypot(self.command.vx_m_s, self.command.vy_m_s)
        nominal = (params.setpoints.height_m, params.setpoints.roll_rad, params.setpoints.pitch_rad)
        if setpoint_schedule is None:
            setpoint_schedule = ([] if spec.step_variable is None
                                 else T.escalating_schedule(spec.step_variable, nominal))
        T.validate_schedule([(0.0, *nominal)])
        self.setpoint_schedule = T.validate_schedule(setpoint_schedule)

        # --- terrain and start pose
        if isinstance(terrain, Terrain):
            self.terrain_name = type(terrain).__name__
            self._fixed_terrain: Terrain | None = terrain
        else:
            name = spec.terrain if terrain is None else terrain
            if name not in T.TERRAINS:
                raise ValueError(f"terrain must be one of {T.TERRAINS} or a Terrain, got {name!r}")
            self.terrain_name = name
            self._fixed_terrain = None
        self._random_terrain = self.terrain_name in ("random_blocks", "rocks")
        self.terrain_seed = int(terrain_seed)
        if terrain_seeds is not None:
            terrain_seeds = [int(s) for s in terrain_seeds]
            if not terrain_seeds:
                raise ValueError("terrain_seeds must not be empty")
        elif self.domain_randomization is not None and self.domain_randomization.terrain_seed:
            terrain_seeds = TRAIN_TERRAIN_SEEDS  # type: ignore[assignment]
        self.terrain_seeds = terrain_seeds if self._random_terrain else None
        block_field = self.terrain_name in ("table_e1", "random_blocks") or isinstance(
            terrain, BlockField)
        if start_xy_m is None:
            start_xy_m = BLOCK_FIELD_START_XY_M if block_field else (0.0, 0.0)
        start = tuple(float(v) for v in start_xy_m)
        if len(start) != 2 or not all(math.isfinite(v) for v in start) or not math.isfinite(
                start_yaw_rad):
            raise ValueError(f"start_xy_m must be 2 finite numbers, got {start_xy_m!r}")
        self.start_xy_m = start
        self.start_yaw_rad = float(start_yaw_rad)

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
        seconds = spec.episode_seconds if episode_seconds is None else float(episode_seconds)
        if not (math.isfinite(seconds) and seconds > 0):
            raise ValueError(f"episode_seconds must be finite and > 0, got {episode_seconds}")
        self.episode_steps = max(1, round(seconds / self.control_period_s))
        self.episode_seconds = self.episode_steps * self.control_period_s
        self._finish_arg = finish_x_m
        if not (finish_x_m is None or finish_x_m == "auto" or (
                isinstance(finish_x_m, (int, float)) and math.isfinite(finish_x_m))):
            raise ValueError(f"finish_x_m must be a number, 'auto' or None, got {finish_x_m!r}")

        # --- robot configuration of the emulated / real backend (read now: a missing or bad
        # file is an error at construction; the devices are opened at the first reset)
        self.real_config = None
        if backend != "sim":
            from hexapod_gym.real.config import RealConfig, load_config

            self.real_config = (backend_config if isinstance(backend_config, RealConfig)
                                else load_config(backend_config))
            if abs(self.real_config.control_period_s - self.control_period_s) > 1e-12:
                raise ValueError(
                    f"{self.real_config.source}: control_period_s "
                    f"{self.real_config.control_period_s} differs from the env's "
                    f"{self.control_period_s} s (sim_config.control_period_s)")

        # --- spaces
        n_act = g.N_LEGS if control_mode == "residual" else g.N_SERVOS
        self.action_space = spaces.Box(-1.0, 1.0, (n_act,), dtype=np.float32)
        self._obs = ObservationBuilder(control_mode, params,
                                       force_range_n=self.base_sim_config.foot_force.range_n,
                                       privileged=self.privileged_observations)
        self.observation_slices: dict[str, slice] = self._obs.slices
        self.observation_space = self._obs.space()

        # --- state (the backend is created at the first reset)
        self.backend: ServoBackend | None = None
        self._rig = None  # the HIL rig of backend="emulated"
        self._state: SimTruth | RobotEstimate | None = None
        self.terrain: Terrain | None = None
        self.controller: PostureController | None = (
            PostureController(params, controller_mode, self.control_period_s)
            if control_mode == "residual" else None)
        self._ref_gait: TripodGait | None = (
            TripodGait(params.gait, params.distribution.stance_threshold_m)
            if control_mode == "servo" else None)
        self._closed = False
        self.episode_index = -1
        self.elapsed_steps = 0
        self._needs_reset = True
        self._last_obs: np.ndarray | None = None
        self._sensors: tuple[np.ndarray, ImuReading, np.ndarray] | None = None
        self._current_terrain_seed: int | None = None

    # ------------------------------------------------------------------ public helpers
    @property
    def current_setpoints(self) -> tuple[float, float, float]:
        """(h_d [m], phi_d [rad], theta_d [rad]) for the next control period."""
        return self._setpoints

    @property
    def last_sensor_reading(self) -> tuple[np.ndarray, ImuReading, np.ndarray]:
        """Full-precision (present ticks, IMU reading, foot forces) behind the last observation."""
        if self._sensors is None:
            raise RuntimeError("call reset() first")
        ticks, imu, forces = self._sensors
        return ticks.copy(), imu, forces.copy()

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
        return np.clip(np.rint((a + 1.0) * HALF_TICK_RANGE), g.MIN_TICK, g.MAX_TICK).astype(
            np.int64)

    # ------------------------------------------------------------------ terrain
    def _make_terrain(self, seed: int) -> Terrain:
        name = self.terrain_name
        if self._fixed_terrain is not None:
            return self._fixed_terrain
        if name == "flat":
            return FlatTerrain()
        if name == "table_e1":
            return BlockField.table_e1()
        if name == "random_blocks":
            return BlockField.random(seed)
        if name == "rocks":
            return RockTerrain.random(
                seed, robot_xy_m=self.start_xy_m, robot_yaw_rad=self.start_yaw_rad,
                body_height_gait_m=self.controller_params.gait.body_height_m)
        if name == "balance_board":
            return BalanceBoard()
        raise AssertionError(name)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if self._closed:
            raise RuntimeError("environment is closed")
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
                terrain_seed = int(options["terrain_seed"])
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
        self._open_backend(cfg, backend_seed)
        if self.controller is not None:
            self.controller.reset()
        if self._ref_gait is not None:
            self._ref_gait.reset()
        self.episode_index += 1
        self.elapsed_steps = 0
        self._needs_reset = False
        # Crossing is judged on the true position: sim only (the estimate has no x, y).
        self._finish_x = self._resolve_finish_x() if self._state.ground_truth else None
        # Task state for tick 0.
        nominal = self.controller_params.setpoints
        self._setpoints = (nominal.height_m, nominal.roll_rad, nominal.pitch_rad)
        self._schedule_index = 0
        self._advance_schedule()
        self._obs.reset()
        self._read_sensors()
        self._read_truth()
        self._prev_xy = (self._pos[0], self._pos[1])
        self._last_energy = self._state.energy_j()
        self._trace = PostureTrace()
        self._acc = _RunningMetrics()
        self._record()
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
            "ground_truth": self._state.ground_truth,
        }
        if self.render_mode == "human":
            self._follow_camera()
        return obs, info

    def _open_backend(self, cfg: SimConfig, seed: int) -> None:
        """Create (first reset) or reset the backend, and the episode's state source."""
        if self.backend_name == "sim":
            if self.backend is None:
                self.backend = SimBackend(cfg, terrain=self.terrain, seed=seed)
            else:
                self.backend.reconfigure(cfg, self.terrain)
                self.backend.reset(seed)
            self._state = SimTruth(self.backend)
            return
        if self.backend_name == "emulated":
            # A fresh rig per episode: the emulated robot restarts from the simulator's
            # initial pose with this episode's seed (a RealBackend cannot be put back).
            from hexapod_gym.real.hil import HilRig

            self._close_backend()
            self._rig = HilRig(self.real_config, sim_config=cfg, terrain=self.terrain,
                               seed=seed, mode=self.hil_mode)
            try:
                self.backend = self._rig.make_backend()
            except BaseException:
                self._close_backend()
                raise
        elif self.backend is None:
            from hexapod_gym.real.backend import make_real_backend

            try:
                self.backend = make_real_backend(self.real_config)
            except Exception as exc:
                exc.add_note(f"PhantomXPosture-v0 backend='real': the robot of "
                             f"{self.real_config.source} could not be opened")
                raise
        else:
            self.backend.reset(seed)  # the real robot stays where it is: clock, counters
        self._state = RobotEstimate(self.start_xy_m)

    def _resolve_finish_x(self) -> float | None:
        if self._finish_arg == "auto":
            if isinstance(self.terrain, BlockField):
                return self.terrain.x_range_m[1] + CROSSED_MARGIN_M
            return None
        return None if self._finish_arg is None else float(self._finish_arg)

    def _advance_schedule(self) -> None:
        """Apply the setpoints due at the next control period (tick ``elapsed_steps``)."""
        sched = self.setpoint_schedule
        t = self.elapsed_steps * self.control_period_s
        changed = False
        while self._schedule_index < len(sched) and t >= sched[self._schedule_index][0] - 1e-9:
            _, h, r, pt = sched[self._schedule_index]
            self._setpoints = (h, r, pt)
            self._schedule_index += 1
            changed = True
        if changed and self.controller is not None:
            self.controller.set_setpoints(*self._setpoints)

    # ------------------------------------------------------------------ step
    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (the episode has ended or not begun)")
        a = self._check_action(action)
        b = self.backend
        assert b is not None and self._sensors is not None
        diag = None
        if self.controller is not None:
            ticks, imu, forces = self._sensors
            dz = self.residual_limit_m * a if a.any() else None
            goal = self.controller.step(ticks, imu, forces, self.command, delta_z_residual_m=dz)
            diag = self.controller.diagnostics
            gait_phase, gait_active, gait_swing = diag.gait_phase, diag.gait_active, diag.gait_swing
        else:
            goal = self.action_to_ticks(a)
            out = self._ref_gait.step(self.control_period_s, self.command)
            gait_phase, gait_active, gait_swing = out.phase, out.active, out.swing
        b.write_goal_ticks(goal)
        b.step()
        self.elapsed_steps += 1
        self._update_gait(gait_phase, gait_active, gait_swing)
        self._read_sensors()
        self._read_truth()
        self._advance_schedule()

        # --- reward terms, termination
        w = self.reward_weights
        roll, pitch = self._true_rp
        sp_h, sp_r, sp_p = self._sp_prev
        e_r, e_p = roll - sp_r, pitch - sp_p
        e_h = self._height - sp_h
        fell = (abs(roll) > FALL_TILT_RAD or abs(pitch) > FALL_TILT_RAD
                or bool(self._body_contacts))
        x, y = self._pos[0], self._pos[1]
        dx, dy = x - self._prev_xy[0], y - self._prev_xy[1]
        self._prev_xy = (x, y)
        speed = self._command_speed
        if speed > 0.0:
            cy, sy = math.cos(self._yaw), math.sin(self._yaw)
            vx, vy = self._command_tuple[0] / speed, self._command_tuple[1] / speed
            v_along = (dx * (cy * vx - sy * vy) + dy * (sy * vx + cy * vy)) / self.dt
            r_progress = w.progress * min(2.0, max(-2.0, v_along / speed))
        else:
            v_along = (dx * math.cos(self._yaw) + dy * math.sin(self._yaw)) / self.dt
            r_progress = 0.0
        energy = self._state.energy_j()
        d_energy = energy - self._last_energy if energy is not None else None
        self._last_energy = energy
        sig = w.posture_sigma_rad
        r_posture = w.posture * math.exp(-(e_r * e_r + e_p * e_p) / (sig * sig))
        r_height = w.height * math.exp(-(e_h / w.height_sigma_m) ** 2)
        r_action = -w.action * float(np.dot(a, a)) / a.size
        r_energy = -w.energy * d_energy / self.dt if energy is not None else 0.0
        r_alive = 0.0 if fell else w.alive
        r_fall = -w.fall if fell else 0.0
        reward = r_progress + r_posture + r_height + r_action + r_energy + r_alive + r_fall

        crossed = self._finish_x is not None and self._pos[0] >= self._finish_x
        terminated = bool(fell)
        truncated = bool(not terminated and (self.elapsed_steps >= self.episode_steps or crossed))
        self._record()
        obs = self._observe(diag)
        info = {
            "reward_progress": r_progress,
            "reward_posture": r_posture,
            "reward_height": r_height,
            "reward_action": r_action,
            "reward_energy": r_energy,
            "reward_alive": r_alive,
            "reward_fall": r_fall,
            "time_s": self.elapsed_steps * self.dt,
            "roll_rad": roll,
            "pitch_rad": pitch,
            "height_m": self._height,
            "setpoints": self._sp_prev,
            "base_position_m": self._pos.copy(),
            "velocity_along_command_m_s": v_along,
            "feet_in_contact": self._feet_in_contact,
            "body_contacts": self._body_contacts,
            "energy_j": d_energy,
            "fell": bool(fell),
            "crossed": bool(crossed),
            "ground_truth": self._state.ground_truth,
            "metrics": self._acc.metrics(),
        }
        if terminated or truncated:
            self._needs_reset = True
            info["episode_metrics"] = self._episode_metrics()
        if self.render_mode == "human":
            self._follow_camera()
            self._pace()
        return obs, float(reward), terminated, truncated, info

    def _check_action(self, action) -> np.ndarray:
        shape = self.action_space.shape
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"action must be numeric with shape {shape}: {exc}") from None
        if a.shape != shape:
            raise ValueError(f"action must have shape {shape} ({self.control_mode} mode), "
                             f"got {a.shape}")
        lo, hi = float(a.min()), float(a.max())  # NaN propagates into min/max
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ValueError(f"action contains NaN or inf: {a}")
        if lo < -1.0 or hi > 1.0:
            a = np.clip(a, -1.0, 1.0)
        return a

    # ------------------------------------------------------------------ sensing
    def _read_sensors(self) -> None:
        b = self.backend
        ticks = b.read_present_ticks()
        imu = b.read_imu()
        forces = b.read_foot_forces_n()
        self._sensors = (ticks, imu, forces)
        self._height, self._feet_in_contact = self._obs.read_sensors(ticks, imu, forces)

    def _read_truth(self) -> None:
        """The state source's attitude, position and contacts for the reward, termination and
        metrics (not observed): simulator truth on "sim", the robot's estimates otherwise."""
        (self._pos, roll, pitch, self._yaw,
         self._body_contacts) = self._state.read(self._sensors[1], self._height)
        self._true_rp = (roll, pitch)
        # Setpoints that were in force for the period just simulated.
        self._sp_prev = self._setpoints

    def _update_gait(self, phase: float, active: bool, swing: np.ndarray) -> None:
        self._obs.update_gait(phase, active, swing)

    def _observe(self, diag: ControllerDiagnostics | None) -> np.ndarray:
        priv = None
        if self.privileged_observations:
            lin, ang = self._state.base_velocity()
            priv = (self._pos, lin, ang, self._true_rp)
        obs = self._obs.observe(self._command_array, self._setpoints, diag, priv)
        self._last_obs = obs
        return obs

    # ------------------------------------------------------------------ metrics
    def _record(self) -> None:
        roll, pitch = self._true_rp
        sp = self._sp_prev
        t = self.elapsed_steps * self.dt
        x, y = float(self._pos[0]), float(self._pos[1])
        on_ground = bool(self._body_contacts)
        self._trace.append(t, roll, pitch, self._height, sp, self._feet_in_contact, (x, y),
                           on_ground)
        self._acc.add(t, roll - sp[1], pitch - sp[2], self._height - sp[0],
                      self._feet_in_contact, x, y,
                      abs(roll) > FALL_TILT_RAD or abs(pitch) > FALL_TILT_RAD or on_ground)

    def _episode_metrics(self) -> dict[str, Any]:
        wall = time.perf_counter() - self._wall_start
        out: dict[str, Any] = dict(self._trace.summary())
        out["steps"] = self.elapsed_steps
        out["crossed"] = bool(self._finish_x is not None and self._pos[0] >= self._finish_x)
        out.update(self._step_metrics())
        out["sim_s_per_wall_s"] = self.elapsed_steps * self.dt / wall if wall > 0 else math.inf
        return out

    def _step_metrics(self) -> dict[str, Any]:
        """Rise time and steady-state error of each completed step of the schedule (§6.3.1)."""
        sched = self.setpoint_schedule
        spec = T.task_spec(self.task)
        if not sched or spec.step_variable is None:
            return {}
        var = spec.step_variable
        a = self._trace.arrays()
        t = a["t_s"]
        key, scale, unit = {
            "height": ("height_m", 1e3, "mm"),
            "roll": ("roll_rad", 180 / math.pi, "deg"),
            "pitch": ("pitch_rad", 180 / math.pi, "deg"),
        }[var]
        y = a[key]
        idx = {"height": 1, "roll": 2, "pitch": 3}[var]
        nominal = self.controller_params.setpoints
        before = {"height": nominal.height_m, "roll": nominal.roll_rad,
                  "pitch": nominal.pitch_rad}[var]
        responses = []
        for i, entry in enumerate(sched):
            t_step = entry[0]
            t_end = sched[i + 1][0] if i + 1 < len(sched) else self.episode_seconds
            target = entry[idx]
            if target != before and t_step < t_end and t[-1] >= t_end - 1e-9:
                # The trace stores the setpoint of each sample's period: samples from t_step on.
                window = min(0.5, 0.5 * (t_end - t_step))
                r = step_response(t, y, t_step + 1e-9, t_end + 1e-9, before, target, window)
                responses.append({"t_s": t_step, "step": (target - before) * scale,
                                  "rise_time_s": r.rise_time_s, "overshoot": r.overshoot,
                                  "steady_state_error": r.steady_state_error * scale})
            before = target
        if not responses:
            return {}
        # A rise time of 0 means the signal already sat past 90 % (no transient to time).
        rises = [r["rise_time_s"] for r in responses
                 if math.isfinite(r["rise_time_s"]) and r["rise_time_s"] > 0]
        return {
            "step_responses": responses,
            f"step_steady_state_error_max_abs_{unit}": max(
                abs(r["steady_state_error"]) for r in responses),
            "step_rise_time_mean_s": float(np.mean(rises)) if rises else math.nan,
            "step_overshoot_max": max(r["overshoot"] for r in responses),
        }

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
        self._close_backend()

    def _close_backend(self) -> None:
        # The real backend's close switches the torque off.
        if self.backend is not None:
            self.backend.close()
        self.backend = None
        if self._rig is not None:
            self._rig.close()
        self._rig = None

    def __repr__(self) -> str:
        return (f"PhantomXPostureEnv(task={self.task!r}, terrain={self.terrain_name!r}, "
                f"control_mode={self.control_mode!r}, controller_mode={self.controller_mode!r})")


class _RunningMetrics:
    """SPEC §5 metrics accumulated sample by sample (the same numbers as PostureTrace.summary)."""

    def __init__(self) -> None:
        self.n = 0
        self.sum_r2 = self.sum_p2 = 0.0
        self.max_r = self.max_p = 0.0
        self.n_within = 0
        self.n_h = 0
        self.sum_h2 = 0.0
        self.max_h = 0.0
        self.min_feet = math.inf
        self.sum_feet = 0
        self.fell = False
        self.x0 = self.y0 = self.t0 = 0.0
        self.x = self.y = self.t = 0.0
        self.path = 0.0

    def add(self, t, e_roll, e_pitch, e_height, feet, x, y, fell) -> None:
        if self.n == 0:
            self.x0, self.y0, self.t0 = x, y, t
        else:
            self.path += math.hypot(x - self.x, y - self.y)
        self.n += 1
        ar, ap = abs(e_roll), abs(e_pitch)
        self.sum_r2 += e_roll * e_roll
        self.sum_p2 += e_pitch * e_pitch
        self.max_r = max(self.max_r, ar)
        self.max_p = max(self.max_p, ap)
        self.n_within += ar <= WITHIN_BAND_RAD and ap <= WITHIN_BAND_RAD
        if math.isfinite(e_height):
            self.n_h += 1
            self.sum_h2 += e_height * e_height
            self.max_h = max(self.max_h, abs(e_height))
        self.min_feet = min(self.min_feet, feet)
        self.sum_feet += feet
        self.fell = self.fell or bool(fell)
        self.x, self.y, self.t = x, y, t

    def metrics(self) -> dict[str, float]:
        n, deg = self.n, 180.0 / math.pi
        return {
            "max_abs_roll_deg": self.max_r * deg,
            "max_abs_pitch_deg": self.max_p * deg,
            "rms_roll_deg": math.sqrt(self.sum_r2 / n) * deg,
            "rms_pitch_deg": math.sqrt(self.sum_p2 / n) * deg,
            "fraction_within_2deg": self.n_within / n,
            "rms_height_error_mm": 1e3 * math.sqrt(self.sum_h2 / self.n_h) if self.n_h
            else math.nan,
            "max_abs_height_error_mm": 1e3 * self.max_h if self.n_h else math.nan,
            "min_feet_in_contact": float(self.min_feet),
            "mean_feet_in_contact": self.sum_feet / n,
            "fell": float(self.fell),
            "distance_x_m": self.x - self.x0,
            "path_length_m": self.path,
            "duration_s": self.t - self.t0,
        }
