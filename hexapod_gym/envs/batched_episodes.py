"""The vector env's episode layer for all stepping MuJoCo robots at once:
:class:`BatchedEpisodes` (``PhantomXVectorEnv(backend="mujoco", batched_episode=True)``).

One call of each numba kernel of :mod:`hexapod_gym.core.episode` per control period for the
robots stepped together - the readings taken into the observation, the reward terms, the fall
and crossing tests, the running metrics, the observation - bit for bit what each robot's own
:meth:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv._end_period` gives
(``tests/envs/test_vector_batched_episode.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


class BatchedEpisodes:
    """The episode layer of the vector env's MuJoCo robots for all stepping robots at once
    (``batched_episode=True``): what each robot's
    :meth:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv._end_period` computes - the
    readings taken into the observation, the state source, the reward terms, the fall and
    crossing tests, the running metrics, the observation and the info - as one call of each
    kernel of :mod:`hexapod_gym.core.episode` over the robots, bit for bit the same.

    The per-period state of a batched robot's episode (gait parity, last height, last
    position, attitude and energy, running metrics, the trace's samples) lives in the (N, ...)
    arrays here from its reset (:meth:`load`) to its episode's end (:meth:`store` writes the
    running metrics back into its task for the episode metrics; the trace's samples go into
    its PostureTrace whenever that is read). Each period's inputs come from the (N, ...) arrays
    where they exist - present ticks and servo energy from the backends' ServoRows, the gait
    and controller signals from the batched controller's diagnostics rows - and from each
    robot's backend otherwise (sensor reading, pose, body contacts, base velocity: still
    gathered robot by robot). Each robot's task attributes and info are set from the results.
    A robot whose episode needs the per-robot path - a setpoint schedule still to apply, an
    estimated force source - keeps it for that episode.
    """

    def __init__(self, venv) -> None:
        from hexapod_gym.core import episode as kernels

        self.k = kernels
        self.envs = envs = venv.envs
        n = len(envs)
        first = envs[0]
        ob = first._obs
        self.eligible = [env.backend_name == "mujoco" and env.force_source == "sensor"
                         and env.render_mode != "human" for env in envs]
        self.batched = np.zeros(n, dtype=np.bool_)
        self._loaded: list[Any] = [None] * n  # the Episode each row's state was loaded from
        names = ("present_ticks", "imu_quaternion", "imu_roll_pitch", "imu_angular_rate",
                 "foot_forces", "command", "setpoints", "height_estimate", "gait_phase",
                 "gait_swing", "vmc_output", "base_position")
        self.idx = np.array([ob.slices[k].start if k in ob.slices else -1 for k in names],
                            dtype=np.int64)
        self.low, self.high = ob.low, ob.high
        self.residual = ob.control_mode == "residual"
        self.privileged = ob.privileged
        self.obs_dim = ob.size
        self.dt = float(first.control_period_s)
        weights = first.reward_weights
        self.weights = np.array([float(getattr(weights, t)) for t in kernels.TERM_NAMES])
        self.widths = np.array([weights.posture_sigma_rad, weights.height_sigma_m,
                                weights.tilt_scale_rad, weights.tilt_rate_scale_rad_s,
                                weights.progress_target], dtype=float)
        self.active_terms = [(t, f"reward_{name}") for t, name in enumerate(kernels.TERM_NAMES)
                             if self.weights[t] != 0]
        self.n_act = first.action_space.shape[0]
        self.speed = np.array([env._task._command_speed for env in envs])
        self.command = np.array([env._task._command_tuple for env in envs], dtype=float)
        self.target = float(weights.progress_target)
        post = first.controller_params.posture
        self.threshold = np.full(n, float(post.contact_threshold_n))
        self.from_contact = np.full(n, bool(post.height_from_contact_feet))
        z = np.zeros
        # per-episode state
        self.parity = z(n, dtype=np.int64)
        self.prev_phase = z(n)
        self.last_height = z(n)
        self.has_last = z(n, dtype=np.bool_)
        self.prev_xy = z((n, 2))
        self.prev_rp = z((n, 2))
        self.last_energy = z(n)
        self.setpoints = z((n, 3))
        self.finish_x = np.full(n, np.nan)
        self.tick = z(n, dtype=np.int64)
        self.sf = z((n, len(kernels.SUMMARY_FLOATS)))
        self.si = z((n, len(kernels.SUMMARY_INTS)), dtype=np.int64)
        # per-period inputs and outputs
        self.quat = z((n, 4))
        self.rate = z((n, 3))
        self.forces = z((n, 6, 3))
        self.x, self.y, self.yaw = z(n), z(n), z(n)
        self.roll, self.pitch = z(n), z(n)
        self.body_contacts = z(n, dtype=np.int64)
        self.phase = z(n)
        self.active = z(n, dtype=np.bool_)
        self.swing = z((n, 6))
        self.diag_on = z(n, dtype=np.bool_)
        self.diag = z((n, 21))
        self.priv = z((n, 11))
        self.action = z((n, self.n_act))
        self.action_sq = z(n)
        self.height = z(n)
        self.feet = z(n, dtype=np.int64)
        self.gait_obs = z((n, 3))
        self.v_along = z(n)
        self.rates = z((n, 2))
        self.d_energy = z(n)
        self.fell = z(n, dtype=np.bool_)
        self.crossed = z(n, dtype=np.bool_)
        self.errors = z((n, 3))
        self.t = z(n)
        self.total = z(n)
        self.terms = z((n, 10))
        self.metrics = z((n, len(kernels.METRIC_KEYS)))
        self.has_energy = np.ones(n, dtype=np.bool_)
        # the observation history (observation_history = k; the layout's last slices)
        k_hist = ob.history
        self.history_start = ob.slices["history_readings"].start if k_hist else -1
        self.hist_reading = z((n, ob._reading.size))
        self.hist_r = z((n, k_hist, ob._reading.size))
        self.hist_a = z((n, k_hist, self.n_act))
        self.hist_empty = np.ones(n, dtype=np.bool_)
        # the plant parameters (privileged_plant; after the history), constant per episode
        self.plant_slice = ob.slices.get("plant_parameters")
        self.plant = z((n, len(ob.plant_values)))
        # keep_trace: the samples since the last flush into the task's PostureTrace
        self.keep_trace = np.array([env._task.keep_trace for env in envs], dtype=np.bool_)
        self.trace_buf = z((n, 256, 11))
        self.trace_len = z(n, dtype=np.int64)
        rows_state = venv.mujoco_robots.rows
        # the backends' (N, ...) arrays: robot i is row i of MujocoRobots
        assert all(env._slot.backend._r == i for i, env in enumerate(envs))
        self.present = rows_state.present
        self.energy = rows_state.energy_j
        #: The batched controller, whose diagnostics rows (N, ...) give each period's gait
        #: and controller signals (None: each robot's ControllerDiagnostics).
        self.controller = venv.batch_controller
        if self.controller is not None:
            from hexapod_gym.core import controller as ckern

            self.fd_cols = {k: slice(ckern.FD[k][0], ckern.FD[k][0] + ckern.FD[k][1])
                            if ckern.FD[k][1] > 1 else ckern.FD[k][0]
                            for k in ("phase", "vmc_out", "f_set", "dz")}
            self.bd_cols = {k: slice(ckern.BD[k][0], ckern.BD[k][0] + ckern.BD[k][1])
                            if ckern.BD[k][1] > 1 else ckern.BD[k][0]
                            for k in ("active", "gait_swing", "leg_swing")}

    # ------------------------------------------------------------------ episode boundaries
    def ready(self, i: int) -> bool:
        """Whether robot i's period ends here (its episode loaded, batched)."""
        if self._loaded[i] is not self.envs[i]._episode:  # reset other than through the
            self.load(i)                                   # vector env: take it now
        return bool(self.batched[i])

    def load(self, i: int) -> None:
        """Robot i has just been reset: batch its episode where it can, from its objects."""
        env = self.envs[i]
        task = env._task
        self._loaded[i] = env._episode
        self.batched[i] = ok = (self.eligible[i] and task.state is not None
                                and task.state.ground_truth
                                and task._schedule_index >= len(task.schedule))
        if not ok:
            return
        ob = env._obs
        self.parity[i] = ob._gait_parity
        self.prev_phase[i] = ob._gait_prev_phase
        self.gait_obs[i] = ob._gait_obs
        self.has_last[i] = ob._has_last[0]
        self.last_height[i] = ob._last_h[0]
        self.prev_xy[i] = task._prev_xy
        self.prev_rp[i] = task._prev_roll_pitch
        self.last_energy[i] = task._last_energy
        self.setpoints[i] = task.setpoints
        self.finish_x[i] = np.nan if task.finish_x_m is None else task.finish_x_m
        self.tick[i] = env._episode.tick
        if self.history_start >= 0:
            self.hist_reading[i] = ob._reading
            self.hist_r[i] = ob._hist_readings
            self.hist_a[i] = ob._hist_actions
            self.hist_empty[i] = ob._hist_empty
        if self.plant_slice is not None:
            sl = self.plant_slice
            self.plant[i] = np.clip(ob.plant_values, self.low[sl], self.high[sl])
        self.trace_len[i] = 0
        if task.keep_trace:
            task.pending_trace = lambda: self._flush_trace(i)
        s = task.running
        self.sf[i] = [getattr(s, name) for name in self.k.SUMMARY_FLOATS]
        self.si[i] = [getattr(s, name) for name in self.k.SUMMARY_INTS]

    def store(self, i: int) -> None:
        """Robot i's episode ends: its running metrics back into its task."""
        s = self.envs[i]._task.running
        f = self.sf[i].tolist()
        (s.sum_r2, s.sum_p2, s.max_r, s.max_p, s.sum_h2, s.max_h, min_feet, s.x0, s.y0, s.t0,
         s.x, s.y, s.t, s.path) = f
        s.min_feet = int(min_feet) if math.isfinite(min_feet) else min_feet
        n, n_within, n_h, sum_feet, fell = self.si[i].tolist()
        s.n, s.n_within, s.n_h, s.sum_feet, s.fell = (n, np.int64(n_within), n_h, sum_feet,
                                                      bool(fell))

    def _flush_trace(self, i: int) -> None:
        """Robot i's samples since the last flush appended to its task's trace, as
        PostureTrace.append stores them (floats, int feet, bool body contact)."""
        m = int(self.trace_len[i])
        if m == 0:
            return
        b = self.trace_buf[i, :m]
        tr = self.envs[i]._task._trace
        for col, name in enumerate(("t_s", "roll_rad", "pitch_rad", "height_m",
                                    "height_setpoint_m", "roll_setpoint_rad",
                                    "pitch_setpoint_rad")):
            getattr(tr, name).extend(b[:, col].tolist())
        tr.feet_in_contact.extend(b[:, 7].astype(np.int64).tolist())
        tr.x_m.extend(b[:, 8].tolist())
        tr.y_m.extend(b[:, 9].tolist())
        tr.body_on_ground.extend((b[:, 10] != 0).tolist())
        self.trace_len[i] = 0

    # ------------------------------------------------------------------ one period
    def end_period(self, robots: list[int]) -> dict[int, tuple]:
        """:meth:`PhantomXPostureEnv._end_period` of ``robots`` (batched, all stepped)."""
        k = self.k
        envs = self.envs
        rows = np.array(robots, dtype=np.int64)
        priv_on = self.privileged
        residual = self.residual
        big_action = self.n_act >= 16
        ctrl = self.controller
        ticks, quat, rate, forces = self.present, self.quat, self.rate, self.forces
        x, y, yaw, roll, pitch = self.x, self.y, self.yaw, self.roll, self.pitch
        positions = {}
        for i in robots:
            env = envs[i]
            ep, task = env._episode, env._task
            ep.tick += 1
            ep._stale = True
            s = ep.sensors
            imu = s.imu
            quat[i] = imu.quaternion_wxyz
            rate[i] = imu.angular_rate_rad_s
            forces[i] = s.foot_forces_n
            backend = ep.backend
            pos, roll[i], pitch[i], yaw[i] = task.state.body_state(imu)
            positions[i] = pos
            x[i] = pos[0]
            y[i] = pos[1]
            self.body_contacts[i] = backend.body_contacts()
            a = task.action
            self.action[i] = a
            if big_action:
                self.action_sq[i] = float(np.dot(a, a))
            if ctrl is None:  # the gait and the controller's signals robot by robot
                gait = task._gait
                d = ep.diagnostics if residual else None
                if gait is None:
                    gait = (d.gait_phase, d.gait_active, d.gait_swing)
                self.phase[i] = gait[0]
                self.active[i] = gait[1]
                self.swing[i] = gait[2]
                if residual:
                    self.diag_on[i] = on = d is not None
                    if on:
                        row = self.diag[i]
                        row[0:3] = d.vmc_output
                        row[3:9] = d.force_setpoints_n
                        row[9:15] = d.delta_z_m
                        row[15:21] = d.leg_swing
            if priv_on:
                lin, ang = backend.true_base_velocity()
                row = self.priv[i]
                row[0:3] = pos
                row[3:6] = lin
                row[6:9] = ang
        if ctrl is not None:  # the batched controller's diagnostics rows of this period
            fd, bd = ctrl._fd[rows], ctrl._bd[rows]
            fcol, bcol = self.fd_cols, self.bd_cols
            self.phase[rows] = fd[:, fcol["phase"]]
            self.active[rows] = bd[:, bcol["active"]]
            self.swing[rows] = bd[:, bcol["gait_swing"]]
            self.diag_on[rows] = ctrl._has_diag[rows]
            self.diag[rows, 0:3] = fd[:, fcol["vmc_out"]]
            self.diag[rows, 3:9] = fd[:, fcol["f_set"]]
            self.diag[rows, 9:15] = fd[:, fcol["dz"]]
            self.diag[rows, 15:21] = bd[:, bcol["leg_swing"]]
        if priv_on:
            self.priv[rows, 9] = roll[rows]
            self.priv[rows, 10] = pitch[rows]
        self.tick[rows] += 1
        k.proprioceptive_height(rows, ticks, forces, k.INV_SIGN_TPR, k.OFFSET_FEMUR_RAD,
                                k.OFFSET_TIBIA_RAD, self.threshold, self.from_contact,
                                self.last_height, self.has_last, self.height, self.feet)
        k.gait_observation(rows, self.phase, self.active, self.parity, self.prev_phase,
                           self.gait_obs)
        k.step_terms(rows, x, y, yaw, self.prev_xy, self.command, self.speed, self.dt, roll,
                     pitch, self.prev_rp, self.body_contacts, self.energy, self.last_energy,
                     self.finish_x, self.v_along, self.rates, self.d_energy, self.fell,
                     self.crossed)
        k.setpoint_errors(rows, roll, pitch, self.height, self.setpoints, self.errors)
        k.reward_terms(rows, self.errors, self.v_along, self.speed, self.action,
                       self.action_sq, self.d_energy, self.has_energy, self.dt, self.fell,
                       self.rates, self.weights, self.widths, 2.0, self.total, self.terms)
        np.multiply(self.tick, self.dt, out=self.t)
        k.running_summary_add(rows, self.t, self.errors[:, 0], self.errors[:, 1],
                              self.errors[:, 2], self.feet, x, y, self.fell, self.sf, self.si)
        k.running_summary_metrics(rows, self.sf, self.si, self.metrics)
        if self.trace_len[rows].max() >= self.trace_buf.shape[1]:
            grown = np.zeros((len(envs), 2 * self.trace_buf.shape[1], 11))
            grown[:, :self.trace_buf.shape[1]] = self.trace_buf
            self.trace_buf = grown
        k.trace_record(rows, self.keep_trace, self.trace_buf, self.trace_len, self.t, roll,
                       pitch, self.height, self.setpoints, self.feet, x, y, self.body_contacts)
        obs = np.empty((len(envs), self.obs_dim), dtype=np.float32)
        k.build_observations(rows, self.idx, ticks, quat, rate, forces, self.command,
                             self.setpoints, self.height, self.gait_obs, self.swing, residual,
                             self.diag_on, self.diag, priv_on, self.priv, self.low, self.high,
                             obs)
        if self.history_start >= 0:
            k.history_push(rows, ticks, quat, rate, forces, self.action, self.hist_reading,
                           self.hist_r, self.hist_a, self.hist_empty)
            k.history_observations(rows, self.history_start, self.hist_r, self.hist_a,
                                   self.low, self.high, obs)
        if self.plant_slice is not None:
            obs[rows, self.plant_slice] = self.plant[rows]
        return self._results(robots, obs, positions)

    def _results(self, robots: list[int], obs: np.ndarray, positions: dict) -> dict[int, tuple]:
        """Each robot's (obs, reward, terminated, truncated, info), its task's attributes set
        as its own after_step sets them."""
        envs = self.envs
        height, feet = self.height.tolist(), self.feet.tolist()
        roll_l, pitch_l, yaw_l = self.roll.tolist(), self.pitch.tolist(), self.yaw.tolist()
        bc, d_energy = self.body_contacts.tolist(), self.d_energy.tolist()
        fell, crossed, total = self.fell.tolist(), self.crossed.tolist(), self.total.tolist()
        terms, metrics = self.terms.tolist(), self.metrics.tolist()
        v_along, speed = self.v_along, self.speed
        active_terms = self.active_terms
        target = self.target
        keys = self.k.METRIC_KEYS
        f64 = np.float64
        out = {}
        for i in robots:
            env = envs[i]
            ep, task = env._episode, env._task
            tick = ep.tick
            env.elapsed_steps = tick
            pos = positions[i]
            rp = (roll_l[i], pitch_l[i])
            # the numpy scalar types the Python terms give (dx is a numpy float64)
            v = v_along[i]
            s = speed[i]
            term_row = terms[i]
            reward_info = {}
            for t, name in active_terms:
                val = term_row[t]
                if (t == 0 and s > 0.0 and -2.0 < v / s < 2.0) or (
                        t == 9 and s > 0.0 and target - v / s > 0.0):
                    val = f64(val)
                reward_info[name] = val
            task.height_m = height[i]
            task.feet_in_contact = feet[i]
            task.position_m = pos
            task.roll_pitch_rad = rp
            task.yaw_rad = yaw_l[i]
            task.body_contacts = bc[i]
            task.setpoints_in_force = task.setpoints
            task.reward = rew = total[i]
            task.reward_info = reward_info
            task.velocity_along_command_m_s = v
            task.energy_j = d_energy[i]
            task.fell = fl = fell[i]
            task.crossed = cr = crossed[i]
            m = dict(zip(keys, metrics[i]))
            m["fraction_within_2deg"] = f64(m["fraction_within_2deg"])
            truncated = not fl and (tick >= task.episode_steps or cr)
            o = obs[i]
            env._last_obs = o
            info = task.step_info(tick * env.dt, m, env.clipped_actions)
            if fl or truncated:
                env._needs_reset = True
                self.store(i)
                info["episode_metrics"] = env._episode_metrics()
            out[i] = (o, rew, fl, truncated, info)
        return out
