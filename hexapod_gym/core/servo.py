"""The AX-12A servo law of N simulated robots in one compiled kernel (issue 28's array core).

:func:`servo_drive` is one physics step of the 18 servos of every robot in ``rows``: from the
joint angles and rates read at the step's start (the engine's ``qpos`` / ``qvel`` arrays, one
row per simulation), the potentiometer ticks ``rint(CENTER_TICK + sign (q - offset)
TICKS_PER_RAD + zero_error)``, the slewed setpoint (:func:`hexapod_gym.robot.ax12.slew_setpoint`), the
compliance-law torque in tick direction (:func:`hexapod_gym.robot.ax12.servo_torque_nm`; the
table of :class:`~hexapod_gym.robot.ax12.ServoTorque` for whole-tick errors), the energy count
``+= dt |tau| . |omega|``, and the joint torques written into the engine's applied-force row
(minus the explicit gear friction with ``gear_friction="explicit"``; without the speed term
with ``back_emf="implicit"``, which the engine integrates as joint damping), and with the
load-dependent gear friction the joints' friction bound. The operations are those of the numpy
physics step it replaced (``SimulatedServos._servo_drive`` at e0ff118), element by element in
the same order, so the same floats: the MuJoCo fixtures recorded from it
(``tests/core/test_backend_fixtures.py``) and PyBullet's bit-identity digests
(``tests/perf/test_bit_identity.py``) hold. Both engines' backends call it
(:meth:`hexapod_gym.backends.sim_common.SimulatedServos._drive_servos`).

Per-robot parameters are (N,) arrays (domain randomisation draws an actuator per robot); the
torque table of robot r is ``table[r, :table_len[r]]`` (the integer errors ``-span[r] ..
span[r]``). State is passed in and written out; nothing is allocated per robot.
"""

# The clamps are written as comparisons, which keep a NaN as numpy's clip does (not min/max).
# ruff: noqa: PLR1730
from __future__ import annotations

import numpy as np
from numba import njit

from hexapod_gym.robot import geometry

#: Tick of the servo's centre position (float, as the numpy law adds it).
CENTER_TICK = float(geometry.CENTER_TICK)
#: Potentiometer ticks per radian of the output (geometry).
TICKS_PER_RAD = float(geometry.TICKS_PER_RAD)


@njit(cache=True)
def servo_drive(rows, sims, qpos, qvel, qadr, dofs, offset, sign, sign_tpr, zero_error,
                goal, setpoint, whole_tick_goal, slew_on, tc_factor, moving_step,
                table, table_span, margin, punch, ramp, inv_slope, stall, damping, dt,
                implicit_back_emf, explicit_friction, coulomb_nm, load_ratio,
                friction_speed, load_friction_on, backlash, free_speed_tps, gap,
                q_out, qd_out, ticks_out, tau_out, forces_out, energy_j, qfrc, frictionloss):
    """One physics step of the servos of the robots ``rows`` (int64 (R,), indices into the
    (N, ...) state arrays), whose engine rows are ``sims`` (int64 (R,), into qpos, qvel, qfrc
    and frictionloss).

    qpos, qvel: (N, nq), (N, nv) engine state; qadr, dofs: (18,) int64 addresses of the servo
    joints. offset, sign, sign_tpr: (18,) servo map (geometry); zero_error: (N, 18) each
    servo's zero error [ticks] (``SimConfig.servo_zero_error_std_ticks``), added to the
    potentiometer's reading before it rounds. goal, setpoint: (N, 18)
    [ticks]; setpoint is updated in place (slewing) or set to the goal. whole_tick_goal,
    slew_on, implicit_back_emf, explicit_friction, load_friction_on: (N,) bool.
    tc_factor: (N,) ``-expm1(-dt / tau)`` (0 when no time constant); moving_step: (N,) ticks per
    step (inf when no moving speed). table (N, T), table_span (N,) int64: the static torque of
    the whole-tick errors. margin, punch, ramp, inv_slope, stall, damping, coulomb_nm,
    load_ratio, friction_speed: (N,) AX-12A constants (:class:`~hexapod_gym.robot.ax12.
    AX12AParams`); dt [s]: (N,). Outputs: q_out, qd_out, ticks_out, tau_out, forces_out
    (N, 18); energy_j (N,) accumulated; qfrc (N, nv) and frictionloss (N, nv) written at dofs.

    Gear backlash (``backlash`` (N,) [ticks] > 0; robots at 0 skip it, bit for bit): ``gap``
    (N, 18) [ticks] is where the motor side sits in the free play, -b/2..b/2 of the output.
    The motor's side moves at its unloaded speed, ``free_speed_tps`` (N,) [ticks/s, no-load
    speed] times the drive's duty (torque / stall torque, the law before its speed term),
    the output at its own speed; their difference moves the gap each step. The law's torque
    reaches the output only while the relative motion presses one flank (the gap, moved,
    at or beyond its end; it then stays at the end: motor and output turn together); inside
    the play the output gets no servo torque, so a load reversal lets the joint move through
    the play before the gears take it again. The gear friction stays on the output throughout
    (the output gear stays in mesh with its own train stage).
    """
    speed = np.empty(18)
    abs_tau = np.empty(18)
    abs_speed = np.empty(18)
    for k in range(rows.shape[0]):
        r = rows[k]
        m = sims[k]
        for j in range(18):
            q = qpos[m, qadr[j]]
            qd = qvel[m, dofs[j]]
            q_out[r, j] = q
            qd_out[r, j] = qd
            t = q - offset[j]
            t *= sign_tpr[j]
            t += CENTER_TICK
            t += zero_error[r, j]
            ticks_out[r, j] = np.rint(t)
        if slew_on[r]:
            for j in range(18):
                s = setpoint[r, j]
                target = goal[r, j]
                if tc_factor[r] != 0.0:
                    target = s + (target - s) * tc_factor[r]
                if moving_step[r] != np.inf:
                    d = target - s
                    step = moving_step[r]
                    if d < -step:
                        d = -step
                    if d > step:
                        d = step
                    target = s + d
                setpoint[r, j] = target
        else:
            for j in range(18):
                setpoint[r, j] = goal[r, j]
        use_table = whole_tick_goal[r] and not slew_on[r]
        span = table_span[r]
        n_table = 2 * span + 1
        for j in range(18):
            sp = sign[j] * qd_out[r, j]
            speed[j] = sp
            e = setpoint[r, j] - ticks_out[r, j]
            if use_table:
                e += span
                idx = int(e)
                if idx < 0:
                    idx = 0
                elif idx >= n_table:
                    idx = n_table - 1
                tau = table[r, idx]
            else:
                beyond = abs(e) - margin[r]
                duty = beyond * inv_slope[r]
                duty = min(duty, 1.0) if not np.isnan(duty) else duty
                duty *= ramp[r]
                duty += punch[r]
                duty = np.copysign(duty, e)
                if not beyond > 0.0:
                    duty = 0.0
                tau = duty * stall[r]
            engaged = True
            if backlash[r] > 0.0:
                half = 0.5 * backlash[r]
                g = gap[r, j] + (tau / stall[r] * free_speed_tps[r]
                                 - sp * TICKS_PER_RAD) * dt[r]
                engaged = g >= half or g <= -half
                if g > half:
                    g = half
                if g < -half:
                    g = -half
                gap[r, j] = g
            tau -= sp * damping[r]
            if not engaged:
                tau = 0.0
            tau_out[r, j] = tau
            abs_tau[j] = abs(tau)
            abs_speed[j] = abs(sp)
        energy_j[r] += dt[r] * np.dot(abs_tau, abs_speed)
        for j in range(18):
            f = sign[j] * tau_out[r, j]
            qd = qd_out[r, j]
            if implicit_back_emf[r]:
                f += damping[r] * qd
            if explicit_friction[r]:
                f_c = coulomb_nm[r]
                if load_ratio[r] > 0:
                    f_c = f_c + load_ratio[r] * abs(tau_out[r, j])
                v = qd / friction_speed[r]
                if v < -1.0:
                    v = -1.0
                if v > 1.0:
                    v = 1.0
                f -= f_c * v
            forces_out[r, j] = f
            qfrc[m, dofs[j]] = f
            if load_friction_on[r]:
                frictionloss[m, dofs[j]] = coulomb_nm[r] + load_ratio[r] * abs(tau_out[r, j])


@njit(cache=True)
def sample_present(rows, step_count, pp_every, ticks, present):
    """Present positions of the robots ``rows`` whose physics step count is a multiple of
    ``pp_every`` (N,): the ticks of the step's start, clipped to 0..1023 (int64 (N, 18))."""
    for k in range(rows.shape[0]):
        r = rows[k]
        if step_count[r] % pp_every[r] == 0:
            for j in range(18):
                t = ticks[r, j]
                if t < 0.0:
                    t = 0.0
                if t > 1023.0:
                    t = 1023.0
                present[r, j] = np.int64(t)


@njit(cache=True)
def push_goals(rows, goals, latency, control_steps, pending_goal, pending_due, pending_head,
               pending_len, goal, whole_tick_goal):
    """Goal writes of the robots ``rows`` (int64 (R,)), ``goals`` (R, 18) [ticks] (row k is
    robot ``rows[k]``'s, already validated): active at once where ``latency[r]`` is 0 (with
    whole-tick flag ``all(goal == rint(goal))``), else queued in robot r's ring
    (``pending_goal`` (N, L, 18), ``pending_due`` (N, L), from ``pending_head`` (N,), length
    ``pending_len`` (N,); the caller keeps L > the longest queue) with due control period
    ``control_steps[r] + latency[r]`` (``SimulatedServos._write_goal_ticks``)."""
    cap = pending_goal.shape[1]
    for k in range(rows.shape[0]):
        r = rows[k]
        if latency[r] == 0:
            whole = True
            for j in range(18):
                g = float(goals[k, j])
                goal[r, j] = g
                if g != np.rint(g):
                    whole = False
            whole_tick_goal[r] = whole
        else:
            slot = (pending_head[r] + pending_len[r]) % cap
            for j in range(18):
                pending_goal[r, slot, j] = float(goals[k, j])
            pending_due[r, slot] = control_steps[r] + latency[r]
            pending_len[r] += 1


@njit(cache=True)
def activate_due_goals(rows, control_steps, pending_goal, pending_due, pending_head,
                       pending_len, goal, whole_tick_goal):
    """The start of a control period of the robots ``rows``: every queued goal whose due
    period has come becomes the goal, in write order, and the period is counted
    (``SimulatedServos._activate_due_goals``)."""
    cap = pending_goal.shape[1]
    for k in range(rows.shape[0]):
        r = rows[k]
        while pending_len[r] > 0 and pending_due[r, pending_head[r]] <= control_steps[r]:
            h = pending_head[r]
            whole = True
            for j in range(18):
                g = pending_goal[r, h, j]
                goal[r, j] = g
                if g != np.rint(g):
                    whole = False
            whole_tick_goal[r] = whole
            pending_head[r] = (h + 1) % cap
            pending_len[r] -= 1
        control_steps[r] += 1


#: Width of the torque table rows: the integer errors -span..span, span <= margin + slope + 2
#: = 255 + 254 + 2 (the registers' ranges, ROBOTIS AX-12A e-manual).
TABLE_WIDTH = 2 * 511 + 1


class ServoRows:
    """The servo and foot-sensor state of N simulated robots, the kernels' operands: one row
    per robot ((N, 18) joint and tick arrays, (N,) parameters, (N, 6, 3) DAQ state).

    A robot owns row ``r``; its backend keeps row views (``goal[r]``, ...) and writes its
    parameters with :meth:`set_robot` whenever its configuration changes.
    """

    def __init__(self, n: int, substeps: int = 1) -> None:
        if n < 1:
            raise ValueError(f"ServoRows needs n >= 1 robots, got {n}")
        self.n = n
        z18 = (n, 18)
        self.goal = np.zeros(z18)
        self.setpoint = np.zeros(z18)
        self.whole_tick_goal = np.ones(n, dtype=np.bool_)
        self.q = np.zeros(z18)
        self.qd = np.zeros(z18)
        self.ticks = np.zeros(z18)
        self.tau = np.zeros(z18)
        self.forces = np.zeros(z18)
        self.energy_j = np.zeros(n)
        self.present = np.zeros(z18, dtype=np.int64)
        self.step_count = np.zeros(n, dtype=np.int64)
        self.pp_every = np.ones(n, dtype=np.int64)
        self.daq_raw = np.zeros((n, 6, 3))
        self.daq_filtered = np.zeros((n, 6, 3))
        self.noise = np.zeros((n, max(1, substeps), 6, 3))
        self.noise_on = np.zeros(n, dtype=np.bool_)
        self.daq_alpha = np.zeros(n)
        #: each servo's zero error [ticks] (SimConfig.servo_zero_error_std_ticks), per robot
        self.zero_error = np.zeros(z18)
        # actuator constants (AX12AParams), per robot
        self.slew_on = np.zeros(n, dtype=np.bool_)
        self.tc_factor = np.zeros(n)
        self.moving_step = np.full(n, np.inf)
        self.table = np.zeros((n, TABLE_WIDTH))
        self.table_span = np.zeros(n, dtype=np.int64)
        for name in ("margin", "punch", "ramp", "inv_slope", "stall", "damping", "dt",
                     "coulomb_nm", "load_ratio", "friction_speed"):
            setattr(self, name, np.zeros(n))
        #: gear backlash [ticks], the motor's unloaded speed [ticks/s] and where each motor
        #: sits in its play [ticks] (servo_drive)
        self.backlash = np.zeros(n)
        self.free_speed_tps = np.zeros(n)
        self.gap = np.zeros(z18)
        self.implicit_back_emf = np.zeros(n, dtype=np.bool_)
        self.explicit_friction = np.zeros(n, dtype=np.bool_)
        self.load_friction_on = np.zeros(n, dtype=np.bool_)
        # the goal latency queue (SimulatedServos' deque): a ring of L goals per robot
        self.latency = np.zeros(n, dtype=np.int64)
        self.control_steps = np.zeros(n, dtype=np.int64)
        self.pending_goal = np.zeros((n, 4, 18))
        self.pending_due = np.zeros((n, 4), dtype=np.int64)
        self.pending_head = np.zeros(n, dtype=np.int64)
        self.pending_len = np.zeros(n, dtype=np.int64)
        # the IMU (hexapod_gym.core.imu) and the period's noise draws
        s = max(1, substeps)
        self.imu_every = np.ones(n, dtype=np.int64)
        self.daq_std = np.zeros(n)
        self.orient_std = np.zeros(n)
        self.rate_std = np.zeros(n)
        self.orient_bias = np.zeros((n, 3))
        self.rate_bias = np.zeros((n, 3))
        self.orient_noise = np.zeros((n, s, 3))
        self.rate_noise = np.zeros((n, s, 3))
        self.imu_quat = np.zeros((n, 4))
        self.imu_rate = np.zeros((n, 3))
        self.imu_stamp = np.zeros(n)
        self.imu_count = np.zeros(n, dtype=np.int64)
        self.normals = np.zeros((n, 24 * s))  # <= 18 + 6 per step
        self.normal_count = np.zeros(n, dtype=np.int64)

    def resize_substeps(self, substeps: int) -> None:
        """Re-allocate the per-physics-step noise buffers for ``substeps`` steps a period (a
        ServoRows of one robot whose configuration changed its rates)."""
        n, s = self.n, max(1, int(substeps))
        self.noise = np.zeros((n, s, 6, 3))
        self.orient_noise = np.zeros((n, s, 3))
        self.rate_noise = np.zeros((n, s, 3))
        self.normals = np.zeros((n, 24 * s))

    def reserve_pending(self, length: int) -> None:
        """Room for ``length`` queued goals per robot (the ring is unrolled into the new one)."""
        cap = self.pending_goal.shape[1]
        if length <= cap:
            return
        new_cap = max(length, 2 * cap)
        goal = np.zeros((self.n, new_cap, 18))
        due = np.zeros((self.n, new_cap), dtype=np.int64)
        for r in range(self.n):
            idx = (self.pending_head[r] + np.arange(self.pending_len[r])) % cap
            goal[r, :idx.size] = self.pending_goal[r, idx]
            due[r, :idx.size] = self.pending_due[r, idx]
        self.pending_goal, self.pending_due = goal, due
        self.pending_head[:] = 0

    def clear_pending(self, r: int) -> None:
        """Robot r's queue emptied and its control periods counted from 0 (a reset)."""
        self.pending_head[r] = 0
        self.pending_len[r] = 0
        self.control_steps[r] = 0

    def push_goals(self, rows: np.ndarray, goals: np.ndarray) -> None:
        """:func:`push_goals` of validated goals (R, 18) for robots ``rows``, the ring grown
        first where a robot's queue would overflow."""
        queued = self.latency[rows] > 0
        if queued.any():
            need = int(self.pending_len[rows[queued]].max()) + int(
                np.bincount(rows[queued]).max())
            self.reserve_pending(need + 1)
        push_goals(rows, goals, self.latency, self.control_steps, self.pending_goal,
                   self.pending_due, self.pending_head, self.pending_len, self.goal,
                   self.whole_tick_goal)

    def activate_due_goals(self, rows: np.ndarray) -> None:
        """:func:`activate_due_goals` of robots ``rows``."""
        activate_due_goals(rows, self.control_steps, self.pending_goal, self.pending_due,
                           self.pending_head, self.pending_len, self.goal,
                           self.whole_tick_goal)

    def set_robot(self, r: int, act, dt_s: float, *, implicit_back_emf: bool,
                  explicit_friction: bool, friction_speed_rad_s: float, pp_every: int,
                  daq_alpha: float) -> None:
        """Robot r's constants from its :class:`~hexapod_gym.robot.ax12.AX12AParams` ``act``,
        physics step ``dt_s`` [s] and options (the backend's SimConfig)."""
        from hexapod_gym.robot import ax12

        law = ax12.ServoTorque(act, 18)
        width = law._table.shape[0]
        if width > TABLE_WIDTH:
            raise ValueError(f"torque table of {width} entries exceeds {TABLE_WIDTH}")
        self.table[r, :width] = law._table
        self.table_span[r] = law._span
        self.margin[r], self.punch[r], self.ramp[r] = law._margin, law._punch, law._ramp
        self.inv_slope[r], self.stall[r], self.damping[r] = (law._inv_slope, law._stall,
                                                             law._damping)
        self.dt[r] = dt_s
        self.slew_on[r] = act.moving_speed != 0 or act.setpoint_time_constant_s != 0
        # ax12.slew_setpoint's factors, computed as it computes them
        self.tc_factor[r] = (float(-np.expm1(-dt_s / act.setpoint_time_constant_s))
                             if act.setpoint_time_constant_s > 0 else 0.0)
        self.moving_step[r] = (act.moving_speed_rad_s * ax12.TICKS_PER_RAD * dt_s
                               if act.moving_speed != 0 else np.inf)
        self.coulomb_nm[r] = act.coulomb_friction_nm
        self.load_ratio[r] = act.load_friction_ratio
        self.friction_speed[r] = friction_speed_rad_s
        self.implicit_back_emf[r] = implicit_back_emf
        self.explicit_friction[r] = explicit_friction
        self.load_friction_on[r] = act.load_friction_ratio > 0 and not explicit_friction
        if act.backlash_ticks > 0 and implicit_back_emf:
            raise ValueError("gear backlash (AX12AParams.backlash_ticks > 0) needs "
                             "back_emf='explicit': the engine's implicit damping would act "
                             "inside the play")
        self.backlash[r] = act.backlash_ticks
        self.free_speed_tps[r] = act.no_load_speed_rad_s * ax12.TICKS_PER_RAD
        self.pp_every[r] = pp_every
        self.daq_alpha[r] = daq_alpha

    def drive(self, rows, sims, qpos, qvel, qadr, dofs, offset, sign, sign_tpr, qfrc,
              frictionloss) -> None:
        """:func:`servo_drive` of robots ``rows`` on engine rows ``sims``."""
        servo_drive(*self.drive_args(rows, sims, qpos, qvel, qadr, dofs, offset, sign,
                                     sign_tpr, qfrc, frictionloss))

    def drive_args(self, rows, sims, qpos, qvel, qadr, dofs, offset, sign, sign_tpr, qfrc,
                   frictionloss) -> tuple:
        """The arguments of :func:`servo_drive` for :meth:`drive`'s (a caller that drives the
        same robots every physics step of a period builds them once)."""
        return (rows, sims, qpos, qvel, qadr, dofs, offset, sign, sign_tpr, self.zero_error,
                self.goal,
                self.setpoint, self.whole_tick_goal, self.slew_on, self.tc_factor,
                self.moving_step, self.table, self.table_span, self.margin, self.punch,
                self.ramp, self.inv_slope, self.stall, self.damping, self.dt,
                self.implicit_back_emf, self.explicit_friction, self.coulomb_nm,
                self.load_ratio, self.friction_speed, self.load_friction_on,
                self.backlash, self.free_speed_tps, self.gap, self.q,
                self.qd, self.ticks, self.tau, self.forces, self.energy_j, qfrc,
                frictionloss)
