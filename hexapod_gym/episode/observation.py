"""The observation of ``PhantomXPosture-v0``, built from what the robot measures.

:class:`ObservationBuilder` is the one implementation of the observation layout (the table in
:class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv`): the env uses it on its
backend's readings, and a trained residual policy run outside the env (the ``hexapod-gym
rollout`` of :mod:`hexapod_gym.policies.robot`) uses it on the real or emulated robot's readings,
so a model sees the same numbers on every backend. Per control period:

1. :meth:`~ObservationBuilder.read_sensors` with the backend's present ticks, IMU reading and
   foot forces (gives the proprioceptive height and the feet in contact),
2. :meth:`~ObservationBuilder.update_gait` with the gait phase of the control period just run,
3. :meth:`~ObservationBuilder.observe` with the command, the setpoints of the next period and the
   controller's diagnostics of the last one.

Numpy and the compiled kernels of :mod:`hexapod_gym.core.episode`: no PyBullet here (the privileged slices are passed in by the caller).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.params import PostureParams
from hexapod_gym.control.posture_controller import ControllerDiagnostics
from hexapod_gym.core import episode as core_episode
from hexapod_gym.episode import bounds
from hexapod_gym.robot import geometry
from hexapod_gym.robot.rotations import roll_pitch_wxyz

#: Normalised ticks: a = ticks / HALF_TICK_RANGE - 1 maps 0..1023 onto [-1, 1].
HALF_TICK_RANGE = (geometry.MAX_TICK - geometry.MIN_TICK) / 2.0
#: Gyro range of the MicroStrain 3DM-GX3-25 (+-300 deg/s): the angular-rate observation bound.
GYRO_RANGE_RAD_S = float(np.deg2rad(300.0))
#: Foot force bound of the observation when none is given: SimConfig's default sensor range [N].
DEFAULT_FORCE_RANGE_N = 40.0


#: What each observation slice holds [unit] (the env card's table, :func:`observation_table`).
SLICE_CONTENT: dict[str, str] = {
    "present_ticks": "present positions, ticks / 511.5 - 1, leg-major (coxa, femur, tibia)",
    "imu_quaternion": "IMU orientation of {B}, w x y z",
    "imu_roll_pitch": "roll, pitch from the IMU [rad] (§5.2.1)",
    "imu_angular_rate": "body angular rate in {B} [rad/s] (bound: the gyro's range)",
    "foot_forces": "6 × (x, y, z) in the sensor frames [N] (bound: the sensor's range)",
    "command": "vx, vy [m/s], yaw rate [rad/s]",
    "setpoints": "h_d [m], φ_d, θ_d [rad] in force",
    "height_estimate": "h from FK of the present positions [m] (eq 5.19 / 7.1)",
    "gait_phase": "sin, cos of the full-cycle phase, active",
    "gait_swing": "legs in swing from the gait z (§7.2.3.1)",
    "vmc_output": "F_VMC [N], M_φ, M_θ [N m] of the last period",
    "force_setpoints": "foot z force setpoints [N]",
    "delta_z": "leg force controller Δz [m]",
    "leg_swing": "phases the leg controllers use",
    "history_readings": "the last k periods' readings, newest first, 29 each: present_ticks, "
                        "imu_roll_pitch, imu_angular_rate, foot force z (``observation_history="
                        "k``; the first reading repeated at the start of an episode)",
    "history_actions": "the action applied after each of those readings, newest first (zeros "
                       "before the episode's first)",
    "base_position": "{B} origin in the world [m]",
    "base_linear_velocity": "body COM velocity, world [m/s]",
    "base_angular_velocity": "body angular velocity, world [rad/s]",
    "true_roll_pitch": "the simulator's roll, pitch [rad]",
    "plant_parameters": "the episode's plant, each over its scale (PLANT_PARAMETERS: command "
                        "latency, compliance slope / margin, punch, torque limit, supply voltage, "
                        "Coulomb / viscous friction, setpoint lag, payload, foot friction) "
                        "[-]; for a critic (rl.asymmetric)",
}
#: Slices only some layouts have: the controller's outputs (residual mode) and the simulator's
#: ground truth (``privileged``).
RESIDUAL_SLICES = ("vmc_output", "force_setpoints", "delta_z", "leg_swing")
#: Slices of the observation history (``observation_history`` > 0).
HISTORY_SLICES = ("history_readings", "history_actions")
#: Values of one reading in the history: present ticks, IMU roll and pitch, angular rate, foot
#: force z.
HISTORY_READING_SIZE = geometry.N_SERVOS + 2 + 3 + geometry.N_LEGS
#: Largest observation history [control periods]: 20 periods (0.2 s) cover the AX-12A's command
#: latency range many times (20-50 ms, randomization.DEFAULT_RANGES' source).
MAX_OBSERVATION_HISTORY = 20
PRIVILEGED_SLICES = ("base_position", "base_linear_velocity", "base_angular_velocity",
                     "true_roll_pitch", "plant_parameters")
#: The episode's plant in the critic-only ``plant_parameters`` slice (``privileged_plant``):
#: (name, SimConfig attribute path, scale); each value is divided by its scale so that the
#: plants trained on lie in about [0, PLANT_PARAMETER_BOUND]. The scales' sources, per entry:
PLANT_PARAMETERS = (
    # the training recipes' latency range 0-5 periods (train/ppo_posture*_mujoco.yml), = the
    # plant search's (identification.plant_search.KNOBS)
    ("command_latency_steps", "command_latency_steps", 5.0),
    # the upper end of the recipes' and the plant search's compliance slope range
    ("compliance_slope_ticks", "actuator.compliance_slope_ticks", 128.0),
    # the upper end of the plant search's range (0-8 ticks)
    ("compliance_margin_ticks", "actuator.compliance_margin_ticks", 8.0),
    # twice the factory punch (32, ROBOTIS e-manual register 48); the search reaches 128
    ("punch", "actuator.punch", 64.0),
    # the register's maximum (register 34, factory 1023)
    ("torque_limit", "actuator.torque_limit", 1023.0),
    # the upper end of DomainRandomization.supply_voltage_v (10.8-12.4 V)
    ("supply_voltage_v", "actuator.supply_voltage_v", 12.4),
    # half the plant search's upper end (0.2 N m); the foam search's best tenth lies below 0.1
    ("coulomb_friction_nm", "actuator.coulomb_friction_nm", 0.1),
    # the upper end of the plant search's range (0-0.05 N m s)
    ("viscous_friction_nm_s", "actuator.viscous_friction_nm_s", 0.05),
    # half the plant search's upper end (0.1 s)
    ("setpoint_time_constant_s", "actuator.setpoint_time_constant_s", 0.05),
    # the upper end of DomainRandomization.payload_kg (0-0.3 kg)
    ("payload_kg", "payload_kg", 0.3),
    # the nominal foot friction (SimConfig.foot_friction; DomainRandomization scales it 0.7-1.3)
    ("foot_friction", "foot_friction", 1.0),
)
#: Bound of each scaled plant parameter (a value beyond it is clipped, as every entry).
PLANT_PARAMETER_BOUND = 4.0


def plant_parameters(sim_config: Any) -> np.ndarray:
    """The scaled plant parameters of ``sim_config`` (:data:`PLANT_PARAMETERS`), float64."""
    out = np.empty(len(PLANT_PARAMETERS))
    for j, (_, path, scale) in enumerate(PLANT_PARAMETERS):
        v: Any = sim_config
        for attr in path.split("."):
            v = getattr(v, attr)
        out[j] = float(v) / scale
    return out


def _bound_text(low: np.ndarray, high: np.ndarray) -> str:
    """'[lo, hi]' when every entry shares one interval, '±x' for symmetric ones, else the
    distinct intervals in order, joined by commas."""
    parts: list[str] = []
    for lo, hi in zip(low.tolist(), high.tolist()):
        text = f"±{hi:.3g}" if lo == -hi else f"[{lo:.3g}, {hi:.3g}]"
        if not parts or parts[-1] != text:
            parts.append(text)
    return ", ".join(parts)


def observation_table(force_range_n: float = DEFAULT_FORCE_RANGE_N) -> str:
    """Markdown table of the observation layout (residual mode, with the privileged slices):
    slice, size, content (:data:`SLICE_CONTENT`) and bound, from the layout the env builds,
    then the sizes of each layout."""
    from hexapod_gym.control.params import params_for

    params = params_for("walking")
    full = ObservationBuilder("residual", params, force_range_n=force_range_n, privileged=True,
                              history=1, plant=True)
    rows = ["| slice | size | content [unit] | bound |", "|---|---|---|---|"]
    for name, sl in full.slices.items():
        if name not in SLICE_CONTENT:
            raise ValueError(f"observation slice {name!r} has no SLICE_CONTENT entry")
        tag = (" (residual)" if name in RESIDUAL_SLICES
               else " (privileged)" if name in PRIVILEGED_SLICES
               else " (history, k = 1)" if name in HISTORY_SLICES else "")
        rows.append(f"| `{name}`{tag} | {sl.stop - sl.start} | {SLICE_CONTENT[name]} | "
                    f"{_bound_text(full.low[sl], full.high[sl])} |")
    servo = ObservationBuilder("servo", params, force_range_n=force_range_n).size
    residual = ObservationBuilder("residual", params, force_range_n=force_range_n).size
    privileged = ObservationBuilder("residual", params, force_range_n=force_range_n,
                                    privileged=True).size - residual
    return ("\n".join(rows) + f"\n\nSizes: {servo} (servo), {residual} (residual), "
            f"+{privileged} with `privileged_observations=True`, +k × "
            f"({HISTORY_READING_SIZE} + the action's size) with `observation_history=k`, "
            f"+{len(PLANT_PARAMETERS)} with `privileged_plant=True` (last).\n")


class ObservationBuilder:
    """Observation layout, bounds and per-period state (gait parity, last height estimate).

    control_mode: "residual" (adds the controller's outputs) or "servo".
    params: the controller's parameter set (the height estimate's contact threshold and
        contact-feet rule).
    force_range_n: bound of the foot force slice [N] (the simulator's sensor range).
    privileged: append the simulator ground-truth slices (the caller supplies their values).
    history: append the last ``history`` periods' readings and the actions applied after them
        (the memory from which a memoryless policy can infer the plant's latency and
        compliance); the caller gives each period's action to :meth:`record_action`.
    plant: append the episode's plant parameters (``plant_parameters``, last; the caller sets
        them per episode with :meth:`set_plant`): privileged, for an asymmetric critic.
    """

    def __init__(self, control_mode: str, params: PostureParams, *,
                 force_range_n: float = DEFAULT_FORCE_RANGE_N, privileged: bool = False,
                 history: int = 0, plant: bool = False) -> None:
        if control_mode not in ("residual", "servo"):
            raise ValueError(f"control_mode must be 'residual' or 'servo', got {control_mode!r}")
        if isinstance(history, bool) or not isinstance(history, (int, np.integer)) or not (
                0 <= history <= MAX_OBSERVATION_HISTORY):
            raise ValueError(f"observation history must be an integer in [0, "
                             f"{MAX_OBSERVATION_HISTORY}] periods, got {history!r}")
        self.control_mode = control_mode
        self.privileged = bool(privileged)
        self.plant = bool(plant)
        self.plant_values = np.zeros(len(PLANT_PARAMETERS))
        self.history = int(history)
        self.action_size = geometry.N_LEGS if control_mode == "residual" else geometry.N_SERVOS
        self._build_layout(float(force_range_n))
        # The height estimate's operands at N = 1 (core.episode.proprioceptive_height).
        self._row = np.zeros(1, dtype=np.int64)
        self._threshold = np.full(1, float(params.posture.contact_threshold_n))
        self._from_contact = np.full(1, bool(params.posture.height_from_contact_feet))
        self._last_h = np.zeros(1)
        self._has_last = np.zeros(1, dtype=np.bool_)
        self._h = np.zeros(1)
        self._n = np.zeros(1, dtype=np.int64)
        self.reset()

    # ------------------------------------------------------------------ layout
    def _build_layout(self, f_range: float) -> None:
        pi, hp = math.pi, math.pi / 2
        vmax, wmax = bounds.MAX_LINEAR_COMMAND_M_S, bounds.MAX_YAW_COMMAND_RAD_S
        amax = bounds.MAX_ANGLE_SETPOINT_RAD
        layout: list[tuple[str, list[float], list[float]]] = [
            ("present_ticks", [-1.0] * 18, [1.0] * 18),
            ("imu_quaternion", [-1.0] * 4, [1.0] * 4),
            ("imu_roll_pitch", [-pi, -hp], [pi, hp]),
            ("imu_angular_rate", [-GYRO_RANGE_RAD_S] * 3, [GYRO_RANGE_RAD_S] * 3),
            ("foot_forces", [-f_range] * 18, [f_range] * 18),
            ("command", [-vmax, -vmax, -wmax], [vmax, vmax, wmax]),
            ("setpoints", [0.0, -amax, -amax], [bounds.MAX_HEIGHT_SETPOINT_M, amax, amax]),
            ("height_estimate", [-0.3], [0.3]),
            ("gait_phase", [-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]),
            ("gait_swing", [0.0] * 6, [1.0] * 6),
        ]
        if self.control_mode == "residual":
            layout += [
                ("vmc_output", [-200.0, -20.0, -20.0], [200.0, 20.0, 20.0]),
                ("force_setpoints", [-100.0] * 6, [100.0] * 6),
                ("delta_z", [-0.1] * 6, [0.1] * 6),
                ("leg_swing", [0.0] * 6, [1.0] * 6),
            ]
        if self.privileged:
            layout += [
                ("base_position", [-10.0] * 3, [10.0] * 3),
                ("base_linear_velocity", [-5.0] * 3, [5.0] * 3),
                ("base_angular_velocity", [-30.0] * 3, [30.0] * 3),
                ("true_roll_pitch", [-pi, -hp], [pi, hp]),
            ]
        k = self.history  # last: the layout before it is the history-free one
        if k:
            reading_lo = [-1.0] * 18 + [-pi, -hp] + [-GYRO_RANGE_RAD_S] * 3 + [-f_range] * 6
            reading_hi = [1.0] * 18 + [pi, hp] + [GYRO_RANGE_RAD_S] * 3 + [f_range] * 6
            layout += [("history_readings", reading_lo * k, reading_hi * k),
                       ("history_actions", [-1.0] * (k * self.action_size),
                        [1.0] * (k * self.action_size))]
        if self.plant:  # after the history: the layouts without it are unchanged
            n = len(PLANT_PARAMETERS)
            layout += [("plant_parameters", [0.0] * n, [PLANT_PARAMETER_BOUND] * n)]
        self.slices: dict[str, slice] = {}
        lows: list[float] = []
        highs: list[float] = []
        for name, lo, hi in layout:
            self.slices[name] = slice(len(lows), len(lows) + len(lo))
            lows += lo
            highs += hi
        self.low = np.array(lows)
        self.high = np.array(highs)
        self._buf = np.zeros(len(lows))
        self._tmp = np.zeros(len(lows))
        sl = self.slices
        # Plain ints for the hot path.
        self._i_ticks = (sl["present_ticks"].start, sl["present_ticks"].stop)
        self._i_quat = sl["imu_quaternion"].start
        self._i_rp = sl["imu_roll_pitch"].start
        self._i_rate = sl["imu_angular_rate"].start
        self._i_force = (sl["foot_forces"].start, sl["foot_forces"].stop)
        self._i_cmd = sl["command"].start
        self._i_sp = sl["setpoints"].start
        self._i_h = sl["height_estimate"].start
        self._i_gait = sl["gait_phase"].start
        self._i_swing = sl["gait_swing"].start
        # the history: (k, reading) and (k, action), newest first
        self._hist_readings = np.zeros((self.history, HISTORY_READING_SIZE))
        self._hist_actions = np.zeros((self.history, self.action_size))
        self._reading = np.zeros(HISTORY_READING_SIZE)
        self._action = np.zeros(self.action_size)

    @property
    def size(self) -> int:
        return self.low.size

    def space(self) -> spaces.Box:
        """The float32 Box of this layout."""
        return spaces.Box(self.low.astype(np.float32), self.high.astype(np.float32),
                          dtype=np.float32)

    # ------------------------------------------------------------------ per period
    def reset(self) -> None:
        """Start of an episode: gait phase (0, 1, inactive), no swing, no height history."""
        self._gait_parity = 0
        self._gait_prev_phase = 0.0
        self._gait_obs = (0.0, 1.0, 0.0)
        self._swing_obs = np.zeros(geometry.N_LEGS)
        self._has_last[0] = False
        self._sensors: tuple[np.ndarray, ImuReading, np.ndarray] | None = None
        self.height = math.nan
        self.feet_in_contact = 0
        self._hist_empty = True
        self._action[:] = 0.0

    def set_plant(self, sim_config: Any) -> None:
        """The episode's plant for the ``plant_parameters`` slice (:func:`plant_parameters`)."""
        self.plant_values = plant_parameters(sim_config)

    def record_action(self, action: np.ndarray) -> None:
        """The action applied after this period's reading (the history's; the env clips it
        first). Only kept with ``history`` > 0."""
        if self.history:
            self._action[:] = action

    def _push_history(self, ticks: np.ndarray, imu: ImuReading, forces: np.ndarray) -> None:
        """The last reading (and the action after it) into the history; the first reading of
        an episode fills it."""
        r = self._reading
        if not self._hist_empty:
            self._hist_readings[1:] = self._hist_readings[:-1]
            self._hist_actions[1:] = self._hist_actions[:-1]
            self._hist_readings[0] = r
            self._hist_actions[0] = self._action
        n = geometry.N_SERVOS
        r[:n] = np.asarray(ticks) * (1.0 / HALF_TICK_RANGE) - 1.0
        w, x, y, z = imu.quaternion_wxyz
        r[n], r[n + 1] = roll_pitch_wxyz(w, x, y, z)
        r[n + 2:n + 5] = imu.angular_rate_rad_s
        r[n + 5:] = np.asarray(forces)[:, 2]
        if self._hist_empty:
            self._hist_readings[:] = r
            self._hist_actions[:] = 0.0
            self._hist_empty = False

    def read_sensors(self, ticks: np.ndarray, imu: ImuReading,
                     forces: np.ndarray) -> tuple[float, int]:
        """Take this period's readings; returns (height estimate [m], feet in contact).

        The proprioceptive height (eq 5.19 / 6.1 / 7.1: z of each foot by forward kinematics
        of the present ticks, averaged over the feet in contact or all six) is the compiled
        kernel :func:`hexapod_gym.core.episode.proprioceptive_height` at N = 1, the one the
        vector env runs over all its robots.
        """
        self._sensors = (ticks, imu, forces)
        if self.history:
            self._push_history(ticks, imu, forces)
        t = np.asarray(ticks)
        f = np.asarray(forces)
        k = core_episode
        k.proprioceptive_height(self._row, t.reshape(1, geometry.N_SERVOS),
                                f.reshape(1, geometry.N_LEGS, 3), k.INV_SIGN_TPR,
                                k.OFFSET_FEMUR_RAD, k.OFFSET_TIBIA_RAD, self._threshold,
                                self._from_contact, self._last_h, self._has_last, self._h,
                                self._n)
        h = float(self._h[0])
        n_contact = int(self._n[0])
        self.height = h
        self.feet_in_contact = n_contact
        return h, n_contact

    @property
    def _last_height(self) -> float | None:
        """The last height estimate [m] (None before the first reading of the episode)."""
        return float(self._last_h[0]) if self._has_last[0] else None

    def update_gait(self, phase: float, active: bool, swing: np.ndarray) -> None:
        """The gait engine's half-cycle phase, activity and swing legs of the period just run."""
        # Full-cycle phase: the tripod flips whenever the half-cycle phase wraps (tripod swap).
        if phase < self._gait_prev_phase:
            self._gait_parity ^= 1
        self._gait_prev_phase = phase
        ang = math.pi * (phase + self._gait_parity)
        self._gait_obs = (math.sin(ang), math.cos(ang), 1.0 if active else 0.0)
        self._swing_obs = swing

    def observe(
        self,
        command: np.ndarray,
        setpoints: Sequence[float],
        diag: ControllerDiagnostics | None,
        privileged: tuple | None = None,
    ) -> np.ndarray:
        """The float32 observation, every entry clipped to its bound.

        command: (3,) vx, vy, yaw rate. setpoints: (h_d, phi_d, theta_d) of the next period.
        diag: the controller's diagnostics of the last period (None: zeros; residual mode).
        privileged: (base position, linear velocity, angular velocity, true roll/pitch) when
            the layout has the privileged slices.
        """
        if self._sensors is None:
            raise RuntimeError("read_sensors() before observe()")
        buf = self._buf
        ticks, imu, forces = self._sensors
        i0, i1 = self._i_ticks
        buf[i0:i1] = ticks * (1.0 / HALF_TICK_RANGE) - 1.0
        q = imu.quaternion_wxyz
        i = self._i_quat
        buf[i:i + 4] = q
        w, x, y, z = q
        i = self._i_rp
        buf[i], buf[i + 1] = roll_pitch_wxyz(w, x, y, z)
        i = self._i_rate
        buf[i:i + 3] = imu.angular_rate_rad_s
        i0, i1 = self._i_force
        buf[i0:i1] = forces.reshape(-1)
        i = self._i_cmd
        buf[i:i + 3] = command
        i = self._i_sp
        buf[i:i + 3] = setpoints
        buf[self._i_h] = self.height
        i = self._i_gait
        buf[i:i + 3] = self._gait_obs
        i = self._i_swing
        buf[i:i + 6] = self._swing_obs
        sl = self.slices
        if self.control_mode == "residual":
            if diag is None:
                buf[sl["vmc_output"].start:sl["leg_swing"].stop] = 0.0
            else:
                buf[sl["vmc_output"]] = diag.vmc_output
                buf[sl["force_setpoints"]] = diag.force_setpoints_n
                buf[sl["delta_z"]] = diag.delta_z_m
                buf[sl["leg_swing"]] = diag.leg_swing
        if self.privileged:
            if privileged is None:
                raise ValueError("this layout has privileged slices: pass their values")
            pos, lin, ang, rp = privileged
            buf[sl["base_position"]] = pos
            buf[sl["base_linear_velocity"]] = lin
            buf[sl["base_angular_velocity"]] = ang
            buf[sl["true_roll_pitch"]] = rp
        if self.history:
            buf[sl["history_readings"]] = self._hist_readings.reshape(-1)
            buf[sl["history_actions"]] = self._hist_actions.reshape(-1)
        if self.plant:
            buf[sl["plant_parameters"]] = self.plant_values
        tmp = self._tmp
        np.maximum(buf, self.low, out=tmp)
        np.minimum(tmp, self.high, out=tmp)
        return tmp.astype(np.float32)
