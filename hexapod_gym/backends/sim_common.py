"""The engine-independent half of a simulated robot's servo interface, shared by the PyBullet
(:class:`~hexapod_gym.backends.sim.SimBackend`) and MuJoCo
(:class:`~hexapod_gym.backends.mujoco_backend.MujocoBackend`) backends: the servo state in a
row of a :class:`~hexapod_gym.core.servo.ServoRows` (the compiled array core's operands), the
AX-12A law of a physics step (:func:`hexapod_gym.core.servo.servo_drive`), the goal latency
queue (:func:`~hexapod_gym.core.servo.push_goals`, :func:`~hexapod_gym.core.servo.
activate_due_goals`), the settling, the 100 Hz present-position sampling (AX-12A potentiometer
quantisation), and the readings the servo interface returns. No physics engine here: the
engines differ only in their calls (reading the joints, applying torques, stepping, the
contact forces and the IMU's pose).

An engine provides, besides its own physics step and IMU sampling (``_sample_imu``):
``_read_joint_states() -> (q, qd)`` [rad, rad/s] (18,) each, ``_set_foot_friction(mu)``,
``_physics_step()`` (and may override ``_physics_steps(n)``, n of them), and the attributes ``config``, ``_sign``, ``_offset``, ``_sign_tpr``,
``_rng``, ``initial_goal_ticks``; it calls :meth:`SimulatedServos._init_servo_rows` once before
its first ``_derive_servo_rates``.
"""

from __future__ import annotations

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.backends.sensors import AccelTiltError, FootForceDAQ, ImuModel, quantise_ticks
from hexapod_gym.core.servo import ServoRows
from hexapod_gym.robot import ax12, geometry


class SimulatedServos:
    """The servo state, goal writes with command latency, settling, present-position sampling
    and the sensor reads of a simulated PhantomX (mixed into each engine's backend)."""

    def _init_servo_rows(self, rows: tuple[ServoRows, int] | None = None) -> None:
        """This robot's row: ``rows`` = (the ServoRows of N robots stepped together, its row),
        or None for a ServoRows of its own (N = 1)."""
        if rows is None:
            cfg = self.config
            self._st = ServoRows(1, round(cfg.control_period_s * cfg.physics_hz))
            self._r = 0
        else:
            self._st, self._r = rows
        self._rows = np.array([self._r], dtype=np.int64)
        self._own_sim = np.zeros(1, dtype=np.int64)

    def _derive_servo_rates(self) -> None:
        """Rates, step counts, sensor models and the row's AX-12A constants that follow from
        ``self.config`` (a :class:`~hexapod_gym.backends.config.SimConfig`), whatever the engine."""
        cfg = self.config
        self.control_period_s = cfg.control_period_s
        self._dt = 1.0 / cfg.physics_hz
        self._substeps = round(cfg.control_period_s * cfg.physics_hz)
        self._pp_every = max(1, round(cfg.physics_hz / cfg.present_position_hz))
        self._imu_every = max(1, round(cfg.physics_hz / cfg.imu.rate_hz))
        self._daq = FootForceDAQ(cfg.foot_force, self._dt)
        self._imu_model = ImuModel(cfg.imu)
        tau = cfg.imu.accel_tilt_time_constant_s
        self._ahrs = AccelTiltError(tau) if tau > 0 else None
        act = cfg.actuator
        self._imu_draws = bool(cfg.imu.orientation_noise_std_rad or cfg.imu.rate_noise_std_rad_s)
        self._explicit_friction = cfg.gear_friction == "explicit"
        # back_emf="implicit": the engine integrates -speed_damping qd as joint damping
        self._implicit_back_emf = cfg.back_emf == "implicit"
        self._speed_damping = float(act.speed_damping)
        st, r = self._st, self._r
        if st.noise.shape[1] != self._substeps:
            if st.n != 1 or getattr(self, "_group", None) is not None:
                raise ValueError(f"the robots of one batch take the same physics steps per "
                                 f"control period: {self._substeps} != {st.noise.shape[1]}")
            st.resize_substeps(self._substeps)
        st.set_robot(r, act, self._dt, implicit_back_emf=self._implicit_back_emf,
                     explicit_friction=self._explicit_friction,
                     friction_speed_rad_s=cfg.explicit_friction_speed_rad_s,
                     pp_every=self._pp_every, daq_alpha=float(self._daq._alpha))
        self._noise_std = float(cfg.foot_force.noise_std_n)
        st.noise_on[r] = bool(self._noise_std)
        st.daq_std[r] = self._noise_std
        st.orient_std[r] = cfg.imu.orientation_noise_std_rad
        st.rate_std[r] = cfg.imu.rate_noise_std_rad_s
        st.imu_every[r] = self._imu_every
        st.latency[r] = cfg.command_latency_steps
        st.zero_error[r] = cfg.servo_zero_errors_ticks()

    # ------------------------------------------------------------------ row views
    # The servo state lives in row r of the ServoRows (shared by the N robots of a batch).
    @property
    def _q(self) -> np.ndarray:
        return self._st.q[self._r]

    @property
    def _qd(self) -> np.ndarray:
        return self._st.qd[self._r]

    @property
    def _setpoint(self) -> np.ndarray:
        return self._st.setpoint[self._r]

    @property
    def _goal(self) -> np.ndarray:
        return self._st.goal[self._r]

    @property
    def _present(self) -> np.ndarray:
        return self._st.present[self._r]

    @property
    def _forces_buf(self) -> np.ndarray:
        return self._st.forces[self._r]

    @property
    def _step_count(self) -> int:
        return int(self._st.step_count[self._r])

    @property
    def _time_s(self) -> float:
        return self._step_count * self._dt

    # ------------------------------------------------------------------ settling, stepping
    def _start_servos_and_settle(self) -> None:
        """After the engine has placed the robot (feet just touching the terrain): the servos
        hold ``initial_goal_ticks``, no goal pending, fresh sensor states, and the robot settles
        for ``settle_s`` with the clock running from -settle_s, so that t = 0 is the end of
        settling. During the first 80 % the feet are frictionless, so they slide to a stance
        free of internal (leg-against-leg) forces; with friction from the first touchdown the
        compliant servos' sag would lock ~1 N of outward friction into every foot, a state that
        depends only on how the robot was put down (the real robot's stand-up slides its
        feet). Then the configured friction holds the settled stance."""
        cfg, st, r = self.config, self._st, self._r
        st.goal[r] = self.initial_goal_ticks.astype(float)
        st.whole_tick_goal[r] = True
        st.setpoint[r] = st.goal[r]
        st.gap[r] = 0.0  # each motor in the middle of its play (servo_drive's backlash)
        st.clear_pending(r)
        self._daq.reset(self._rng)
        st.daq_filtered[r] = self._daq.filtered_n
        self._daq.filtered_n = st.daq_filtered[r]  # the DAQ reads and writes the row
        self._imu_model.reset(self._rng)
        if self._ahrs is not None:
            self._ahrs.reset()
        st.orient_bias[r] = self._imu_model._orientation_bias
        st.rate_bias[r] = self._imu_model._rate_bias
        n_settle = round(cfg.settle_s * cfg.physics_hz)
        st.step_count[r] = -n_settle
        self._sample_sensors(force_all=True)
        frictionless = (4 * n_settle) // 5
        self._set_foot_friction(0.0)
        self._physics_steps(frictionless)
        self._set_foot_friction(cfg.foot_friction)
        self._physics_steps(n_settle - frictionless)
        st.energy_j[r] = 0.0
        self._sample_sensors(force_all=True)

    def _physics_steps(self, n: int) -> None:
        """``n`` physics steps (an engine that runs several at once overrides this)."""
        for _ in range(n):
            self._physics_step()

    def _drive_servos(self, qpos, qvel, qadr, dofs, qfrc, frictionloss) -> None:
        """The 18 servos' side of one physics step on this robot's engine row 0 of ``qpos``
        (nq-wide) and ``qvel``: :func:`hexapod_gym.core.servo.servo_drive` (the ticks of the q
        read at the step's start, the slewed setpoint, the AX-12A torque in tick direction,
        the energy ``+= dt |tau| . |omega|``, the joint torques written into ``qfrc`` and, with
        the load-dependent gear friction, its bound into ``frictionloss``)."""
        self._st.drive(self._rows, self._own_sim, qpos, qvel, qadr, dofs, self._offset,
                       self._sign, self._sign_tpr, qfrc, frictionloss)

    def _read_joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        """(q [rad], qd [rad/s]) of the 18 joints from the engine (its own implementation)."""
        raise NotImplementedError

    def _write_goal_ticks(self, goal_ticks: np.ndarray) -> None:
        """A goal write with latency, on the row's queue (:func:`hexapod_gym.core.servo.
        push_goals`; validated int64 ticks (18,))."""
        self._st.push_goals(self._rows, goal_ticks.reshape(1, geometry.N_SERVOS))

    def _activate_due_goals(self) -> None:
        """A goal written ``command_latency_steps`` control periods ago becomes active now;
        counts the control period (:func:`hexapod_gym.core.servo.activate_due_goals`)."""
        self._st.activate_due_goals(self._rows)

    def _sample_sensors(self, force_all: bool = False) -> None:
        """Present positions every ``_pp_every`` physics steps (quantised potentiometer ticks of
        the joint angles), the IMU every ``_imu_every``; ``force_all`` re-reads the joints."""
        n, st, r = self._step_count, self._st, self._r
        if force_all or n % self._pp_every == 0:
            if force_all:
                st.q[r], st.qd[r] = self._read_joint_states()
            ticks = (geometry.CENTER_TICK
                     + self._sign * (st.q[r] - self._offset) * geometry.TICKS_PER_RAD
                     + st.zero_error[r])
            st.present[r] = quantise_ticks(ticks)
        if force_all or n % self._imu_every == 0:
            self._sample_imu()

    # ------------------------------------------------------------------ readings
    def read_present_ticks(self) -> np.ndarray:
        return self._present.copy()

    def read_imu(self) -> ImuReading:
        return self._ahrs_reading(self._imu_reading)

    def _ahrs_reading(self, reading: ImuReading) -> ImuReading:
        """``reading`` with the AHRS's tilt error under body acceleration
        (:class:`~hexapod_gym.backends.sensors.AccelTiltError`, when
        ``imu.accel_tilt_time_constant_s`` > 0)."""
        if self._ahrs is None:
            return reading
        return self._ahrs.apply(reading, self.true_base_velocity()[0])

    def read_foot_forces_n(self) -> np.ndarray:
        return self._daq.read()

    #: Present Load (register 40-41) is simulated.
    has_present_load = True

    def read_present_load(self) -> np.ndarray:
        """Present Load (register 40-41) of the 18 servos, signed fraction in [-1, 1] (tick
        direction), leg-major: the compliance-law drive of the last physics step
        (:func:`hexapod_gym.robot.ax12.present_load` of its setpoint minus the servo's own
        potentiometer tick), quantised as the register is. Computed on request from the
        stored state, so reading it changes nothing of the simulation."""
        ticks = np.rint(geometry.CENTER_TICK
                        + (self._q - self._offset) * self._sign_tpr
                        + self._st.zero_error[self._r])
        return ax12.present_load(np.asarray(self._setpoint, dtype=float) - ticks,
                                 self.config.actuator)

    def mechanical_energy_j(self) -> float:
        """Motor work sum |tau * omega| dt of the 18 servos since the end of settling [J] (sim
        only): tau the AX-12A model's motor torque (back-EMF included; the gear friction
        constraint is not), omega the joint speed, summed every physics step; negative work
        counts as spent (the servo's H-bridge does not regenerate)."""
        return float(self._st.energy_j[self._r])

    @property
    def time_s(self) -> float:
        return self._time_s
