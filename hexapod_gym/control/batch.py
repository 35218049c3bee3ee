"""The Figure 7.4 posture controller for N robots at once: ``BatchPostureController``.

The same blocks as :class:`~hexapod_gym.control.posture_controller.PostureController`, with a
leading robot axis on the hot ones - posture estimation (forward kinematics of the present
ticks, contacts, height), the single leg force controllers (:func:`~hexapod_gym.control.
leg_force.integrate`, :func:`~.standing_law`, :func:`~.walking_law`, state (N, 6)), the IK and
the tick mapping ((N, 6, 3) -> (N, 18)) and the ServoDriver slew limit ((N, 18)). The gait
engine (a small state machine) and the 20 Hz VMC and force distribution (case logic, run on
one period in five) stay one block object per robot. Row i computes exactly what robot i's
own PostureController computes, bit for bit, for any N (every batched operation is
elementwise; the height's mean over the feet in contact is numpy's own reduction per robot).

It serves the vector env (:mod:`hexapod_gym.envs.vector`): :meth:`robot` gives robot i a
:class:`RobotController` view with the single controller's interface (``reset``,
``set_setpoints``, ``setpoints``, ``time_s``, ``diagnostics``, ``step``), so the single env's
episode loop runs on it unchanged. The vector env first calls :meth:`step_robots` with every
stepping robot's readings (one batched computation), then steps each robot's episode, whose
``controller.step`` call returns that robot's precomputed goals. A view stepped on its own (no
batched result pending) computes its row alone, so it is a PostureController in every respect
the episode core uses. Fixed control period only (no ``dt_s``/``gait_dt_s``: hexapod_ros'
variable loop uses the scalar controller).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.force_distribution import ForceDistributor, limit_setpoints
from hexapod_gym.control.gait import GaitCommand, make_gait
from hexapod_gym.control.leg_force import hold_invalid, integrate, standing_law, walking_law
from hexapod_gym.control.params import PostureParams, Setpoints, params_for
from hexapod_gym.control.posture import PostureEstimate, body_height
from hexapod_gym.control.posture_controller import (
    CommandLike,
    ControllerDiagnostics,
    ControlMode,
    _check_array,
    check_force_valid,
    degraded_support,
    foot_z_residual,
)
from hexapod_gym.control.vmc import VirtualModelController
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import forward_kinematics, inverse_kinematics
from hexapod_gym.robot.rotations import roll_pitch_from_quaternion
from hexapod_gym.robot.servo_map import radians_to_ticks, ticks_to_radians

__all__ = ["BatchPostureController", "RobotController"]


class BatchPostureController:
    """N Figure 7.4 posture controllers with one parameter set, stepped as a batch.

    params: a :class:`PostureParams` set or "standing" / "walking".
    mode: "compensated" or "uncompensated" (as PostureController).
    control_period_s: servo-loop period [s], the dt of the leg controllers and of the gait.
    n_robots: N >= 1.

    :meth:`step` takes (R, 18) present ticks, R IMU readings, (R, 6, 3) foot forces [N], R gait
    commands and optional (R, 6) foot z residuals [m] for the robots ``rows`` (R distinct
    indices, default all N) and returns their (R, 18) int64 goal ticks; the other robots'
    state does not move.
    """

    def __init__(
        self,
        params: PostureParams | str = "standing",
        mode: ControlMode = "compensated",
        control_period_s: float = 0.01,
        n_robots: int = 1,
    ) -> None:
        if isinstance(params, str):
            params = params_for(params)  # type: ignore[arg-type]
        if not isinstance(params, PostureParams):
            raise TypeError(f"params must be a PostureParams or a mode name, got {params!r}")
        if mode not in ("compensated", "uncompensated"):
            raise ValueError(f"mode must be 'compensated' or 'uncompensated', got {mode!r}")
        if not (control_period_s > 0 and math.isfinite(control_period_s)):
            raise ValueError(f"control_period_s must be finite and > 0, got {control_period_s}")
        if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or \
                n_robots < 1:
            raise ValueError(f"n_robots must be an integer >= 1, got {n_robots!r}")
        self.params = params
        self.mode: ControlMode = mode
        self.control_period_s = float(control_period_s)
        self.n_robots = n = int(n_robots)
        self._gaits = [make_gait(params.gait, params.distribution.stance_threshold_m)
                       for _ in range(n)]
        self._vmcs = [VirtualModelController(params.vmc) for _ in range(n)]
        self._distributors = [ForceDistributor(params.distribution, params.mode)
                              for _ in range(n)]
        self._walking = params.mode == "walking"
        self._nominal_z = np.full(geometry.N_LEGS, self._gaits[0].nominal_foot_z_m, dtype=float)
        self._views = [RobotController(self, i) for i in range(n)]
        # per-robot state, (N, ...) arrays and lists
        self._tick = np.zeros(n, dtype=np.int64)
        self._next_vmc_time = np.zeros(n)
        self._setpoints: list[Setpoints] = [params.setpoints] * n
        self._last_height: list[float | None] = [None] * n
        self._vmc_out = np.zeros((n, 3))
        self._vmc_err = np.zeros((n, 3))
        self._case: list[str] = [self._initial_case()] * n
        self._dist_legs = np.ones((n, geometry.N_LEGS), dtype=bool)
        self._base_setpoints = np.zeros((n, geometry.N_LEGS))
        self._leg_swing = np.zeros((n, geometry.N_LEGS), dtype=bool)
        self._servo_goal = np.zeros((n, geometry.N_SERVOS))
        self._servo_goal_set = np.zeros(n, dtype=bool)
        self._i = np.zeros((n, geometry.N_LEGS))
        self._e_f_prev = np.zeros((n, geometry.N_LEGS))
        self._e_s_prev = np.zeros((n, geometry.N_LEGS))
        self._e_c_prev = np.zeros((n, geometry.N_LEGS))
        self._dp_last = np.zeros((n, geometry.N_LEGS))
        self._dz_last = np.zeros((n, geometry.N_LEGS))
        self._swing_prev = np.zeros((n, geometry.N_LEGS), dtype=bool)
        self._force_valid: list[np.ndarray | None] = [None] * n
        self._diag: list[ControllerDiagnostics | None] = [None] * n
        self._pending: list[tuple | None] = [None] * n

    def _initial_case(self) -> str:
        return "standing" if self.params.mode == "standing" else "all_six"

    # ------------------------------------------------------------------ state
    def robot(self, i: int) -> RobotController:
        """Robot i's view: the single PostureController interface on row i."""
        return self._views[self._row(i)]

    def _row(self, i: int) -> int:
        i = int(i)
        if not 0 <= i < self.n_robots:
            raise IndexError(f"robot index {i} out of range for {self.n_robots} robots")
        return i

    def reset(self, rows: Sequence[int] | None = None) -> None:
        """Reset the controllers of ``rows`` (default all): every block's state, the
        parameter set's setpoints (as PostureController.reset)."""
        for i in (range(self.n_robots) if rows is None else [self._row(r) for r in rows]):
            self._gaits[i].reset()
            self._vmcs[i].reset()
            self._distributors[i].reset()
            self._tick[i] = 0
            self._next_vmc_time[i] = 0.0
            self._setpoints[i] = self.params.setpoints
            self._last_height[i] = None
            self._vmc_out[i] = 0.0
            self._vmc_err[i] = 0.0
            self._case[i] = self._initial_case()
            self._dist_legs[i] = True
            self._base_setpoints[i] = 0.0
            self._leg_swing[i] = False
            self._servo_goal[i] = 0.0
            self._servo_goal_set[i] = False
            self._i[i] = 0.0
            self._e_f_prev[i] = 0.0
            self._e_s_prev[i] = 0.0
            self._e_c_prev[i] = 0.0
            self._dp_last[i] = 0.0
            self._dz_last[i] = 0.0
            self._swing_prev[i] = False
            self._force_valid[i] = None
            self._diag[i] = None
            self._pending[i] = None

    # ------------------------------------------------------------------ batched step
    def step(
        self,
        present_ticks: np.ndarray,
        imus: Sequence[ImuReading],
        foot_forces_n: np.ndarray,
        commands: Sequence[CommandLike] | None = None,
        *,
        delta_z_residual_m: Sequence[np.ndarray | None] | np.ndarray | None = None,
        rows: Sequence[int] | None = None,
        force_valid: Sequence[np.ndarray | None] | np.ndarray | None = None,
    ) -> np.ndarray:
        """One servo-loop tick of robots ``rows``: sensors -> (R, 18) int64 goal ticks.

        present_ticks: (R, 18) [ticks]; imus: R ImuReadings; foot_forces_n: (R, 6, 3) [N];
        commands: R gait commands (None: all stand); delta_z_residual_m: None, an (R, 6) array
        [m], or R entries each (6,) or None (no residual for that robot); force_valid: None
        (all valid), an (R, 6) bool array or R entries each (6,) bool or None (as
        PostureController.step's ``force_valid``).
        Raises ValueError naming the robot for a wrong shape or NaN/inf.
        """
        idx = list(range(self.n_robots)) if rows is None else [self._row(r) for r in rows]
        r = len(idx)
        if len(set(idx)) != r:
            raise ValueError(f"rows must be distinct robot indices, got {idx}")
        ticks = np.asarray(present_ticks, dtype=float)
        forces = np.asarray(foot_forces_n, dtype=float)
        if ticks.shape != (r, geometry.N_SERVOS):
            raise ValueError(f"present_ticks must have shape ({r}, 18), got {ticks.shape}")
        if forces.shape != (r, geometry.N_LEGS, 3):
            raise ValueError(f"foot_forces_n must have shape ({r}, 6, 3), got {forces.shape}")
        if len(imus) != r:
            raise ValueError(f"imus: one per robot: expected {r}, got {len(imus)}")
        cmds = [None] * r if commands is None else list(commands)
        if len(cmds) != r:
            raise ValueError(f"commands: one per robot: expected {r}, got {len(cmds)}")
        if delta_z_residual_m is None:
            dz = [None] * r
        else:
            dz = list(delta_z_residual_m)
            if len(dz) != r:
                raise ValueError(f"delta_z_residual_m: one per robot: expected {r}, "
                                 f"got {len(dz)}")
        if force_valid is None:
            fv: list = [None] * r
        else:
            fv = list(force_valid)
            if len(fv) != r:
                raise ValueError(f"force_valid: one per robot: expected {r}, got {len(fv)}")
        # Validation on the stacked arrays (the scalar controller's checks, once per batch);
        # a failure is reported for the first robot it concerns.
        def fail(bad: np.ndarray, what: str) -> None:
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(f"robot {idx[k]}: {what}")

        bad = ~np.isfinite(ticks).all(axis=1)
        if bad.any():
            fail(bad, f"present_ticks contains NaN or inf: {ticks[np.flatnonzero(bad)[0]]}")
        bad = ((ticks < geometry.MIN_TICK) | (ticks > geometry.MAX_TICK)).any(axis=1)
        if bad.any():
            fail(bad, f"present_ticks outside 0..1023: {ticks[np.flatnonzero(bad)[0]]}")
        bad = ~np.isfinite(forces).all(axis=(1, 2))
        if bad.any():
            fail(bad, f"foot_forces_n contains NaN or inf: {forces[np.flatnonzero(bad)[0]]}")
        quats = []
        for k, imu in enumerate(imus):
            q = getattr(imu, "quaternion_wxyz", None)
            if q is None:
                raise ValueError(f"robot {idx[k]}: imu must be an ImuReading with "
                                 f"quaternion_wxyz, got {type(imu)!r}")
            quats.append(q)
        try:
            quat = np.asarray(quats, dtype=float)
        except (TypeError, ValueError):
            quat = np.zeros((0,))
        if quat.shape != (r, 4):
            for k, q in enumerate(quats):
                if np.shape(q) != (4,):
                    raise ValueError(f"robot {idx[k]}: imu.quaternion_wxyz must have shape "
                                     f"(4,), got {np.shape(q)}")
        bad = ~np.isfinite(quat).all(axis=1)
        if bad.any():
            fail(bad, f"imu.quaternion_wxyz contains NaN or inf: {quat[np.flatnonzero(bad)[0]]}")
        bad = np.linalg.norm(quat, axis=1) < 1e-9
        if bad.any():
            fail(bad, "imu.quaternion_wxyz has zero norm")
        inputs = []
        for k, i in enumerate(idx):
            try:
                self._force_valid[i] = check_force_valid(fv[k])
                cmd = GaitCommand.coerce(cmds[k])
                res = (None if dz[k] is None
                       else _check_array(dz[k], (geometry.N_LEGS,), "delta_z_residual_m"))
            except ValueError as exc:
                raise ValueError(f"robot {i}: {exc}") from None
            inputs.append((None, quat[k], None, cmd, res))
        return self._compute(idx, inputs, ticks, forces)

    def step_robots(self, rows: Sequence[int], envs: Sequence[Any],
                    actions: Sequence[np.ndarray]) -> None:
        """Precompute this period's goals of the residual-mode envs ``envs`` (robots ``rows``)
        from their episodes' sensor readings, commands and actions (the env's clipping and
        residual scaling); each env's next ``step(action)`` then takes them from its view."""
        ticks, imus, forces, cmds, dz = [], [], [], [], []
        readings = []
        for env, a in zip(envs, actions, strict=True):
            ep = env._episode
            if ep is None:
                raise RuntimeError("call reset() first")
            s = ep.sensors
            readings.append(s)
            ticks.append(s.present_ticks)
            imus.append(s.imu)
            forces.append(s.foot_forces_n)
            cmds.append(ep.command)
            a = env._check_action(a)
            dz.append(foot_z_residual(a, env.residual_limit_m))
        goals = self.step(np.stack(ticks), imus, np.stack(forces), cmds,
                          delta_z_residual_m=dz, rows=rows)
        for k, i in enumerate(rows):
            self._pending[i] = (readings[k], goals[k], dz[k])

    def _compute(self, idx: list[int], inputs: list[tuple], ticks: np.ndarray,
                 forces: np.ndarray) -> np.ndarray:
        """The batched tick: ``inputs`` per robot (-, quaternion, -, GaitCommand, residual or
        None), ``ticks`` (R, 18) and ``forces`` (R, 6, 3) float, all checked."""
        p = self.params
        dt = self.control_period_s
        r = len(idx)
        rows = np.asarray(idx, dtype=np.intp)
        compensated = self.mode == "compensated"
        # --- gait engine: one per robot
        gaits = [self._gaits[i].step(dt, inp[3]) for i, inp in zip(idx, inputs)]
        feet_d = np.stack([o.foot_positions_m for o in gaits])  # (R, 6, 3)
        gait_swing = np.stack([o.swing for o in gaits])  # (R, 6)
        z_d = feet_d[:, :, 2]
        # --- posture estimation, batched: FK of the present ticks, contacts, height
        feet_m = forward_kinematics(ticks_to_radians(ticks).reshape(r, geometry.N_LEGS, 3))
        fz = forces[:, :, 2].copy()
        contact = fz > p.posture.contact_threshold_n
        use = contact if p.posture.height_from_contact_feet else np.ones_like(contact)
        n_use = np.count_nonzero(use, axis=1)
        postures: list[PostureEstimate] = []
        for k, i in enumerate(idx):
            n = int(n_use[k])
            # the height is a mean over a few feet: numpy's own reduction per robot (a batched
            # masked sum would add in another order and differ in the last bit)
            if n > 0:
                h = body_height(feet_m[k], use[k])
            elif self._last_height[i] is not None:
                h = self._last_height[i]
            else:
                h = body_height(feet_m[k])
            self._last_height[i] = h
            roll, pitch = roll_pitch_from_quaternion(inputs[k][1])
            postures.append(PostureEstimate(h, roll, pitch, contact[k], n, feet_m[k], fz[k]))
        # --- VMC + force distribution (20 Hz), per robot when due
        times = self._tick[rows] * self.control_period_s
        vmc_updated = np.zeros(r, dtype=bool)
        if compensated:
            for k, i in enumerate(idx):
                t = float(times[k])
                if t >= self._next_vmc_time[i] - 1e-9:
                    vmc_updated[k] = True
                    self._update_vmc(i, t, postures[k], gait_swing[k])
        # --- leg force controllers, batched
        zeros = np.zeros((r, geometry.N_LEGS))
        res = np.stack([zeros[0] if inp[4] is None else inp[4] for inp in inputs])
        if compensated:
            f_set = limit_setpoints(self._base_setpoints[rows], p.distribution)
            e_c_old = self._e_c_prev[rows]  # (a copy: fancy indexing) for held legs
            integral = integrate(p.leg, dt, self._i[rows], self._e_f_prev[rows],
                                 e_c_old, self._e_s_prev[rows],
                                 self._swing_prev[rows] if self._walking else None)
            if self._walking:
                self._swing_prev[rows] = self._leg_swing[rows]
            if self._walking:
                e_f, dp, z_t, z_r, e_s, e_c = walking_law(
                    p.leg, self._nominal_z, integral, f_set, fz, z_d, self._leg_swing[rows])
                delta_z, saturated = z_r - z_d, z_r != z_t
                self._e_c_prev[rows] = e_c
            else:
                e_f, dp, dz, e_s = standing_law(p.leg, integral, f_set, fz)
                delta_z, saturated = dz, dz != dp
            valid_rows = [self._force_valid[i] for i in idx]
            if any(v is not None for v in valid_rows):
                valid = np.stack([np.ones(geometry.N_LEGS, dtype=bool) if v is None else v
                                  for v in valid_rows])
                old = [self._i[rows], self._e_f_prev[rows], self._e_s_prev[rows],
                       self._dp_last[rows], self._dz_last[rows]]
                new = [integral, e_f, e_s, dp, delta_z]
                if self._walking:
                    old.append(e_c_old)
                    new.append(e_c)
                held = hold_invalid(valid, tuple(new), tuple(old))
                integral, e_f, e_s, dp, delta_z = held[:5]
                if self._walking:
                    self._e_c_prev[rows] = held[5]
                    saturated = np.where(valid, saturated, False)
                else:
                    saturated = delta_z != dp
            self._i[rows] = integral
            self._e_f_prev[rows] = e_f
            self._e_s_prev[rows] = e_s
            self._dp_last[rows] = dp
            self._dz_last[rows] = delta_z
            delta_p = dp
        else:
            f_set = zeros.copy()
            delta_z, delta_p = zeros.copy(), zeros.copy()
            saturated = np.zeros((r, geometry.N_LEGS), dtype=bool)
        # --- IK and ticks, batched
        z_ref = z_d + delta_z
        has_res = np.array([inp[4] is not None for inp in inputs])
        if has_res.any():
            z_ref = np.where(has_res[:, None], z_ref + res, z_ref)
        targets = feet_d.copy()
        targets[:, :, 2] = z_ref
        ik = inverse_kinematics(targets)
        reach_all = ik.reachable.all(axis=1)
        ik_targets = np.where(reach_all[:, None, None], targets, ik.foot_positions_m)
        tick_res = radians_to_ticks(ik.joint_angles_rad)
        goals = self._interpolate(rows, tick_res.goal_ticks, ticks)
        # --- diagnostics, per robot
        for k, i in enumerate(idx):
            gk = gaits[k]
            self._diag[i] = ControllerDiagnostics(
                tick=int(self._tick[i]),
                time_s=float(times[k]),
                mode=self.mode,
                params_mode=p.mode,
                posture=postures[k],
                setpoints=self._setpoints[i],
                vmc_updated=bool(vmc_updated[k]),
                vmc_output=self._vmc_out[i].copy(),
                vmc_error=self._vmc_err[i].copy(),
                distribution_case=self._case[i],  # type: ignore[arg-type]
                distribution_legs=self._dist_legs[i].copy(),
                force_setpoints_n=f_set[k],
                gait_swing=gk.swing.copy(),
                leg_swing=self._leg_swing[i].copy(),
                gait_phase=gk.phase,
                gait_active=gk.active,
                gait_foot_positions_m=gk.foot_positions_m,
                delta_z_m=delta_z[k],
                delta_p_m=delta_p[k],
                leg_saturated=saturated[k],
                delta_z_residual_m=res[k].copy(),
                force_setpoint_residual_n=zeros[k].copy(),
                foot_targets_m=targets[k],
                ik_targets_m=ik_targets[k],
                ik_reachable=ik.reachable[k],
                joint_angles_rad=ik.joint_angles_rad[k],
                ik_goal_ticks=tick_res.goal_ticks.reshape(r, geometry.N_SERVOS)[k],
                ticks_in_range=tick_res.in_range.reshape(r, geometry.N_SERVOS)[k],
                goal_ticks=goals[k],
                force_valid=(np.ones(geometry.N_LEGS, dtype=bool) if self._force_valid[i] is None
                             else self._force_valid[i].copy()),
                degraded=degraded_support(gk.swing, self._force_valid[i]),
            )
            self._tick[i] += 1
        return goals.copy()

    def _update_vmc(self, i: int, t: float, posture: PostureEstimate,
                    gait_swing: np.ndarray) -> None:
        """VMC (eq 6.14-6.29) and force distribution of robot i at its controller time t."""
        period = self.params.vmc.period_s
        while self._next_vmc_time[i] <= t + 1e-9:
            self._next_vmc_time[i] += period
        out = self._vmcs[i].update(self._setpoints[i], posture.height_m, posture.roll_rad,
                                   posture.pitch_rad)
        self._vmc_out[i] = out.as_array()
        self._vmc_err[i] = out.error
        dist = self._distributors[i].distribute(self._vmc_out[i].copy(),
                                                posture.foot_positions_m[:, :2], ~gait_swing,
                                                self._force_valid[i])
        self._case[i] = dist.case
        self._dist_legs[i] = dist.legs
        self._base_setpoints[i] = dist.unlimited_n
        self._leg_swing[i] = ~dist.stance

    def _interpolate(self, rows: np.ndarray, ik_ticks: np.ndarray,
                     present_ticks: np.ndarray) -> np.ndarray:
        """hexapod_ros ServoDriver slew limit, (R, 18) (see posture_controller)."""
        rate = self.params.servo.interpolation_ticks_per_s
        if rate is None:
            return ik_ticks
        fresh = ~self._servo_goal_set[rows]
        if fresh.any():
            self._servo_goal[rows[fresh]] = present_ticks[fresh]
            self._servo_goal_set[rows[fresh]] = True
        max_step = rate * self.control_period_s
        goal = self._servo_goal[rows]
        goal = goal + np.clip(ik_ticks - goal, -max_step, max_step)
        self._servo_goal[rows] = goal
        return np.clip(np.rint(goal), geometry.MIN_TICK, geometry.MAX_TICK).astype(np.int64)

    # ------------------------------------------------------------------ one robot
    def _take_pending(self, i: int, present_ticks: np.ndarray, imu: ImuReading,
                      foot_forces_n: np.ndarray, residual: np.ndarray | None,
                      command: CommandLike,
                      force_valid: np.ndarray | None = None) -> np.ndarray:
        pending = self._pending[i]
        if pending is None:
            return self.step(np.asarray(present_ticks, dtype=float)[None],
                             [imu], np.asarray(foot_forces_n, dtype=float)[None], [command],
                             delta_z_residual_m=[residual], rows=[i],
                             force_valid=[force_valid])[0]
        if check_force_valid(force_valid) is not None:
            raise RuntimeError(f"robot {i}: the batched controller step was computed with all "
                               f"force readings valid; step the batch with force_valid")
        self._pending[i] = None
        reading, goal, res = pending
        same = (present_ticks is reading.present_ticks and imu is reading.imu
                and foot_forces_n is reading.foot_forces_n
                and (res is None) == (residual is None)
                and (res is None or np.array_equal(res, residual)))
        if not same:
            raise RuntimeError(f"robot {i}: the batched controller step was computed for other "
                               f"readings or residuals than this step's")
        return goal.copy()


class RobotController:
    """Robot i of a :class:`BatchPostureController`, with the single controller's interface
    (what :class:`~hexapod_gym.episode.core.Episode` and the posture task use)."""

    def __init__(self, batch: BatchPostureController, index: int) -> None:
        self.batch = batch
        self.index = index

    @property
    def params(self) -> PostureParams:
        return self.batch.params

    @property
    def mode(self) -> ControlMode:
        return self.batch.mode

    @property
    def control_period_s(self) -> float:
        return self.batch.control_period_s

    def reset(self) -> None:
        """Reset this robot's controller state (as PostureController.reset)."""
        self.batch.reset([self.index])

    @property
    def setpoints(self) -> Setpoints:
        """The posture setpoints h_d [m], phi_d, theta_d [rad] in force."""
        return self.batch._setpoints[self.index]

    def set_setpoints(self, height_m: float | None = None, roll_rad: float | None = None,
                      pitch_rad: float | None = None) -> Setpoints:
        """Change any of h_d [m], phi_d, theta_d [rad] (as PostureController.set_setpoints)."""
        s = self.batch._setpoints[self.index]
        new = Setpoints(
            height_m=s.height_m if height_m is None else float(height_m),
            roll_rad=s.roll_rad if roll_rad is None else float(roll_rad),
            pitch_rad=s.pitch_rad if pitch_rad is None else float(pitch_rad),
        )
        self.batch._setpoints[self.index] = new
        return new

    @property
    def time_s(self) -> float:
        """Controller time [s]: steps taken times control_period_s."""
        return int(self.batch._tick[self.index]) * self.batch.control_period_s

    @property
    def diagnostics(self) -> ControllerDiagnostics | None:
        """The internal signals of this robot's last step (None before the first)."""
        return self.batch._diag[self.index]

    @property
    def nominal_foot_positions_m(self) -> np.ndarray:
        """(6, 3) standing foot positions of the gait in {B} [m]."""
        return self.batch._gaits[self.index].nominal_foot_positions_m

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
        """One tick of this robot: its precomputed batched result (see
        :meth:`BatchPostureController.step_robots`), or its row computed alone."""
        if force_setpoint_residual_n is not None or dt_s is not None or gait_dt_s is not None:
            raise ValueError("the batched controller takes no force_setpoint_residual_n, dt_s "
                             "or gait_dt_s (fixed-period loop, foot z residual only); use "
                             "PostureController")
        return self.batch._take_pending(self.index, present_ticks, imu, foot_forces_n,
                                        delta_z_residual_m, command, force_valid)

