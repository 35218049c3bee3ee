"""The composite posture controller of Figure 7.4 (Tikam 2018), numpy only.

Blocks and rates (one step = one servo-loop tick of ``control_period_s``):

1. Gait engine (:mod:`~hexapod_gym.control.gait`), every tick: nominal feet x_d, y_d, z_d and
   the leg phases inferred from z_d (§7.2.3.1).
2. Posture calculation (:mod:`~hexapod_gym.control.posture`), every tick: h from forward
   kinematics of the present servo positions over the feet in contact, roll/pitch from the IMU.
3. Virtual model controller (:mod:`~hexapod_gym.control.vmc`) and foot force distribution
   (:mod:`~hexapod_gym.control.force_distribution`), every ``vmc.period_s`` = 0.05 s (20 Hz,
   §6.1.2.2), on the first tick and then on the first tick at or after each multiple of
   0.05 s (a mean rate of 20 Hz for any control period). Their outputs - the
   six force setpoints *and the leg phases* - are held between updates: in Figure 7.4 the
   leg phase information reaches the leg force controllers from the distribution block,
   together with the setpoints (§7.2.5).
4. Single leg force controllers (:mod:`~hexapod_gym.control.leg_force`), every tick with
   dt = ``control_period_s``: Δz per leg; z_r = z_d + Δz (eq 6.43 / 7.3).
5. IK (clamped, unreachable targets reported) and joint angles -> servo ticks.
6. hexapod_ros ServoDriver interpolation (:class:`~hexapod_gym.control.params.ServoDriverParams`):
   the goal sent to the servos moves towards the IK goal by at most 550 ticks/s (one tick per
   SYNC_WRITE at 550 Hz, §6.1.4.2), starting from the present positions of the first step.
   On by default for the standing set, off (None: the IK goal is sent directly) for walking;
   the reasons are in ServoDriverParams.

``mode="uncompensated"`` runs the same gait and IK with Δz = 0 (SPEC §3); the posture is still
estimated for the diagnostics, the VMC/distribution/leg controllers are not run and their
diagnostic fields are zero.

Hooks for a residual policy (default None = exactly the classical controller):
``force_setpoint_residual_n`` (6,) [N] is added to the distributed setpoints every tick before
the Table 7.3 limits; ``delta_z_residual_m`` (6,) [m] is added to the foot z references after
the leg force controllers (not saturated again; IK still clamps). Bounding them is the
caller's job.

Foot force validity (not in the dissertation): ``step(..., force_valid=m)`` with m (6,) bool
marks legs whose force reading is invalid (a sensor fault on the real robot). Such a leg is
left out of the force distribution set (:class:`~hexapod_gym.control.force_distribution.
ForceDistributor`) and its leg force controller holds its Δz (no integration on a wrong
reading). ``diagnostics.degraded`` is True when fewer than 3 legs are both in stance (this
tick's gait z) and valid: the support cannot be controlled; a caller should stop the gait and
stand. None (default) = all valid, the unchanged controller.

The gait engine is ``params.gait.gait`` (:func:`~hexapod_gym.control.gait.make_gait`: the
tripod, default, or a phase gait) and the distribution method ``params.distribution.method``.

The controller is deterministic: no randomness anywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.force_distribution import (
    DistributionCase,
    ForceDistributor,
    limit_setpoints,
)
from hexapod_gym.control.gait import GaitCommand, make_gait
from hexapod_gym.control.leg_force import (
    LegForceOutput,
    StandingLegForceController,
    WalkingLegForceController,
)
from hexapod_gym.control.params import PostureParams, Setpoints, params_for
from hexapod_gym.control.posture import PostureEstimate, PostureEstimator
from hexapod_gym.control.vmc import VirtualModelController
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import inverse_kinematics
from hexapod_gym.robot.servo_map import radians_to_ticks

ControlMode = Literal["compensated", "uncompensated"]
CommandLike = GaitCommand | np.ndarray | tuple | list | None


@dataclass(frozen=True)
class ControllerDiagnostics:
    """Internal signals of one :meth:`PostureController.step`.

    tick, time_s: step index and controller time (tick * control_period_s) [s].
    mode: "compensated" or "uncompensated"; params_mode: "standing" or "walking".
    posture: the posture estimate (height, roll, pitch, contacts, measured feet, forces).
    setpoints: h_d, phi_d, theta_d in force for this step.
    vmc_updated: True if the VMC and distribution ran on this step.
    vmc_output: (3,) [F_VMC [N], M_phi [N·m], M_theta [N·m]] (held between VMC updates).
    vmc_error: (3,) [e_z [m], e_phi, e_theta [rad]] of the last VMC update.
    distribution_case: "standing" / "tripod" / "all_six" / "reuse_previous" (last update;
        with the general distribution or an invalid force reading "general" / "none").
    distribution_legs: (6,) bool, legs the forces were distributed over.
    force_setpoints_n: (6,) setpoints used by the leg controllers, residual and limits applied.
    gait_swing: (6,) bool, phases inferred from this step's gait z command.
    leg_swing: (6,) bool, phases the leg controllers used (from the last distribution).
    gait_phase: position in the gait half cycle in [0, 1); gait_active: gait cycling.
    gait_foot_positions_m: (6, 3) nominal gait feet x_d, y_d, z_d in {B} [m].
    delta_z_m: (6,) leg controller adjustment z_r - z_d [m] (0 uncompensated).
    delta_p_m: (6,) leg controller output before saturation [m].
    leg_saturated: (6,) bool.
    delta_z_residual_m, force_setpoint_residual_n: the residuals applied (zeros if None).
    foot_targets_m: (6, 3) IK targets requested [m]; ik_targets_m: after workspace clamping.
    ik_reachable: (6,) bool, False where IK had to clamp the target.
    joint_angles_rad: (6, 3); ik_goal_ticks: (18,) int64 ticks of the IK solution;
    ticks_in_range: (18,) bool (IK ticks within 0..1023);
    goal_ticks: (18,) int64 sent to the servos (after the ServoDriver interpolation).
    force_valid: (6,) bool, the force readings the controller trusted this step (all True
        unless ``step(force_valid=...)`` said otherwise).
    degraded: True when fewer than 3 legs are in stance (gait_swing False) with a valid
        reading: a caller should stop the gait and stand.
    """

    tick: int
    time_s: float
    mode: ControlMode
    params_mode: str
    posture: PostureEstimate
    setpoints: Setpoints
    vmc_updated: bool
    vmc_output: np.ndarray
    vmc_error: np.ndarray
    distribution_case: DistributionCase
    distribution_legs: np.ndarray
    force_setpoints_n: np.ndarray
    gait_swing: np.ndarray
    leg_swing: np.ndarray
    gait_phase: float
    gait_active: bool
    gait_foot_positions_m: np.ndarray
    delta_z_m: np.ndarray
    delta_p_m: np.ndarray
    leg_saturated: np.ndarray
    delta_z_residual_m: np.ndarray
    force_setpoint_residual_n: np.ndarray
    foot_targets_m: np.ndarray
    ik_targets_m: np.ndarray
    ik_reachable: np.ndarray
    joint_angles_rad: np.ndarray
    ik_goal_ticks: np.ndarray
    ticks_in_range: np.ndarray
    goal_ticks: np.ndarray
    force_valid: np.ndarray | None = None
    degraded: bool = False


def degraded_support(gait_swing: np.ndarray, force_valid: np.ndarray | None) -> bool:
    """True when fewer than 3 legs are in stance with a valid force reading."""
    stance = ~np.asarray(gait_swing, dtype=bool)
    if force_valid is not None:
        stance = stance & force_valid
    return int(np.count_nonzero(stance)) < 3


def check_force_valid(force_valid: np.ndarray | None) -> np.ndarray | None:
    """(6,) bool copy of a force validity mask, or None (None or all valid: the unchanged
    controller). ValueError for a wrong shape or a non-boolean array."""
    if force_valid is None:
        return None
    v = np.asarray(force_valid)
    if v.shape != (geometry.N_LEGS,):
        raise ValueError(f"force_valid must have shape (6,), got {v.shape}")
    if v.dtype != bool:
        if not np.isin(v, (0, 1)).all():
            raise ValueError(f"force_valid must be booleans, got {v}")
        v = v.astype(bool)
    return None if v.all() else v.copy()


def foot_z_residual(action: np.ndarray, limit_m: float) -> np.ndarray | None:
    """The controller's residual hook for a residual-mode action in [-1, 1]: ``limit_m *
    action`` [m] per leg, or None for an all-zero action (so a zero action is the classical
    controller bit for bit). The env, the batched controller and the rollout's trained-model
    policy all turn actions into residuals here."""
    return limit_m * action if action.any() else None


class PostureController:
    """Figure 7.4 posture controller: sensors (ticks, IMU, foot forces) -> 18 goal ticks.

    params: a :class:`PostureParams` set, or "standing" / "walking" for the defaults
        (Tables 6.1-6.3 / 7.1-7.4). Its ``mode`` picks the standing (Chapter 6) or walking
        (Chapter 7) distribution and leg controllers.
    mode: "compensated" (posture control on) or "uncompensated" (gait + IK only, Δz = 0).
    control_period_s: servo-loop period [s], the dt of the leg controllers and of the gait.
    """

    def __init__(
        self,
        params: PostureParams | str = "standing",
        mode: ControlMode = "compensated",
        control_period_s: float = 0.01,
    ) -> None:
        if isinstance(params, str):
            params = params_for(params)  # type: ignore[arg-type]
        if not isinstance(params, PostureParams):
            raise TypeError(f"params must be a PostureParams or a mode name, got {params!r}")
        if mode not in ("compensated", "uncompensated"):
            raise ValueError(f"mode must be 'compensated' or 'uncompensated', got {mode!r}")
        if not (control_period_s > 0 and math.isfinite(control_period_s)):
            raise ValueError(f"control_period_s must be finite and > 0, got {control_period_s}")
        self.params = params
        self.mode: ControlMode = mode
        self.control_period_s = float(control_period_s)

        self._gait = make_gait(params.gait, params.distribution.stance_threshold_m)
        self._estimator = PostureEstimator(params.posture)
        self._vmc = VirtualModelController(params.vmc)
        self._distributor = ForceDistributor(params.distribution, params.mode)
        self._leg: StandingLegForceController | WalkingLegForceController
        if params.mode == "standing":
            self._leg = StandingLegForceController(params.leg)
        else:
            self._leg = WalkingLegForceController(params.leg, self._gait.nominal_foot_z_m)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Reset every block's state and restore the parameter set's setpoints."""
        self._gait.reset()
        self._estimator.reset()
        self._vmc.reset()
        self._distributor.reset()
        self._leg.reset()
        self._setpoints = self.params.setpoints
        self._tick = 0
        # Sum of (dt_s - control_period_s) over the steps given an explicit dt_s: exactly 0.0
        # on a fixed-period loop, so its clock stays tick * control_period_s bit for bit.
        self._time_offset_s = 0.0
        self._next_vmc_time = 0.0
        self._vmc_out = np.zeros(3)
        self._vmc_err = np.zeros(3)
        self._case: DistributionCase = "standing" if self.params.mode == "standing" else "all_six"
        self._dist_legs = np.ones(geometry.N_LEGS, dtype=bool)
        self._base_setpoints = np.zeros(geometry.N_LEGS)  # distributed, before the limits
        self._leg_swing = np.zeros(geometry.N_LEGS, dtype=bool)
        self._servo_goal: np.ndarray | None = None  # interpolated goal [ticks], float
        self._last_gait_swing = np.zeros(geometry.N_LEGS, dtype=bool)
        self._force_valid: np.ndarray | None = None
        self._diag: ControllerDiagnostics | None = None

    @property
    def setpoints(self) -> Setpoints:
        """The posture setpoints h_d [m], phi_d, theta_d [rad] in force."""
        return self._setpoints

    def set_setpoints(
        self,
        height_m: float | None = None,
        roll_rad: float | None = None,
        pitch_rad: float | None = None,
    ) -> Setpoints:
        """Change any of h_d [m], phi_d, theta_d [rad] at run time (used by step tests)."""
        s = self._setpoints
        self._setpoints = Setpoints(
            height_m=s.height_m if height_m is None else float(height_m),
            roll_rad=s.roll_rad if roll_rad is None else float(roll_rad),
            pitch_rad=s.pitch_rad if pitch_rad is None else float(pitch_rad),
        )
        return self._setpoints

    @property
    def time_s(self) -> float:
        """Controller time [s]: steps taken times control_period_s; on a variable-period loop
        (explicit ``dt_s``) the time of the last step plus one control_period_s."""
        return self._tick * self.control_period_s + self._time_offset_s

    @property
    def diagnostics(self) -> ControllerDiagnostics | None:
        """The internal signals of the last step (None before the first)."""
        return self._diag

    @property
    def nominal_foot_positions_m(self) -> np.ndarray:
        """(6, 3) standing foot positions of the gait in {B} [m]."""
        return self._gait.nominal_foot_positions_m

    def standing_goal_ticks(self) -> np.ndarray:
        """(18,) goal ticks of the nominal standing pose (IK of the gait's nominal feet)."""
        ik = inverse_kinematics(self._gait.nominal_foot_positions_m)
        return radians_to_ticks(ik.joint_angles_rad).goal_ticks

    # ------------------------------------------------------------------ step
    def step(
        self,
        present_ticks: np.ndarray,
        imu: ImuReading,
        foot_forces_n: np.ndarray,
        command: CommandLike = None,
        *,
        delta_z_residual_m: np.ndarray | None = None,
        force_setpoint_residual_n: np.ndarray | None = None,
        dt_s: float | None = None,
        gait_dt_s: float | None = None,
        force_valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """One servo-loop tick: sensors -> (18,) int64 goal ticks in 0..1023.

        present_ticks: (18,) present servo positions [ticks], leg-major.
        imu: :class:`ImuReading` (orientation of {B}, world z up).
        foot_forces_n: (6, 3) foot forces in the sensor frames [N] (z along the tibia).
        command: gait velocity command (GaitCommand or [vx, vy, yaw_rate]; None = stand).
        delta_z_residual_m, force_setpoint_residual_n: optional (6,) residual hooks.
        dt_s: this iteration's Δt_k = t_k - t_{k-1} [s] (eq 6.48 / 7.21) for a loop whose period
            varies, like hexapod_ros' main loop blocked by its interpolation (§6.1.4.2); None =
            control_period_s. The gait, the leg force controllers' integration, the slew limit
            and the controller clock (so the 20 Hz VMC schedule) advance by it.
        gait_dt_s: how far the gait advances [s] if not by dt: hexapod_ros advances its gait one
            iteration per main-loop pass whatever the pass took (gait.cpp), so a variable loop
            passes ``params.gait.iteration_period_s`` here.
        force_valid: (6,) bool, False for a leg whose force reading is invalid (module
            docstring); None = all valid (unchanged behaviour).
        Raises ValueError (with the offending input named) for wrong shapes or NaN/inf.
        """
        ticks = _check_array(present_ticks, (geometry.N_SERVOS,), "present_ticks")
        if ((ticks < geometry.MIN_TICK) | (ticks > geometry.MAX_TICK)).any():
            raise ValueError(f"present_ticks outside 0..1023: {ticks}")
        quat = _check_imu(imu)
        forces = _check_array(foot_forces_n, (geometry.N_LEGS, 3), "foot_forces_n")
        cmd = GaitCommand.coerce(command)
        valid = check_force_valid(force_valid)
        self._force_valid = valid
        dz_res = (
            None
            if delta_z_residual_m is None
            else _check_array(delta_z_residual_m, (geometry.N_LEGS,), "delta_z_residual_m")
        )
        f_res = (
            None
            if force_setpoint_residual_n is None
            else _check_array(force_setpoint_residual_n, (geometry.N_LEGS,),
                              "force_setpoint_residual_n")
        )

        if dt_s is None:
            dt = self.control_period_s
        else:
            dt = float(dt_s)
            if not (dt > 0 and math.isfinite(dt)):
                raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        if gait_dt_s is not None and not (gait_dt_s > 0 and math.isfinite(gait_dt_s)):
            raise ValueError(f"gait_dt_s must be finite and > 0, got {gait_dt_s}")
        if dt_s is not None and self._tick > 0:
            # t_k = t_{k-1} + Δt_k; the first sample is t = 0 whatever its Δt
            self._time_offset_s += dt - self.control_period_s
        t = self.time_s
        gait = self._gait.step(dt if gait_dt_s is None else float(gait_dt_s), cmd)
        posture = self._estimator.update(ticks, quat, forces)
        z_d = gait.foot_positions_m[:, 2]
        compensated = self.mode == "compensated"

        self._last_gait_swing = gait.swing.copy()
        vmc_updated = compensated and self.vmc_due(t)
        if vmc_updated:
            self._update_vmc(t, posture, gait.swing)

        zeros6 = np.zeros(geometry.N_LEGS)
        if compensated:
            f_base = self._base_setpoints if f_res is None else self._base_setpoints + f_res
            f_set = limit_setpoints(f_base, self.params.distribution)
            leg_out = self._update_legs(dt, f_set, posture.foot_force_z_n, z_d, valid)
            delta_z, delta_p, saturated = leg_out.delta_z_m, leg_out.delta_p_m, leg_out.saturated
        else:
            f_set = zeros6.copy()
            delta_z, delta_p = zeros6.copy(), zeros6.copy()
            saturated = np.zeros(geometry.N_LEGS, dtype=bool)

        z_ref = z_d + delta_z
        if dz_res is not None:
            z_ref = z_ref + dz_res
        targets = gait.foot_positions_m.copy()
        targets[:, 2] = z_ref
        ik = inverse_kinematics(targets)
        tick_res = radians_to_ticks(ik.joint_angles_rad)
        goal = self._interpolate(tick_res.goal_ticks, ticks, dt)

        self._diag = ControllerDiagnostics(
            tick=self._tick,
            time_s=t,
            mode=self.mode,
            params_mode=self.params.mode,
            posture=posture,
            setpoints=self._setpoints,
            vmc_updated=vmc_updated,
            vmc_output=self._vmc_out.copy(),
            vmc_error=self._vmc_err.copy(),
            distribution_case=self._case,
            distribution_legs=self._dist_legs.copy(),
            force_setpoints_n=f_set,
            gait_swing=gait.swing.copy(),
            leg_swing=self._leg_swing.copy(),
            gait_phase=gait.phase,
            gait_active=gait.active,
            gait_foot_positions_m=gait.foot_positions_m,
            delta_z_m=delta_z,
            delta_p_m=delta_p,
            leg_saturated=saturated,
            delta_z_residual_m=zeros6.copy() if dz_res is None else dz_res,
            force_setpoint_residual_n=zeros6.copy() if f_res is None else f_res,
            foot_targets_m=targets,
            ik_targets_m=ik.foot_positions_m,
            ik_reachable=ik.reachable,
            joint_angles_rad=ik.joint_angles_rad,
            ik_goal_ticks=tick_res.goal_ticks,
            ticks_in_range=tick_res.in_range,
            goal_ticks=goal,
            force_valid=np.ones(geometry.N_LEGS, dtype=bool) if valid is None else valid,
            degraded=degraded_support(gait.swing, valid),
        )
        self._tick += 1
        return goal.copy()

    def vmc_due(self, time_s: float) -> bool:
        """True when the 20 Hz posture layer (VMC + force distribution) is due at ``time_s``."""
        return time_s >= self._next_vmc_time - 1e-9

    def update_posture_layer(
        self,
        present_ticks: np.ndarray,
        imu: ImuReading,
        foot_forces_n: np.ndarray,
        time_s: float,
    ) -> bool:
        """Run the posture layer (estimate, VMC, force distribution) alone if it is due at
        ``time_s`` [s] (controller time); True if it ran.

        On the real robot this layer is its own ROS node at 20 Hz (§6.1.4.2), so it keeps its
        rate while hexapod_ros' main loop is blocked by the servo interpolation; the force
        setpoints it publishes are picked up at the next main-loop iteration.
        :func:`hexapod_gym.control.hexapod_ros_loop.run_hexapod_ros_loop` calls this between
        the goal writes of a blocked iteration. The gait's leg phases are those of the last
        :meth:`step`. Raises ValueError for bad readings.
        """
        if self.mode != "compensated" or not self.vmc_due(time_s):
            return False
        ticks = _check_array(present_ticks, (geometry.N_SERVOS,), "present_ticks")
        posture = self._estimator.update(ticks, _check_imu(imu),
                                         _check_array(foot_forces_n, (geometry.N_LEGS, 3),
                                                      "foot_forces_n"))
        self._update_vmc(time_s, posture, self._last_gait_swing)
        return True

    def _update_vmc(self, t: float, posture: PostureEstimate, gait_swing: np.ndarray) -> None:
        """VMC (eq 6.14-6.29) and force distribution at controller time ``t``."""
        # Next update due one VMC period after the previous due time, so the mean rate
        # stays 20 Hz when control_period_s does not divide 0.05 s.
        period = self.params.vmc.period_s
        while self._next_vmc_time <= t + 1e-9:
            self._next_vmc_time += period
        out = self._vmc.update(
            self._setpoints, posture.height_m, posture.roll_rad, posture.pitch_rad
        )
        self._vmc_out = out.as_array()
        self._vmc_err = out.error.copy()
        dist = self._distributor.distribute(
            self._vmc_out, posture.foot_positions_m[:, :2], ~gait_swing, self._force_valid
        )
        self._case = dist.case
        self._dist_legs = dist.legs.copy()
        self._base_setpoints = dist.unlimited_n.copy()
        self._leg_swing = ~dist.stance

    def _interpolate(self, ik_ticks: np.ndarray, present_ticks: np.ndarray,
                     dt: float) -> np.ndarray:
        """hexapod_ros ServoDriver interpolation as a slew limit (see module docstring)."""
        rate = self.params.servo.interpolation_ticks_per_s
        if rate is None:
            return ik_ticks
        if self._servo_goal is None:
            self._servo_goal = present_ticks.astype(float).copy()
        max_step = rate * dt
        self._servo_goal = self._servo_goal + np.clip(
            ik_ticks - self._servo_goal, -max_step, max_step
        )
        return np.clip(np.rint(self._servo_goal), geometry.MIN_TICK,
                       geometry.MAX_TICK).astype(np.int64)

    def _update_legs(
        self, dt: float, f_set: np.ndarray, f_meas: np.ndarray, z_d: np.ndarray,
        valid: np.ndarray | None = None,
    ) -> LegForceOutput:
        if isinstance(self._leg, WalkingLegForceController):
            return self._leg.update(dt, f_set, f_meas, z_d, self._leg_swing, valid)
        return self._leg.update(dt, f_set, f_meas, z_d, valid)


def _check_array(x: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be numeric with shape {shape}: {exc}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or inf: {a}")
    return a


def _check_imu(imu: ImuReading) -> np.ndarray:
    q = getattr(imu, "quaternion_wxyz", None)
    if q is None:
        raise ValueError(f"imu must be an ImuReading with quaternion_wxyz, got {type(imu)!r}")
    q = _check_array(q, (4,), "imu.quaternion_wxyz")
    if np.linalg.norm(q) < 1e-9:
        raise ValueError("imu.quaternion_wxyz has zero norm")
    return q
