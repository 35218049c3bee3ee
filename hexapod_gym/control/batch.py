"""The Figure 7.4 posture controller for N robots at once: ``BatchPostureController``.

The same blocks as :class:`~hexapod_gym.control.posture_controller.PostureController` (the
reference), compiled: one tick of every robot is one call of the numba kernel
:func:`hexapod_gym.core.controller.controller_step` over explicit (N, ...) state arrays - the
gait engine (tripod or phase gaits), the posture estimate (forward kinematics of the present
ticks, contacts, height), the 20 Hz VMC (eq 6.14-6.29) and force distribution (eq 6.35 / 7.2,
the §7.2.3.2 cases, the general support-set method), the single leg force controllers (eq
6.48 / 7.21, the Table 7.3 limits, gain scheduling, the hold of invalid readings), the IK, the
tick mapping and the ServoDriver slew limit, with no per-robot Python. This class checks the
inputs (one kernel, :func:`~hexapod_gym.core.controller.inputs_ok`; numpy's checks and their
messages when it fails), unpacks the parameter dataclasses into the kernels' float vectors,
holds the state and builds each robot's :class:`ControllerDiagnostics` when it is asked for
(from the kernel's diagnostics rows, once per step). What is left per robot in Python is the
interface's: reading the R ImuReading / GaitCommand objects and residual entries into arrays
(one list comprehension each; an (R, 3) command array or an (R, 6) residual array skips it).
Row i computes exactly what robot i's own PostureController computes, bit for bit, for any N
(``tests/control/test_batch_controller.py``; the recorded fixtures of the numpy implementation
this replaced: ``tests/core/test_controller_kernels.py``).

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
from hexapod_gym.control.gait import GaitCommand, PhaseGait, make_gait
from hexapod_gym.control.params import PostureParams, Setpoints, params_for
from hexapod_gym.control.posture import PostureEstimate
from hexapod_gym.control.posture_controller import (
    CommandLike,
    ControllerDiagnostics,
    ControlMode,
    _check_array,
    check_force_valid,
    foot_z_residual,
)
from hexapod_gym.control.vmc import VirtualModelController
from hexapod_gym.core import controller as kern
from hexapod_gym.core.distribution import CASE_ALL_SIX, CASE_STANDING, CASES
from hexapod_gym.core.gait import PHASE, TRIPOD, gait_param_vector
from hexapod_gym.robot import geometry

__all__ = ["BatchPostureController", "RobotController"]

_N6, _N18 = geometry.N_LEGS, geometry.N_SERVOS
_LO_TICK, _HI_TICK = float(geometry.MIN_TICK), float(geometry.MAX_TICK)


def _c(a: np.ndarray) -> np.ndarray:
    """``a`` as a writable C-contiguous array (the one array type the kernels are compiled
    for: a read-only or strided input would compile another specialisation)."""
    return a if a.flags.c_contiguous and a.flags.writeable else np.array(a, order="C")


def _cols(layout: dict[str, tuple[int, int]], name: str) -> slice:
    off, size = layout[name]
    return slice(off, off + size)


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
        self.control_period_s = dt = float(control_period_s)
        self.n_robots = n = int(n_robots)
        self._walking = params.mode == "walking"
        self._pack_params(params, mode, dt)
        self._views = [RobotController(self, i) for i in range(n)]
        a = kern.new_arrays(n)
        self._fs, self._bs, self._is = a["fs"], a["bs"], a["is"]
        self._fd, self._bd, self._id = a["fd"], a["bd"], a["id"]
        self._setpoints: list[Setpoints] = [params.setpoints] * n
        self._has_diag = np.zeros(n, dtype=bool)
        self._stepno = np.zeros(n, dtype=np.int64)  # steps since construction (diag cache)
        self._diag_cache: list[tuple[int, ControllerDiagnostics] | None] = [None] * n
        self._pending: list[tuple | None] = [None] * n
        self.reset()

    def _pack_params(self, params: PostureParams, mode: str, dt: float) -> None:
        """The kernels' parameter vectors, from the dataclasses with the reference blocks'
        own expressions (the same floats)."""
        gait = make_gait(params.gait, params.distribution.stance_threshold_m)
        g = params.gait
        #: True when the gait engine is a phase gait (§8.3.1), False for the tripod
        self.phase_gait = isinstance(gait, PhaseGait)
        self._nominal = gait.nominal_foot_positions_m
        kw: dict[str, float] = {}
        if self.phase_gait:
            kw = {"ramp": dt / gait.swing_period_s, "dpsi": dt / gait.cycle_s,
                  "duty": gait.duty_factor, "stride_scale": gait.stride_scale,
                  "max_amplitude_m": g.max_stride_amplitude_m}
            offsets = np.asarray(gait.phase_offsets, dtype=float)
        else:
            offsets = np.zeros(_N6)
        iterations = dt / g.iteration_period_s
        self._gait_kind = PHASE if self.phase_gait else TRIPOD
        self._gp = gait_param_vector(
            alpha=1.0 - (1.0 - g.smoothing) ** iterations, iterations=iterations,
            velocity_division_s=g.velocity_division_s, cycle_length=float(g.cycle_length),
            travel_threshold_m=g.travel_threshold_m, travel_threshold_rad=g.travel_threshold_rad,
            leg_lift_m=g.leg_lift_m,
            stance_z_m=float(np.asarray(gait.nominal_foot_z_m, dtype=float)
                             + gait.stance_threshold_m), **kw)
        self._offsets = offsets
        self._tripod_a = np.zeros(_N6, dtype=bool)
        self._tripod_a[list(geometry.TRIPOD_A)] = True
        vmc = VirtualModelController(params.vmc)
        pd = vmc._pd
        self._coef = np.stack([pd.k, pd.a, pd.k_nf, pd.ff, vmc._ki, vmc._i_lim]).astype(float)
        leg, dist, rate = params.leg, params.distribution, params.servo.interpolation_ticks_per_s
        self._cp = kern.control_param_vector(
            dt=dt, compensated=float(mode == "compensated"), walking=float(self._walking),
            contact_n=params.posture.contact_threshold_n,
            height_contact=float(params.posture.height_from_contact_feet),
            vmc_period=params.vmc.period_s, vmc_int_on=float(vmc._integral_on),
            general=float(dist.method == "general"), f_min=dist.setpoint_min_n,
            f_max=dist.setpoint_max_n, priority=dist.force_priority, lever=dist.lever_ref_m,
            kp=leg.k_p, ki=leg.k_i, kc=leg.k_c, tt=leg.tracking_time_s, z_lo=leg.z_lower_m,
            z_hi=leg.z_upper_m, e_lim=leg.tracking_error_limit_m,
            sched_p=float(leg.k_p_swing is not None),
            kp_sw=0.0 if leg.k_p_swing is None else leg.k_p_swing,
            sched_i=float(leg.k_i_swing is not None),
            ki_sw=0.0 if leg.k_i_swing is None else leg.k_i_swing,
            slew=float(rate is not None), max_step=0.0 if rate is None else rate * dt,
            nom_z=gait.nominal_foot_z_m)
        self._legs, self._servos, self._kin = kern.leg_geometry()

    def _initial_case(self) -> int:
        return CASE_STANDING if self.params.mode == "standing" else CASE_ALL_SIX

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
        idx = list(range(self.n_robots)) if rows is None else [self._row(r) for r in rows]
        sel = np.asarray(idx, dtype=np.intp)
        for a in (self._fs, self._bs, self._is):
            a[sel] = 0
        sp = self.params.setpoints
        self._fs[np.ix_(sel, np.arange(*_cols(kern.FS, "setpoints").indices(kern.N_FS)))] = \
            (sp.height_m, sp.roll_rad, sp.pitch_rad)
        flags = kern.BS["gait_flags"][0]
        self._bs[sel, flags] = True  # the tripod's swing_a: tripod A swings first
        self._bs[sel, _cols(kern.BS, "dist_legs")] = True
        self._bs[sel, _cols(kern.BS, "prev_legs")] = True
        self._is[sel, kern.IS["case"][0]] = self._initial_case()
        self._has_diag[sel] = False
        for i in idx:
            self._setpoints[i] = sp
            self._diag_cache[i] = None
            self._pending[i] = None

    def _set_setpoints(self, i: int, new: Setpoints) -> None:
        self._setpoints[i] = new
        self._fs[i, _cols(kern.FS, "setpoints")] = (new.height_m, new.roll_rad, new.pitch_rad)

    # ------------------------------------------------------------------ batched step
    def step(
        self,
        present_ticks: np.ndarray,
        imus: Sequence[ImuReading],
        foot_forces_n: np.ndarray,
        commands: Sequence[CommandLike] | np.ndarray | None = None,
        *,
        delta_z_residual_m: Sequence[np.ndarray | None] | np.ndarray | None = None,
        rows: Sequence[int] | None = None,
        force_valid: Sequence[np.ndarray | None] | np.ndarray | None = None,
    ) -> np.ndarray:
        """One servo-loop tick of robots ``rows``: sensors -> (R, 18) int64 goal ticks.

        present_ticks: (R, 18) [ticks]; imus: R ImuReadings; foot_forces_n: (R, 6, 3) [N];
        commands: R gait commands or an (R, 3) array [vx, vy, yaw_rate] (None: all stand);
        delta_z_residual_m: None, an (R, 6) array [m], or R entries each (6,) or None (no
        residual for that robot); force_valid: None (all valid), an (R, 6) bool array or R
        entries each (6,) bool or None (as PostureController.step's ``force_valid``).
        Raises ValueError naming the robot for a wrong shape or NaN/inf.
        """
        idx = self._rows(rows)
        r = len(idx)
        ticks = _c(np.asarray(present_ticks, dtype=float))
        forces = _c(np.asarray(foot_forces_n, dtype=float))
        if ticks.shape != (r, _N18):
            raise ValueError(f"present_ticks must have shape ({r}, 18), got {ticks.shape}")
        if forces.shape != (r, _N6, 3):
            raise ValueError(f"foot_forces_n must have shape ({r}, 6, 3), got {forces.shape}")
        if len(imus) != r:
            raise ValueError(f"imus: one per robot: expected {r}, got {len(imus)}")
        if commands is not None and len(commands) != r:
            raise ValueError(f"commands: one per robot: expected {r}, got {len(commands)}")
        if delta_z_residual_m is not None and len(delta_z_residual_m) != r:
            raise ValueError(f"delta_z_residual_m: one per robot: expected {r}, "
                             f"got {len(delta_z_residual_m)}")
        if force_valid is not None and len(force_valid) != r:
            raise ValueError(f"force_valid: one per robot: expected {r}, got {len(force_valid)}")
        if r == 0:
            return np.empty((0, _N18), dtype=np.int64)
        quats = [getattr(imu, "quaternion_wxyz", None) for imu in imus]
        try:
            quat = _c(np.asarray(quats, dtype=float))
        except (TypeError, ValueError):
            quat = np.zeros((0,))
        if quat.shape != (r, 4) or not kern.inputs_ok(ticks, forces, quat, _LO_TICK,
                                                               _HI_TICK):
            self._check_readings(idx, ticks, forces, imus, quats, quat)
        fv = self._force_valid_array(force_valid, idx)
        cmds = self._command_array(commands, idx)
        res, has_res = self._residual_array(delta_z_residual_m, idx)
        goals = np.empty((r, _N18), dtype=np.int64)
        kern.controller_step(idx, self._cp, self._gait_kind, self._gp, self._nominal,
                             self._offsets, self._tripod_a, self._coef, self._legs, self._servos,
                             self._kin, ticks, quat, forces, cmds, res, has_res, fv, self._fs,
                             self._bs, self._is, self._fd, self._bd, self._id, goals)
        self._has_diag[idx] = True
        self._stepno[idx] += 1
        return goals

    def _rows(self, rows: Sequence[int] | None) -> np.ndarray:
        """The robots of a step, (R,) int64, checked in range and distinct."""
        if rows is None:
            return np.arange(self.n_robots, dtype=np.int64)
        try:
            idx = np.asarray(rows, dtype=np.int64)
            ok = idx.ndim == 1 and bool(((idx >= 0) & (idx < self.n_robots)).all())
        except (TypeError, ValueError):
            ok = False
        if not ok:
            idx = np.asarray([self._row(r) for r in rows], dtype=np.int64)
        if len(set(idx.tolist())) != len(idx):
            raise ValueError(f"rows must be distinct robot indices, got {idx.tolist()}")
        return idx

    @staticmethod
    def _check_readings(idx: np.ndarray, ticks: np.ndarray, forces: np.ndarray,
                        imus: Sequence[ImuReading], quats: list, quat: np.ndarray) -> None:
        """The readings' checks with their messages (the path of a failed fast check);
        raises ValueError for the first robot a failure concerns."""
        r = len(idx)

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
        for k, q in enumerate(quats):
            if q is None:
                raise ValueError(f"robot {idx[k]}: imu must be an ImuReading with "
                                 f"quaternion_wxyz, got {type(imus[k])!r}")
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

    @staticmethod
    def _force_valid_array(force_valid, idx: np.ndarray) -> np.ndarray:
        r = len(idx)
        fv = np.ones((r, _N6), dtype=bool)
        if force_valid is None:
            return fv
        for k, v in enumerate(force_valid):
            try:
                m = check_force_valid(v)
            except ValueError as exc:
                raise ValueError(f"robot {idx[k]}: {exc}") from None
            if m is not None:
                fv[k] = m
        return fv

    @staticmethod
    def _command_array(commands, idx: np.ndarray) -> np.ndarray:
        r = len(idx)
        if commands is None:
            return np.zeros((r, 3))
        if isinstance(commands, np.ndarray) and commands.shape == (r, 3):
            c = _c(np.asarray(commands, dtype=float))
            if np.isfinite(c).all():
                return c
        if all(type(c) is GaitCommand for c in commands):  # checked finite on construction
            return np.array([(c.vx_m_s, c.vy_m_s, c.yaw_rate_rad_s) for c in commands],
                            dtype=float).reshape(r, 3)
        out = np.empty((r, 3))
        for k, c in enumerate(commands):
            if type(c) is GaitCommand:
                out[k, 0], out[k, 1], out[k, 2] = c.vx_m_s, c.vy_m_s, c.yaw_rate_rad_s
                continue
            try:
                c = GaitCommand.coerce(c)
            except ValueError as exc:
                raise ValueError(f"robot {idx[k]}: {exc}") from None
            out[k, 0], out[k, 1], out[k, 2] = c.vx_m_s, c.vy_m_s, c.yaw_rate_rad_s
        return out

    @staticmethod
    def _residual_array(dz, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r = len(idx)
        if dz is None:
            return np.zeros((r, _N6)), np.zeros(r, dtype=bool)
        if isinstance(dz, np.ndarray):
            has = np.ones(r, dtype=bool)
            entries = [dz[k] for k in range(r)]
        else:
            entries = list(dz)
            has = np.array([d is not None for d in entries], dtype=bool)
        if not has.any():
            return np.zeros((r, _N6)), has
        try:  # the common case: (6,) numeric arrays, finite
            if has.all():
                res = np.array(entries, dtype=float)
            else:
                res = np.zeros((r, _N6))
                res[has] = np.array([d for d in entries if d is not None], dtype=float)
            if res.shape == (r, _N6) and np.isfinite(res).all():
                return res, has
        except (TypeError, ValueError):
            pass
        res = np.zeros((r, _N6))
        for k, d in enumerate(entries):  # the checks with their messages
            if d is None:
                continue
            try:
                res[k] = _check_array(d, (_N6,), "delta_z_residual_m")
            except ValueError as exc:
                raise ValueError(f"robot {idx[k]}: {exc}") from None
        return res, has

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

    # ------------------------------------------------------------------ diagnostics
    def _diagnostics(self, i: int) -> ControllerDiagnostics | None:
        """Robot i's ControllerDiagnostics of its last step, built from the kernel's
        diagnostics rows on first access (None before its first step since a reset)."""
        if not self._has_diag[i]:
            return None
        key = int(self._stepno[i])
        cached = self._diag_cache[i]
        if cached is not None and cached[0] == key:
            return cached[1]
        # one copy of each diagnostics row; the fields are views of these private copies
        fd, bd, di = self._fd[i].copy(), self._bd[i].copy(), self._id[i].copy()

        def f(name: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
            v = fd[_cols(kern.FD, name)]
            return v if shape is None else v.reshape(shape)

        def b(name: str) -> np.ndarray:
            return bd[_cols(kern.BD, name)]

        def n(name: str) -> np.ndarray:
            return di[_cols(kern.ID, name)]

        def scalar(layout: dict, arr: np.ndarray, name: str) -> Any:
            return arr[layout[name][0]].item()

        sp = fd[_cols(kern.FD, "setpoints")]
        posture = PostureEstimate(
            height_m=scalar(kern.FD, fd, "height"), roll_rad=scalar(kern.FD, fd, "roll"),
            pitch_rad=scalar(kern.FD, fd, "pitch"), contact=b("contact"),
            n_height_feet=scalar(kern.ID, di, "n_feet"),
            foot_positions_m=f("feet", (_N6, 3)), foot_force_z_n=f("fz"))
        diag = ControllerDiagnostics(
            tick=scalar(kern.ID, di, "tick"),
            time_s=scalar(kern.FD, fd, "time"),
            mode=self.mode,
            params_mode=self.params.mode,
            posture=posture,
            setpoints=Setpoints(float(sp[0]), float(sp[1]), float(sp[2])),
            vmc_updated=scalar(kern.BD, bd, "vmc_updated"),
            vmc_output=f("vmc_out"),
            vmc_error=f("vmc_err"),
            distribution_case=CASES[scalar(kern.ID, di, "case")],  # type: ignore[arg-type]
            distribution_legs=b("dist_legs"),
            force_setpoints_n=f("f_set"),
            gait_swing=b("gait_swing"),
            leg_swing=b("leg_swing"),
            gait_phase=scalar(kern.FD, fd, "phase"),
            gait_active=scalar(kern.BD, bd, "active"),
            gait_foot_positions_m=f("gait_feet", (_N6, 3)),
            delta_z_m=f("dz"),
            delta_p_m=f("dp"),
            leg_saturated=b("sat"),
            delta_z_residual_m=f("res"),
            force_setpoint_residual_n=np.zeros(_N6),
            foot_targets_m=f("targets", (_N6, 3)),
            ik_targets_m=f("ik_targets", (_N6, 3)),
            ik_reachable=b("reach"),
            joint_angles_rad=f("q", (_N6, 3)),
            ik_goal_ticks=n("ik_ticks"),
            ticks_in_range=b("in_range"),
            goal_ticks=n("goal"),
            force_valid=b("force_valid"),
            degraded=scalar(kern.BD, bd, "degraded"),
        )
        self._diag_cache[i] = (key, diag)
        return diag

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
        self.batch._set_setpoints(self.index, new)
        return new

    @property
    def time_s(self) -> float:
        """Controller time [s]: steps taken times control_period_s."""
        return int(self.batch._is[self.index, kern.IS["tick"][0]]) * \
            self.batch.control_period_s

    @property
    def diagnostics(self) -> ControllerDiagnostics | None:
        """The internal signals of this robot's last step (None before the first)."""
        return self.batch._diagnostics(self.index)

    @property
    def nominal_foot_positions_m(self) -> np.ndarray:
        """(6, 3) standing foot positions of the gait in {B} [m]."""
        return self.batch._nominal.copy()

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

