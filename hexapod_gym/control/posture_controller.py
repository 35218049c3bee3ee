"""The composite posture controller of Figure 7.4 (Tikam 2018): one compiled controller over
N robots, and the single robot's interface to it.

:class:`BatchPostureController` steps N robots at once: one tick of every robot is one call
of the numba kernel :func:`hexapod_gym.core.controller.controller_step` over explicit
(N, ...) state arrays, with no per-robot Python. :class:`PostureController` is that
controller at N = 1 - the env, the scenarios, the real backend's rollout and hexapod_ros'
blocking loop all drive it - and :meth:`BatchPostureController.robot` gives robot i of a
batch the same interface (:class:`RobotController`). The per-block numpy classes
(:mod:`~hexapod_gym.control.gait`, :mod:`~hexapod_gym.control.posture`,
:mod:`~hexapod_gym.control.vmc`, :mod:`~hexapod_gym.control.force_distribution`,
:mod:`~hexapod_gym.control.leg_force`) are the readable statement of each block; the kernels
do their operations in their order and equal the composed numpy controller they replaced bit
for bit (its recorded inputs and outputs: ``tests/core/test_controller_kernels.py``,
``tests/core/test_loop_fixtures.py``).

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

Variable loop period (hexapod_ros' main loop, blocked by its interpolation, §6.1.4.2):
``step(..., dt_s=Δt_k)`` integrates the leg controllers and the slew limit over Δt_k and
advances the controller clock by it (so the 20 Hz VMC schedule); ``gait_dt_s`` advances the
gait by its own step; :meth:`PostureController.update_posture_layer` runs the 20 Hz posture
layer alone between ticks.

The controller is deterministic: no randomness anywhere.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.force_distribution import DistributionCase
from hexapod_gym.control.gait import GaitCommand, PhaseGait, make_gait
from hexapod_gym.control.params import PostureParams, Setpoints, params_for
from hexapod_gym.control.posture import PostureEstimate
from hexapod_gym.control.vmc import VirtualModelController
from hexapod_gym.core import controller as kern
from hexapod_gym.core.distribution import CASE_ALL_SIX, CASE_STANDING, CASES
from hexapod_gym.core.gait import PHASE, TRIPOD, gait_param_vector
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import inverse_kinematics
from hexapod_gym.robot.servo_map import radians_to_ticks

__all__ = ["BatchPostureController", "CommandLike", "ControlMode", "ControllerDiagnostics",
           "PostureController", "RobotController", "check_force_valid", "degraded_support",
           "foot_z_residual"]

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


_N6, _N18 = geometry.N_LEGS, geometry.N_SERVOS
_LO_TICK, _HI_TICK = float(geometry.MIN_TICK), float(geometry.MAX_TICK)


def _c(a: np.ndarray) -> np.ndarray:
    """``a`` as a writable C-contiguous array (the one array type the kernels are compiled
    for: a read-only or strided input would compile another specialisation)."""
    return a if a.flags.c_contiguous and a.flags.writeable else np.array(a, order="C")


def _cols(layout: dict[str, tuple[int, int]], name: str) -> slice:
    off, size = layout[name]
    return slice(off, off + size)


_IS_TICK, _FS_TOFF = kern.IS["tick"][0], kern.FS["t_off"][0]


class _AloneBuffers:
    """Preallocated (1, ...) kernel inputs and outputs of a robot stepped alone."""

    def __init__(self) -> None:
        self.row = np.zeros(1, dtype=np.int64)
        self.ticks = np.zeros((1, _N18))
        self.quat = np.zeros((1, 4))
        self.forces = np.zeros((1, _N6, 3))
        self.cmds = np.zeros((1, 3))
        self.res = np.zeros((1, _N6))
        self.has_res = np.zeros(1, dtype=bool)
        self.fres = np.zeros((1, _N6))
        self.has_fres = np.zeros(1, dtype=bool)
        self.fv = np.ones((1, _N6), dtype=bool)
        self.goals = np.zeros((1, _N18), dtype=np.int64)


#: ControllerDiagnostics / PostureEstimate fields read from the kernel's diagnostics rows:
#: (field, row "f" / "b" / "i" (float, bool, int64), columns, shape or None)
_DIAG_ARRAYS: tuple[tuple[str, str, slice, tuple[int, int] | None], ...] = tuple(
    (name, src, _cols(layout, col), shape)
    for name, src, layout, col, shape in (
        ("contact", "b", kern.BD, "contact", None),
        ("foot_positions_m", "f", kern.FD, "feet", (_N6, 3)),
        ("foot_force_z_n", "f", kern.FD, "fz", None),
        ("vmc_output", "f", kern.FD, "vmc_out", None),
        ("vmc_error", "f", kern.FD, "vmc_err", None),
        ("distribution_legs", "b", kern.BD, "dist_legs", None),
        ("force_setpoints_n", "f", kern.FD, "f_set", None),
        ("gait_swing", "b", kern.BD, "gait_swing", None),
        ("leg_swing", "b", kern.BD, "leg_swing", None),
        ("gait_foot_positions_m", "f", kern.FD, "gait_feet", (_N6, 3)),
        ("delta_z_m", "f", kern.FD, "dz", None),
        ("delta_p_m", "f", kern.FD, "dp", None),
        ("leg_saturated", "b", kern.BD, "sat", None),
        ("delta_z_residual_m", "f", kern.FD, "res", None),
        ("force_setpoint_residual_n", "f", kern.FD, "fres", None),
        ("foot_targets_m", "f", kern.FD, "targets", (_N6, 3)),
        ("ik_targets_m", "f", kern.FD, "ik_targets", (_N6, 3)),
        ("ik_reachable", "b", kern.BD, "reach", None),
        ("joint_angles_rad", "f", kern.FD, "q", (_N6, 3)),
        ("ik_goal_ticks", "i", kern.ID, "ik_ticks", None),
        ("ticks_in_range", "b", kern.BD, "in_range", None),
        ("goal_ticks", "i", kern.ID, "goal", None),
        ("force_valid", "b", kern.BD, "force_valid", None),
    ))
#: scalar fields: (field, row, column); distribution_case is the case's code here
_DIAG_SCALARS: tuple[tuple[str, str, int], ...] = tuple(
    (name, src, layout[col][0]) for name, src, layout, col in (
        ("height_m", "f", kern.FD, "height"), ("roll_rad", "f", kern.FD, "roll"),
        ("pitch_rad", "f", kern.FD, "pitch"), ("n_height_feet", "i", kern.ID, "n_feet"),
        ("tick", "i", kern.ID, "tick"), ("time_s", "f", kern.FD, "time"),
        ("vmc_updated", "b", kern.BD, "vmc_updated"),
        ("distribution_case", "i", kern.ID, "case"), ("gait_phase", "f", kern.FD, "phase"),
        ("gait_active", "b", kern.BD, "active"), ("degraded", "b", kern.BD, "degraded")))
_POSTURE_FIELDS = ("height_m", "roll_rad", "pitch_rad", "contact", "n_height_feet",
                   "foot_positions_m", "foot_force_z_n")
_FD_SETPOINTS = _cols(kern.FD, "setpoints")


#: field -> (row, columns, shape) of the array fields, field -> (row, column) of the scalars
_DIAG_ARRAY_OF = {name: (src, sl, shape) for name, src, sl, shape in _DIAG_ARRAYS}
_DIAG_SCALAR_OF = {name: (src, col) for name, src, col in _DIAG_SCALARS}


#: the fields with a dataclass default, i.e. a class attribute: built with the snapshot
_DIAG_DEFAULTED = tuple(f.name for f in dataclasses.fields(ControllerDiagnostics)
                        if f.default is not dataclasses.MISSING)


class _KernelDiagnostics(ControllerDiagnostics):
    """A :class:`ControllerDiagnostics` over a snapshot of the kernel's diagnostics rows of
    one step: each field is built on first access (a tick reads three or four of the thirty),
    then kept. The same values, types and shapes as the dataclass built field by field."""

    def __getattr__(self, name: str) -> Any:  # only for fields not built yet
        d = self.__dict__
        rows = d.get("_rows")
        if rows is None or name.startswith("__"):
            raise AttributeError(name)
        if name in _DIAG_ARRAY_OF:
            src, sl, shape = _DIAG_ARRAY_OF[name]
            value: Any = rows[src][sl] if shape is None else rows[src][sl].reshape(shape)
        elif name == "distribution_case":
            src, col = _DIAG_SCALAR_OF[name]
            value = CASES[rows[src][col].item()]
        elif name in _DIAG_SCALAR_OF:
            src, col = _DIAG_SCALAR_OF[name]
            value = rows[src][col].item()
        elif name == "posture":
            # the frozen dataclass filled without its field-by-field __setattr__ (it has no
            # __post_init__: the same instance as its constructor gives)
            value = object.__new__(PostureEstimate)
            value.__dict__.update({k: getattr(self, k) for k in _POSTURE_FIELDS})
        elif name == "setpoints":
            sp = rows["f"][_FD_SETPOINTS]
            value = Setpoints(float(sp[0]), float(sp[1]), float(sp[2]))
        else:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        d[name] = value
        return value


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
        self._alone: _AloneBuffers | None = None
        self.reset()

    def _pack_params(self, params: PostureParams, mode: str, dt: float) -> None:
        """The kernels' parameter vectors, from the dataclasses with the reference blocks'
        own expressions (the same floats)."""
        gait = make_gait(params.gait, params.distribution.stance_threshold_m)
        self._gait = gait
        #: True when the gait engine is a phase gait (§8.3.1), False for the tripod
        self.phase_gait = isinstance(gait, PhaseGait)
        self._nominal = gait.nominal_foot_positions_m
        if self.phase_gait:
            offsets = np.asarray(gait.phase_offsets, dtype=float)
        else:
            offsets = np.zeros(_N6)
        self._gait_kind = PHASE if self.phase_gait else TRIPOD
        self._gp_cache: dict[float, np.ndarray] = {}
        self._gp = self._gait_vector(dt)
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
            nom_z=gait.nominal_foot_z_m, period=dt)
        self._cp_cache: dict[float, np.ndarray] = {dt: self._cp}
        self._legs, self._servos, self._kin = kern.leg_geometry()

    def _gait_vector(self, dt: float) -> np.ndarray:
        """The gait kernel's parameters for a gait step of dt [s] (the constants the gait
        classes compute per step from dt, with their expressions: the same floats)."""
        gp = self._gp_cache.get(dt)
        if gp is not None:
            return gp
        gait, g = self._gait, self.params.gait
        kw: dict[str, float] = {}
        if self.phase_gait:
            kw = {"ramp": dt / gait.swing_period_s, "dpsi": dt / gait.cycle_s,
                  "duty": gait.duty_factor, "stride_scale": gait.stride_scale,
                  "max_amplitude_m": g.max_stride_amplitude_m}
        iterations = dt / g.iteration_period_s
        gp = gait_param_vector(
            alpha=1.0 - (1.0 - g.smoothing) ** iterations, iterations=iterations,
            velocity_division_s=g.velocity_division_s, cycle_length=float(g.cycle_length),
            travel_threshold_m=g.travel_threshold_m, travel_threshold_rad=g.travel_threshold_rad,
            leg_lift_m=g.leg_lift_m,
            stance_z_m=float(np.asarray(gait.nominal_foot_z_m, dtype=float)
                             + gait.stance_threshold_m), **kw)
        if len(self._gp_cache) < 64:
            self._gp_cache[dt] = gp
        return gp

    def _control_vector(self, dt: float) -> np.ndarray:
        """The control parameters for a tick of dt [s]: the leg controllers' integration step
        and the slew limit's ``interpolation_ticks_per_s * dt`` (eq 6.48 / 7.21, §6.1.4.2)."""
        cp = self._cp_cache.get(dt)
        if cp is not None:
            return cp
        cp = self._cp.copy()
        cp[kern.C_DT] = dt
        rate = self.params.servo.interpolation_ticks_per_s
        cp[kern.C_MAX_STEP] = 0.0 if rate is None else rate * dt
        if len(self._cp_cache) < 64:
            self._cp_cache[dt] = cp
        return cp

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
        force_setpoint_residual_n: Sequence[np.ndarray | None] | np.ndarray | None = None,
        dt_s: float | None = None,
        gait_dt_s: float | None = None,
    ) -> np.ndarray:
        """One servo-loop tick of robots ``rows``: sensors -> (R, 18) int64 goal ticks.

        present_ticks: (R, 18) [ticks]; imus: R ImuReadings; foot_forces_n: (R, 6, 3) [N];
        commands: R gait commands or an (R, 3) array [vx, vy, yaw_rate] (None: all stand);
        delta_z_residual_m: None, an (R, 6) array [m], or R entries each (6,) or None (no
        residual for that robot); force_valid: None (all valid), an (R, 6) bool array or R
        entries each (6,) bool or None (as :meth:`PostureController.step`'s);
        force_setpoint_residual_n: as delta_z_residual_m, (6,) [N] per robot added to the
        distributed setpoints before the Table 7.3 limits.
        dt_s: this tick's Δt_k [s] for every robot of the call (a variable-period loop; see
        :meth:`PostureController.step`); None = control_period_s. gait_dt_s: how far the gait
        advances [s] if not by dt_s.
        Raises ValueError naming the robot for a wrong shape or NaN/inf.
        """
        cp, gp = self._cp, self._gp
        if dt_s is not None or gait_dt_s is not None:
            cp, gp = self._period_vectors(dt_s, gait_dt_s)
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
        if force_setpoint_residual_n is not None and len(force_setpoint_residual_n) != r:
            raise ValueError(f"force_setpoint_residual_n: one per robot: expected {r}, "
                             f"got {len(force_setpoint_residual_n)}")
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
        res, has_res = self._residual_array(delta_z_residual_m, idx, "delta_z_residual_m")
        fres, has_fres = self._residual_array(force_setpoint_residual_n, idx,
                                              "force_setpoint_residual_n")
        if dt_s is not None:
            # t_k = t_{k-1} + Δt_k: the clock's offset from tick * control_period_s (the
            # first sample is t = 0 whatever its Δt)
            started = idx[self._is[idx, kern.IS["tick"][0]] > 0]
            self._fs[started, kern.FS["t_off"][0]] += cp[kern.C_DT] - self.control_period_s
        goals = np.empty((r, _N18), dtype=np.int64)
        kern.controller_step(idx, cp, self._gait_kind, gp, self._nominal,
                             self._offsets, self._tripod_a, self._coef, self._legs, self._servos,
                             self._kin, ticks, quat, forces, cmds, res, has_res, fres, has_fres,
                             fv, self._fs, self._bs, self._is, self._fd, self._bd, self._id,
                             goals)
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

    def _period_vectors(self, dt_s: float | None,
                        gait_dt_s: float | None) -> tuple[np.ndarray, np.ndarray]:
        """The control and gait parameter vectors of a tick of dt_s [s] (None: the control
        period) with the gait advanced by gait_dt_s (None: by dt); ValueError for a
        non-finite or non-positive period."""
        for name, v in (("dt_s", dt_s), ("gait_dt_s", gait_dt_s)):
            if v is not None and not (isinstance(v, (int, float, np.floating, np.integer))
                                      and v > 0 and math.isfinite(v)):
                raise ValueError(f"{name} must be finite and > 0, got {v}")
        dt = self.control_period_s if dt_s is None else float(dt_s)
        return (self._control_vector(dt),
                self._gait_vector(dt if gait_dt_s is None else float(gait_dt_s)))

    @staticmethod
    def _residual_array(dz, idx: np.ndarray,
                        name: str = "delta_z_residual_m") -> tuple[np.ndarray, np.ndarray]:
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
                res[k] = _check_array(d, (_N6,), name)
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

    # ------------------------------------------------------------------ posture layer alone
    def _time_s(self, i: int) -> float:
        """Robot i's controller clock [s]: tick * control_period_s plus the offset of a
        variable-period loop (exactly 0.0 on a fixed one)."""
        return (int(self._is[i, kern.IS["tick"][0]]) * self.control_period_s
                + float(self._fs[i, kern.FS["t_off"][0]]))

    def _vmc_due(self, i: int, time_s: float) -> bool:
        return bool(time_s >= self._fs[i, kern.FS["next_vmc"][0]] - 1e-9)

    def posture_layer(self, present_ticks: np.ndarray, imus: Sequence[ImuReading],
                      foot_forces_n: np.ndarray, time_s: Sequence[float] | np.ndarray,
                      rows: Sequence[int] | None = None) -> np.ndarray:
        """The 20 Hz posture layer alone (estimate, VMC, force distribution) of robots
        ``rows`` at their controller times ``time_s`` (R,) [s], where it is due; (R,) bool,
        True where it ran. The gait's leg phases and the force validity are those of each
        robot's last :meth:`step` (all stance and valid before the first). Readings as
        :meth:`step`'s; ValueError naming the robot for a bad one."""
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
        t = np.asarray(time_s, dtype=float).reshape(-1)
        if t.shape != (r,) or not np.isfinite(t).all():
            raise ValueError(f"time_s must be {r} finite times [s], got {time_s!r}")
        quats = [getattr(imu, "quaternion_wxyz", None) for imu in imus]
        try:
            quat = _c(np.asarray(quats, dtype=float))
        except (TypeError, ValueError):
            quat = np.zeros((0,))
        if quat.shape != (r, 4) or not kern.inputs_ok(ticks, forces, quat, _LO_TICK,
                                                               _HI_TICK):
            self._check_readings(idx, ticks, forces, imus, quats, quat)
        has = self._has_diag[idx]
        gswing = self._bd[idx][:, _cols(kern.BD, "gait_swing")] & has[:, None]
        fv = self._bd[idx][:, _cols(kern.BD, "force_valid")] | ~has[:, None]
        ran = np.zeros(r, dtype=bool)
        kern.posture_layer_step(idx, self._cp, self._coef, self._legs, self._servos, self._kin,
                                ticks, quat, forces, _c(gswing), _c(fv), _c(t), self._fs,
                                self._bs, self._is, ran)
        return ran

    def standing_goal_ticks(self) -> np.ndarray:
        """(18,) goal ticks of the nominal standing pose (IK of the gait's nominal feet)."""
        ik = inverse_kinematics(self._nominal)
        return radians_to_ticks(ik.joint_angles_rad).goal_ticks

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
        # one copy of each diagnostics row; the fields are built from these private copies
        diag = object.__new__(_KernelDiagnostics)
        diag.__dict__.update(
            _rows={"f": self._fd[i].copy(), "b": self._bd[i].copy(), "i": self._id[i].copy()},
            mode=self.mode, params_mode=self.params.mode)
        for name in _DIAG_DEFAULTED:  # a class attribute would shadow __getattr__
            diag.__getattr__(name)
        self._diag_cache[i] = (key, diag)
        return diag

    # ------------------------------------------------------------------ one robot
    def _step_alone(self, i: int, present_ticks: np.ndarray, imu: ImuReading,
                    foot_forces_n: np.ndarray, command: CommandLike,
                    residual: np.ndarray | None, f_residual: np.ndarray | None,
                    dt_s: float | None, gait_dt_s: float | None,
                    force_valid: np.ndarray | None) -> np.ndarray:
        """Robot i's tick computed alone (the single controller's step): the readings go into
        preallocated (1, ...) rows and through the kernels' checks; a failed check takes the
        single controller's checks, whose ValueError names the input."""
        a = self._alone
        if a is None:
            a = self._alone = _AloneBuffers()
        try:
            ticks = np.asarray(present_ticks, dtype=float)
            forces = np.asarray(foot_forces_n, dtype=float)
            quat = np.asarray(imu.quaternion_wxyz, dtype=float)
            fast = ticks.shape == (_N18,) and forces.shape == (_N6, 3) and quat.shape == (4,)
        except (AttributeError, TypeError, ValueError):
            fast = False
        if fast:
            a.ticks[0] = ticks
            a.forces[0] = forces
            a.quat[0] = quat
            fast = kern.inputs_ok(a.ticks, a.forces, a.quat, _LO_TICK, _HI_TICK)
        if not fast:
            self._check_alone(present_ticks, imu, foot_forces_n)
            raise AssertionError("unreachable: the readings passed the single checks")
        if type(command) is GaitCommand:  # checked finite on construction
            a.cmds[0, 0], a.cmds[0, 1], a.cmds[0, 2] = (command.vx_m_s, command.vy_m_s,
                                                        command.yaw_rate_rad_s)
        elif command is None:
            a.cmds[0] = 0.0
        else:
            a.cmds[0] = GaitCommand.coerce(command).as_array()
        valid = check_force_valid(force_valid)
        if valid is None:
            a.fv[0] = True
        else:
            a.fv[0] = valid
        a.has_res[0] = residual is not None
        if residual is not None:
            a.res[0] = _check_array(residual, (_N6,), "delta_z_residual_m")
        a.has_fres[0] = f_residual is not None
        if f_residual is not None:
            a.fres[0] = _check_array(f_residual, (_N6,), "force_setpoint_residual_n")
        cp, gp = self._cp, self._gp
        if dt_s is not None or gait_dt_s is not None:
            cp, gp = self._period_vectors(dt_s, gait_dt_s)
            if dt_s is not None and self._is[i, _IS_TICK] > 0:
                self._fs[i, _FS_TOFF] += cp[kern.C_DT] - self.control_period_s
        a.row[0] = i
        kern.controller_step(a.row, cp, self._gait_kind, gp, self._nominal, self._offsets,
                             self._tripod_a, self._coef, self._legs, self._servos, self._kin,
                             a.ticks, a.quat, a.forces, a.cmds, a.res, a.has_res, a.fres,
                             a.has_fres, a.fv, self._fs, self._bs, self._is, self._fd, self._bd,
                             self._id, a.goals)
        self._has_diag[i] = True
        self._stepno[i] += 1
        return a.goals[0].copy()

    @staticmethod
    def _check_alone(present_ticks: np.ndarray, imu: ImuReading,
                     foot_forces_n: np.ndarray) -> None:
        """The single controller's checks of one robot's readings (ValueError naming the
        input)."""
        ticks = _check_array(present_ticks, (_N18,), "present_ticks")
        if ((ticks < geometry.MIN_TICK) | (ticks > geometry.MAX_TICK)).any():
            raise ValueError(f"present_ticks outside 0..1023: {ticks}")
        _check_imu(imu)
        _check_array(foot_forces_n, (_N6, 3), "foot_forces_n")

    def _take_pending(self, i: int, present_ticks: np.ndarray, imu: ImuReading,
                      foot_forces_n: np.ndarray, residual: np.ndarray | None,
                      command: CommandLike,
                      force_valid: np.ndarray | None = None) -> np.ndarray:
        pending = self._pending[i]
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
        """Controller time [s]: steps taken times control_period_s; on a variable-period loop
        (explicit ``dt_s``) the time of the last step plus one control_period_s."""
        return self.batch._time_s(self.index)

    @property
    def diagnostics(self) -> ControllerDiagnostics | None:
        """The internal signals of this robot's last step (None before the first)."""
        return self.batch._diagnostics(self.index)

    @property
    def nominal_foot_positions_m(self) -> np.ndarray:
        """(6, 3) standing foot positions of the gait in {B} [m]."""
        return self.batch._nominal.copy()

    def standing_goal_ticks(self) -> np.ndarray:
        """(18,) goal ticks of the nominal standing pose (IK of the gait's nominal feet)."""
        return self.batch.standing_goal_ticks()

    def vmc_due(self, time_s: float) -> bool:
        """True when the 20 Hz posture layer (VMC + force distribution) is due at ``time_s``."""
        return self.batch._vmc_due(self.index, time_s)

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
        ticks = _check_array(present_ticks, (_N18,), "present_ticks")
        forces = _check_array(foot_forces_n, (_N6, 3), "foot_forces_n")
        _check_imu(imu)
        return bool(self.batch.posture_layer(ticks[None], [imu], forces[None], [time_s],
                                             rows=[self.index])[0])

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

        A robot of a batch returns its precomputed batched result (see
        :meth:`BatchPostureController.step_robots`) if there is one, else its row computed
        alone.
        """
        pending = self.batch._pending[self.index]
        if pending is None or force_setpoint_residual_n is not None or dt_s is not None \
                or gait_dt_s is not None:
            if pending is not None:
                raise RuntimeError(f"robot {self.index}: the batched controller step was "
                                   f"computed without force_setpoint_residual_n, dt_s or "
                                   f"gait_dt_s")
            return self.batch._step_alone(self.index, present_ticks, imu, foot_forces_n,
                                          command, delta_z_residual_m,
                                          force_setpoint_residual_n, dt_s, gait_dt_s,
                                          force_valid)
        return self.batch._take_pending(self.index, present_ticks, imu, foot_forces_n,
                                        delta_z_residual_m, command, force_valid)



class PostureController(RobotController):
    """Figure 7.4 posture controller: sensors (ticks, IMU, foot forces) -> 18 goal ticks.

    The compiled controller at N = 1 (:class:`BatchPostureController` with one robot; the
    module docstring gives the blocks and rates).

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
        super().__init__(BatchPostureController(params, mode, control_period_s, 1), 0)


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
