"""PyBullet backend: the simulated PhantomX MK-II behind the servo interface.

Each physics step the backend

1. reads the joint angles and speeds and turns them into each servo's own potentiometer tick,
2. computes the AX-12A compliance-controller torque (:mod:`hexapod_gym.robot.ax12`) and applies
   it as explicit joint torque (PyBullet's default velocity motors are replaced by an implicit
   Coulomb-friction constraint of the gear train; ``SimConfig.gear_friction="explicit"`` makes
   that friction a torque term instead, a cheaper physics that is off by default),
3. steps PyBullet,
4. sums the contact forces on each foot, rotates them into the foot's sensor frame and feeds
   the DAQ model (15 Hz filter, noise).

The servos' Present Load (register 40-41, :meth:`SimBackend.read_present_load`) is the AX-12A
compliance-law drive of the last physics step, quantised as the register is; it is computed
on request and changes nothing of the simulation.

Present positions are sampled at ``present_position_hz`` (100 Hz, the USB2AX SYNC_READ rate of
§4.3.2.1), the IMU at ``imu.rate_hz`` (100 Hz). Goal positions written through
:meth:`write_goal_ticks` act from the next physics step (after ``command_latency_steps`` control
periods when a latency is set).

The backend owns its own PyBullet client (DIRECT by default, GUI on request), so several
backends can run in one process. ``reset(seed)`` rebuilds the world, so the same seed gives the
same trajectory for the same sequence of goal writes.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from hexapod_gym.backends.base import GroundTruth, ImuReading, ServoBackend
from hexapod_gym.backends.config import (  # noqa: F401 - SimConfig's old home, re-exported
    BACK_EMF_MODES,
    GRAVITY_M_S2,
    METRICS_ATTITUDES,
    SimConfig,
)
from hexapod_gym.backends.sim_common import SimulatedServos
from hexapod_gym.backends.sim_terrain import build_terrain
from hexapod_gym.core.servo import sample_present
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import inverse_kinematics
from hexapod_gym.robot.rotations import matrices_from_xyzw, rotate_xyzw, rpy_from_wxyz
from hexapod_gym.robot.servo_map import radians_to_ticks
from hexapod_gym.robot.urdf import FOOT_RADIUS_M, urdf_path
from hexapod_gym.terrain.base import FlatTerrain, Terrain


def bullet_matrix_from_quaternion(quat_xyzw) -> tuple[float, ...]:
    """Row-major rotation matrix of an xyzw quaternion, exactly as Bullet computes it
    (``btMatrix3x3::setRotation``, behind ``pybullet.getMatrixFromQuaternion``): the same
    floats, on plain Python floats, without the call."""
    x, y, z, w = quat_xyzw
    s = 2.0 / (x * x + y * y + z * z + w * w)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz = w * xs, w * ys, w * zs
    xx, xy, xz = x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return (1.0 - (yy + zz), xy - wz, xz + wy,
            xy + wz, 1.0 - (xx + zz), yz - wx,
            xz - wy, yz + wx, 1.0 - (xx + yy))


class SimBackend(SimulatedServos, ServoBackend, GroundTruth):
    """The simulated PhantomX: AX-12A servos, IMU and foot force sensors in PyBullet, with the
    simulator's ground truth (:class:`~hexapod_gym.backends.base.GroundTruth`)."""

    def __init__(
        self,
        config: SimConfig | None = None,
        terrain: Terrain | None = None,
        seed: int | None = None,
    ) -> None:
        self.config = config or SimConfig()
        self.terrain = terrain or FlatTerrain()
        self._init_servo_rows()
        self._derive_from_config()
        self._client = p.connect(p.GUI if self.config.gui else p.DIRECT)
        if self._client < 0:
            raise RuntimeError("could not connect to PyBullet")
        self._closed = False
        self._sign = geometry.servo_side_sign()
        self._offset = geometry.servo_offsets_rad()
        # tick = CENTER + sign (q - offset) TICKS_PER_RAD, computed as CENTER + (q - offset)
        # (sign TICKS_PER_RAD): sign is +-1, so both round to the same float.
        self._sign_tpr = self._sign * geometry.TICKS_PER_RAD
        # the servo kernel's engine operands: this robot's joints as row 0 of (1, 18) arrays
        self._e_q = np.zeros((1, geometry.N_SERVOS))
        self._e_qd = np.zeros((1, geometry.N_SERVOS))
        self._e_forces = np.zeros((1, geometry.N_SERVOS))
        self._e_friction = np.zeros((1, geometry.N_SERVOS))
        self._e_joints = np.arange(geometry.N_SERVOS, dtype=np.int64)
        self._rng = np.random.default_rng(seed)
        self.robot_id = -1
        self.reset(seed)

    @staticmethod
    def _check_config(config: SimConfig) -> None:
        """What PyBullet cannot simulate: ``back_emf="implicit"`` (ValueError). PyBullet has
        no implicitly integrated damping of a torque-controlled joint: its ``jointDamping``
        is an explicit ``-c qd`` torque added before each step (bullet3
        ``examples/SharedMemory/PhysicsServerCommandProcessor.cpp``,
        processForwardDynamicsCommand, "todo move this damping inside Bullet"), and a joint's
        one motor (here the gear friction) is a hard velocity constraint whose ``velocityGain``
        sets the target speed ``(1 - kd) qd``, not a force ``-c qd``
        (``btMultiBodyJointMotor::createConstraintRows``, constraint rows with cfm 0)."""
        if config.back_emf != "explicit":
            raise ValueError(
                f"SimBackend (PyBullet) cannot take back_emf={config.back_emf!r}: PyBullet "
                "has no implicitly integrated joint damping for torque-controlled joints "
                "(its jointDamping is an explicit torque); use the MuJoCo backend "
                "(backend='mujoco') or back_emf='explicit'")

    def _derive_from_config(self) -> None:
        """Rates, step counts and sensor models that follow from ``self.config``."""
        self._check_config(self.config)
        self._derive_servo_rates()

    def reconfigure(self, config: SimConfig | None = None, terrain: Terrain | None = None) -> None:
        """Replace the configuration and/or the terrain; both take effect at the next reset().

        Used between episodes for domain randomisation (masses, friction, actuator registers,
        sensor noise and bias, latency, terrain). The PyBullet connection is kept, so ``gui``
        cannot change. Nothing is drawn from the random generator here.
        """
        if self._closed:
            raise RuntimeError("backend is closed")
        if config is not None:
            if config.gui != self.config.gui:
                raise ValueError("gui cannot change on a live backend (it owns its connection)")
            self._check_config(config)
            self.config = config
            self._derive_from_config()
        if terrain is not None:
            self.terrain = terrain

    # ------------------------------------------------------------------ world
    def _apply_mass_overrides(self) -> None:
        """SimConfig.link_mass_scale and payload_kg (a no-op with the defaults)."""
        cfg, c, rid = self.config, self._client, self.robot_id
        n_links = p.getNumJoints(rid, physicsClientId=c) + 1
        scale = np.asarray(cfg.link_mass_scale, dtype=float)
        scales = np.full(n_links, float(scale)) if scale.ndim == 0 else scale
        if scales.shape != (n_links,):
            raise ValueError(
                f"link_mass_scale needs 1 or {n_links} factors (body + links), got {scales.shape[0]}"
            )
        if cfg.payload_kg == 0.0 and np.all(scales == 1.0):
            return
        for link, scale in zip(range(-1, n_links - 1), scales):
            info = p.getDynamicsInfo(rid, link, physicsClientId=c)
            mass = info[0] * scale + (cfg.payload_kg if link == -1 else 0.0)
            inertia = [float(i) * scale for i in info[2]]
            p.changeDynamics(rid, link, mass=float(mass), localInertiaDiagonal=inertia,
                             physicsClientId=c)

    def _build_world(self) -> None:
        c = self._client
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(
            fixedTimeStep=self._dt,
            deterministicOverlappingPairs=1,
            numSolverIterations=self.config.solver_iterations,
            physicsClientId=c,
        )
        p.setGravity(0.0, 0.0, -GRAVITY_M_S2, physicsClientId=c)
        self._built_terrain = build_terrain(self.terrain, c)
        self.terrain_ids = self._built_terrain.body_ids
        self._dynamic_terrain = self.terrain.dynamic
        self.robot_id = p.loadURDF(
            # self-collision between links that are not parent and child: a servo-mode policy
            # cannot fold a leg through another leg or the body
            str(urdf_path()), [0.0, 0.0, 1.0],
            flags=(p.URDF_USE_INERTIA_FROM_FILE | p.URDF_USE_SELF_COLLISION
                   | p.URDF_USE_SELF_COLLISION_EXCLUDE_PARENT),
            physicsClientId=c,
        )
        rid = self.robot_id
        infos = [p.getJointInfo(rid, i, physicsClientId=c)
                 for i in range(p.getNumJoints(rid, physicsClientId=c))]
        index = {info[1].decode(): i for i, info in enumerate(infos)}
        link_names = [info[12].decode() for info in infos]
        self._foot_links = frozenset(i for i, n in enumerate(link_names) if n.endswith("_foot"))
        if len(self._foot_links) != geometry.N_LEGS:
            raise RuntimeError(f"expected six *_foot links in the robot, found {link_names}")
        self._joint_ids = [index[f"{leg}_{j}_joint"] for leg in geometry.LEG_NAMES
                           for j in geometry.JOINT_NAMES]
        self._foot_ids = [index[f"{leg}_foot_joint"] for leg in geometry.LEG_NAMES]
        self._foot_of_link = {link: leg for leg, link in enumerate(self._foot_ids)}
        self._set_foot_friction(self.config.foot_friction)
        self._apply_mass_overrides()
        # Replace the default velocity motors by the gear train's Coulomb friction, applied as an
        # implicit velocity constraint (target 0, bounded force): it holds a joint still under
        # small torques without the chatter of an explicit sign(omega) term.
        # (SimConfig.gear_friction = "explicit": the motors are switched off, force bound 0, and
        # the friction is a torque of the physics step.)
        self._zero_velocities = [0.0] * geometry.N_SERVOS
        bound = 0.0 if self._explicit_friction else self.config.actuator.coulomb_friction_nm
        p.setJointMotorControlArray(
            rid, self._joint_ids, p.VELOCITY_CONTROL,
            targetVelocities=self._zero_velocities,
            forces=[bound] * geometry.N_SERVOS,
            physicsClientId=c,
        )

    def _set_foot_friction(self, mu: float) -> None:
        for link in self._foot_ids:
            p.changeDynamics(self.robot_id, link, lateralFriction=mu,
                             physicsClientId=self._client)

    def reset(self, seed: int | None = None) -> None:
        """Rebuild the world, stand the robot at the initial pose and let it settle."""
        if self._closed:
            raise RuntimeError("backend is closed")
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._build_world()
        self._body_contacts_at = (None, 0)
        cfg = self.config
        feet = geometry.initial_foot_positions_body(cfg.initial_body_height_gait_m)
        ik = inverse_kinematics(feet)
        q0 = ik.joint_angles_rad.reshape(-1)
        self.initial_goal_ticks = radians_to_ticks(q0).goal_ticks
        c, rid = self._client, self.robot_id
        for j, qj in zip(self._joint_ids, q0):
            p.resetJointState(rid, j, float(qj), 0.0, physicsClientId=c)
        # Place {B} so that the lowest foot sphere just touches the terrain under it. PyBullet
        # places the base by its centre of mass, not by the URDF link frame {B}.
        x0, y0 = cfg.initial_xy_m
        quat0 = p.getQuaternionFromEuler([0.0, 0.0, cfg.initial_yaw_rad])
        rot0 = matrices_from_xyzw(np.array([quat0]))[0]
        self._base_com_local = np.array(p.getDynamicsInfo(rid, -1, physicsClientId=c)[3])
        self._base_com_local_xyz = tuple(float(v) for v in self._base_com_local)
        probe_z = 1.0
        com0 = np.array([x0, y0, probe_z]) + rot0 @ self._base_com_local
        p.resetBasePositionAndOrientation(rid, com0.tolist(), quat0, physicsClientId=c)
        centres = np.array([
            s[4] for s in p.getLinkStates(
                rid, self._foot_ids, computeForwardKinematics=1, physicsClientId=c)
        ])
        gap = min(
            cz - FOOT_RADIUS_M - self.terrain.height_at(cx, cy) for cx, cy, cz in centres
        )
        com0[2] -= gap - 1e-4
        p.resetBasePositionAndOrientation(rid, com0.tolist(), quat0, physicsClientId=c)
        self._start_servos_and_settle()

    # ------------------------------------------------------------------ physics
    def _physics_step(self) -> None:
        """One physics step. The arithmetic is that of the plain numpy expressions in the
        comments, done in preallocated buffers (the same ufuncs on the same operands, so the
        same floats; tests/perf/test_bit_identity.py pins the trajectories)."""
        c, rid, cfg = self._client, self.robot_id, self.config
        states = p.getJointStates(rid, self._joint_ids, physicsClientId=c)
        q_list, qd_list, _, _ = zip(*states)
        self._e_q[0] = q_list
        self._e_qd[0] = qd_list
        joints = self._e_joints
        self._drive_servos(self._e_q, self._e_qd, joints, joints, self._e_forces,
                           self._e_friction)
        p.setJointMotorControlArray(
            rid, self._joint_ids, p.TORQUE_CONTROL, forces=self._e_forces[0].tolist(),
            physicsClientId=c,
        )
        if cfg.actuator.load_friction_ratio > 0 and not self._explicit_friction:
            # gear friction grows with the transmitted torque (AX12AParams.load_friction_ratio):
            # the kernel's coulomb_friction_nm + load_friction_ratio |tau_ticks|
            p.setJointMotorControlArray(
                rid, self._joint_ids, p.VELOCITY_CONTROL, targetVelocities=self._zero_velocities,
                forces=self._e_friction[0], physicsClientId=c,
            )
        if self._dynamic_terrain:
            self._built_terrain.update(self._time_s)
        p.stepSimulation(physicsClientId=c)
        self._after_physics_step()

    def _after_physics_step(self) -> None:
        """Count the step just taken and sample what it measured: the foot forces every step
        (the DAQ), the present positions every ``_pp_every`` steps (the ticks of the q read at
        the step's start, clipped to 0..1023: :func:`hexapod_gym.core.servo.sample_present`),
        the IMU every ``_imu_every``."""
        st = self._st
        st.step_count[self._r] += 1
        self._daq.sample(self._foot_forces_sensor_frame())
        sample_present(self._rows, st.step_count, st.pp_every, st.ticks, st.present)
        if self._step_count % self._imu_every == 0:
            self._sample_imu()

    def _foot_force_lists(self) -> list[list[float]]:
        """Contact force of the terrain on each foot sphere, world frame, 6 x [x, y, z] [N]."""
        acc = [[0.0, 0.0, 0.0] for _ in range(geometry.N_LEGS)]
        foot_of_link = self._foot_of_link
        n_body = 0
        for cp in p.getContactPoints(bodyA=self.robot_id, physicsClientId=self._client):
            leg = foot_of_link.get(cp[3])
            if leg is None:
                if cp[3] == -1 and cp[2] != self.robot_id:  # the body on the terrain, not a leg
                    n_body += 1
                continue
            # PyBullet: the normal on B points towards A, but the friction directions d1, d2
            # keep the orientation of its internal contact manifold, whose body order varies
            # with the pair (flat ground one way, rocks, blocks and the board the other). They
            # were built right-handed about the manifold's normal, so (d1 x d2) . n says which
            # way round they are: +1 -> they are the directions of the force on A (the foot).
            # Checked against the foot joint's reaction force on every terrain
            # (tests/test_sim_backend.py).
            (n0, n1, n2), fn, f1, (a0, a1, a2), f2, (b0, b1, b2) = cp[7], *cp[9:14]
            # n = cp[7], d1 = (a0, a1, a2), d2 = (b0, b1, b2)
            h = (n0 * (a1 * b2 - a2 * b1) + n1 * (a2 * b0 - a0 * b2)
                 + n2 * (a0 * b1 - a1 * b0))
            if h < 0.0:
                f1, f2 = -f1, -f2
            a = acc[leg]
            a[0] += fn * n0 + f1 * a0 + f2 * b0
            a[1] += fn * n1 + f1 * a1 + f2 * b1
            a[2] += fn * n2 + f1 * a2 + f2 * b2
        # the body's contact points of this world state, for body_contacts()
        self._body_contacts_at = (self._step_count, n_body)
        return acc

    def _foot_forces_world(self) -> np.ndarray:
        """Contact force of the terrain on each foot sphere, world frame (6, 3) [N]."""
        return np.array(self._foot_force_lists())

    def _foot_forces_sensor_frame(self) -> list[list[float]]:
        """Contact forces rotated into each foot's sensor frame, 6 x [x, y, z] [N]: R^T f.

        Plain-Python arithmetic on the few loaded feet: this runs every physics step, where
        numpy's per-call overhead on 3-vectors costs more than the arithmetic. R is Bullet's
        own quaternion-to-matrix (btMatrix3x3::setRotation, what getMatrixFromQuaternion
        returns), written out: the same floats without a PyBullet call per foot
        (tests/backends/test_sim_backend.py checks it against getMatrixFromQuaternion).
        """
        acc = self._foot_force_lists()
        foot_ids = self._foot_ids
        loaded = [i for i, f in enumerate(acc) if f[0] or f[1] or f[2]]
        if loaded:
            states = p.getLinkStates(
                self.robot_id, [foot_ids[i] for i in loaded], physicsClientId=self._client
            )
            for leg, st in zip(loaded, states):
                m = bullet_matrix_from_quaternion(st[5])  # row-major world-from-sensor
                fx, fy, fz = acc[leg]
                acc[leg] = [
                    m[0] * fx + m[3] * fy + m[6] * fz,
                    m[1] * fx + m[4] * fy + m[7] * fz,
                    m[2] * fx + m[5] * fy + m[8] * fz,
                ]
        return acc

    def _read_joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        states = p.getJointStates(self.robot_id, self._joint_ids, physicsClientId=self._client)
        return np.array([s[0] for s in states]), np.array([s[1] for s in states])

    def _sample_imu(self) -> None:
        quat_wxyz, rate_body = self._true_imu()
        q, w = self._imu_model.measure(quat_wxyz, rate_body)
        self._imu_reading = ImuReading(q, w, self._time_s)

    def _true_imu(self) -> tuple[np.ndarray, np.ndarray]:
        """True wxyz orientation of the base and its angular rate in the body frame, R^T w.

        R is :func:`~hexapod_gym.robot.rotations.matrices_from_xyzw`'s expressions on plain
        floats (the same floats); the product stays numpy's (its summation order).
        """
        c, rid = self._client, self.robot_id
        _, (x, y, z, w) = p.getBasePositionAndOrientation(rid, physicsClientId=c)
        _, ang_world = p.getBaseVelocity(rid, physicsClientId=c)
        rot = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])
        return np.array([w, x, y, z]), rot.T @ np.array(ang_world)

    # ------------------------------------------------------------------ servo interface
    def true_motor_torques_nm(self) -> np.ndarray:
        """Torque [N m] (18,) the last physics step applied to the joints as torque control,
        joint-angle direction: the AX-12A model's motor torque, drive and back-EMF (with
        ``gear_friction="explicit"`` minus that friction; the constraint friction of the
        default is not in it) (sim only)."""
        return self._forces_buf.copy()

    def step(self) -> None:
        if self._closed:
            raise RuntimeError("backend is closed")
        self._activate_due_goals()
        n = self._substeps
        if n > 1 and self._daq_noise_batchable(n):
            self._daq.draw_noise(n)
        for _ in range(n):
            self._physics_step()

    def _daq_noise_batchable(self, n_steps: int) -> bool:
        """Whether the DAQ noise of the next ``n_steps`` physics steps can be drawn at once:
        the IMU, the only other user of the generator, draws nothing before the last of them
        (it samples after the DAQ within a step)."""
        if not self._imu_draws:
            return True
        first = self._step_count + 1
        return all((first + i) % self._imu_every for i in range(n_steps - 1))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            try:
                p.disconnect(physicsClientId=self._client)
            except p.error:
                pass

    # ------------------------------------------------------------------ ground truth (sim only)
    @property
    def client_id(self) -> int:
        return self._client

    def true_joint_angles_rad(self) -> np.ndarray:
        """Joint angles [rad] (18,), leg-major, from the last physics step (sim only)."""
        return self._q.copy()

    def true_base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World position [m] and wxyz orientation of {B} (sim only, privileged)."""
        com, quat = p.getBasePositionAndOrientation(self.robot_id, physicsClientId=self._client)
        rot = matrices_from_xyzw(np.array([quat]))[0]
        pos = np.array(com) - rot @ self._base_com_local
        return pos, np.array([quat[3], quat[0], quat[1], quat[2]])

    def true_body_state(self) -> tuple[np.ndarray, float, float, float]:
        """World position [m] of {B} and its roll, pitch, yaw [rad] (sim only, privileged).

        Scalar arithmetic (this runs every control period): {B} origin = COM - R c, with R from
        the xyzw quaternion (:func:`~hexapod_gym.robot.rotations.rotate_xyzw`) and c the base's
        centre of mass in {B}; ZYX angles by :func:`~hexapod_gym.robot.rotations.rpy_from_wxyz`.
        """
        com, (x, y, z, w) = p.getBasePositionAndOrientation(self.robot_id,
                                                            physicsClientId=self._client)
        rx, ry, rz = rotate_xyzw(x, y, z, w, self._base_com_local_xyz)
        pos = np.array([com[0] - rx, com[1] - ry, com[2] - rz])
        roll, pitch, yaw = rpy_from_wxyz(w, x, y, z)
        return pos, roll, pitch, yaw

    def true_base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear [m/s] and angular [rad/s] velocity of the body in the world frame (sim only).

        The linear velocity is that of the body's centre of mass (PyBullet's base velocity).
        """
        lin, ang = p.getBaseVelocity(self.robot_id, physicsClientId=self._client)
        return np.array(lin), np.array(ang)

    def link_masses_kg(self) -> dict[str, float]:
        """Mass [kg] of the body (``base_link``, payload included) and every link, by name."""
        c, rid = self._client, self.robot_id
        out = {p.getBodyInfo(rid, physicsClientId=c)[0].decode():
               float(p.getDynamicsInfo(rid, -1, physicsClientId=c)[0])}
        for j in range(p.getNumJoints(rid, physicsClientId=c)):
            name = p.getJointInfo(rid, j, physicsClientId=c)[12].decode()
            out[name] = float(p.getDynamicsInfo(rid, j, physicsClientId=c)[0])
        return out

    def true_foot_forces_world_n(self) -> np.ndarray:
        """Unfiltered contact force on each foot, world frame (6, 3) [N] (sim only)."""
        return self._foot_forces_world()

    def true_sensor_axes_world(self) -> np.ndarray:
        """Unit z axis of each foot's force-sensor frame in the world frame (6, 3) (sim only)."""
        states = p.getLinkStates(self.robot_id, self._foot_ids, physicsClientId=self._client)
        # getMatrixFromQuaternion is row-major world-from-sensor: its third column is the axis.
        return np.array([p.getMatrixFromQuaternion(st[5])[2::3] for st in states])

    def body_contacts(self) -> int:
        """Number of contact points between the body link and the terrain (sim only)."""
        step, n = getattr(self, "_body_contacts_at", (None, 0))
        if step == self._step_count:  # counted by this physics step's contact pass
            return n
        return sum(1 for cp in p.getContactPoints(bodyA=self.robot_id, linkIndexA=-1,
                                                  physicsClientId=self._client)
                   if cp[2] != self.robot_id)  # a leg folded onto the body is no fall

    def leg_contact_loads_n(self) -> tuple[float, float, float]:
        """(feet, other leg links, body) vertical contact force on the robot [N] now (sim only).

        The z part of each contact's normal force (the normal on B points towards the robot),
        summed per link class; shanks and femurs resting on block edges show as leg load.
        """
        feet = legs = body = 0.0
        foot_links = self._foot_links
        for cp in p.getContactPoints(bodyA=self.robot_id, physicsClientId=self._client):
            if cp[2] == self.robot_id:
                continue  # self-collision: internal, not a load from the terrain
            fz = cp[9] * cp[7][2]  # normal force along the normal on B (towards A), z part
            link = cp[3]
            if link in foot_links:
                feet += fz
            elif link == -1:
                body += fz
            else:
                legs += fz
        return feet, legs, body

    # ------------------------------------------------------------------ rendering
    def camera_rgb(self, target_xyz, distance_m: float, yaw_deg: float, pitch_deg: float,
                   width_px: int, height_px: int) -> np.ndarray:
        """RGB image (height_px, width_px, 3) uint8 of PyBullet's tiny renderer: a 60 deg
        field of view, clip planes 0.02 m and 10 m, camera orbiting ``target_xyz`` [m]."""
        c, w, h = self._client, width_px, height_px
        view = p.computeViewMatrixFromYawPitchRoll(
            cameraTargetPosition=target_xyz, distance=distance_m,
            yaw=yaw_deg, pitch=pitch_deg, roll=0.0, upAxisIndex=2,
            physicsClientId=c)
        proj = p.computeProjectionMatrixFOV(fov=60.0, aspect=w / h, nearVal=0.02, farVal=10.0,
                                            physicsClientId=c)
        _, _, px, _, _ = p.getCameraImage(w, h, view, proj, renderer=p.ER_TINY_RENDERER,
                                          physicsClientId=c)
        return np.asarray(px, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()

    def follow_camera(self, target_xyz, distance_m: float, yaw_deg: float,
                      pitch_deg: float) -> None:
        """Point the GUI's debug camera at ``target_xyz`` [m] (no effect in DIRECT mode)."""
        p.resetDebugVisualizerCamera(distance_m, yaw_deg, pitch_deg, target_xyz,
                                     physicsClientId=self._client)

