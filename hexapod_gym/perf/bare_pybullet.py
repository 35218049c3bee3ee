"""The floor of what the simulator can cost: ``stepSimulation`` alone on the backend's world.

The robot is held by PyBullet's built-in position motors instead of the AX-12A model, with no
sensors and no controller. This is the one perf module that calls PyBullet directly (it
measures PyBullet itself); the worlds come from :class:`~hexapod_gym.backends.sim.SimBackend`.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.perf.timing import clock, since
from hexapod_gym.robot.geometry import TICKS_PER_RAD
from hexapod_gym.robot.servo_map import ticks_to_radians
from hexapod_gym.robot.urdf import urdf_path

#: Force limit of the holding motors of the standing rows [N m]: the AX-12A stall torque
#: (1.3875 N m at the model's supply voltage, robot.ax12.AX12AParams.stall_torque_nm), rounded.
HOLD_TORQUE_NM = 1.39


def standing_flat(seconds: float, physics_hz: float) -> np.ndarray:
    """(sim s per wall s, sim s per CPU s) of stepping the robot standing on the flat floor."""
    backend = SimBackend(SimConfig(physics_hz=physics_hz).noiseless(), seed=0)
    c, rid = backend.client_id, backend.robot_id
    p.setJointMotorControlArray(rid, backend._joint_ids, p.POSITION_CONTROL,
                                targetPositions=backend.true_joint_angles_rad().tolist(),
                                forces=[HOLD_TORQUE_NM] * 18, physicsClientId=c)
    n = int(seconds * physics_hz)
    t0 = clock()
    for _ in range(n):
        p.stepSimulation(physicsClientId=c)
    wall = since(t0)
    backend.close()
    return seconds / wall


def walking_replay(config: SimConfig, terrain, goals: np.ndarray) -> np.ndarray:
    """(sim s per wall s, sim s per CPU s) of stepping with PyBullet's position motors
    following the joint angles of recorded goal ticks (one row per control period)."""
    b = SimBackend(config.noiseless(), terrain=terrain, seed=0)
    c, rid, joints = b.client_id, b.robot_id, b._joint_ids
    targets = [ticks_to_radians(gl).tolist() for gl in goals]
    forces = [b.config.actuator.stall_torque_nm] * len(joints)
    substeps = b._substeps
    t0 = clock()
    for q in targets:
        p.setJointMotorControlArray(rid, joints, p.POSITION_CONTROL, targetPositions=q,
                                    forces=forces, physicsClientId=c)
        for _ in range(substeps):
            p.stepSimulation(physicsClientId=c)
    wall = since(t0)
    b.close()
    return len(goals) * config.control_period_s / wall


def torque_p_law(config: SimConfig, terrain, goals: np.ndarray) -> np.ndarray:
    """(sim s per wall s, sim s per CPU s) of the torque-only floor: the backend's world with its
    friction motors switched off, and a Python P-D law on all 18 joints every physics step
    (one ``getJointStates``, one ``setJointMotorControlArray(TORQUE_CONTROL)``, one
    ``stepSimulation``) following the joint angles of recorded goal ticks.

    The gains are the AX-12A model's: the proportional gain of its compliance ramp (stall torque
    over the factory 32-tick compliance slope, robot.ax12.AX12AParams) and its back-EMF damping
    (speed_damping), the torque clipped at the stall torque. What PyBullet costs with no
    constraint motors at all and the least Python a torque-controlled robot needs.
    """
    b = SimBackend(config.noiseless(), terrain=terrain, seed=0)
    c, rid, joints = b.client_id, b.robot_id, b._joint_ids
    act = b.config.actuator
    p.setJointMotorControlArray(rid, joints, p.VELOCITY_CONTROL, targetVelocities=[0.0] * 18,
                                forces=[0.0] * 18, physicsClientId=c)
    kp = act.stall_torque_nm / (act.compliance_slope_ticks / TICKS_PER_RAD)
    kd = act.speed_damping
    limit = act.stall_torque_nm
    targets = [ticks_to_radians(gl).tolist() for gl in goals]
    substeps = b._substeps
    t0 = clock()
    for qt in targets:
        for _ in range(substeps):
            states = p.getJointStates(rid, joints, physicsClientId=c)
            tau = [max(-limit, min(limit, kp * (t - s[0]) - kd * s[1]))
                   for t, s in zip(qt, states)]
            p.setJointMotorControlArray(rid, joints, p.TORQUE_CONTROL, forces=tau,
                                        physicsClientId=c)
            p.stepSimulation(physicsClientId=c)
    wall = since(t0)
    b.close()
    return len(goals) * config.control_period_s / wall


def _hold(c: int, rid: int, joints: list[int], angles: list[float]) -> None:
    p.setJointMotorControlArray(rid, joints, p.POSITION_CONTROL, targetPositions=angles,
                                forces=[HOLD_TORQUE_NM] * len(joints), physicsClientId=c)


def robots_per_world(n: int, seconds: float, spacing_m: float = 2.0) -> dict:
    """Several robots in one PyBullet world against one world per robot (flat floor, standing,
    held by position motors with a small joint wobble so contacts change; physics only).

    Layout "worlds": n SimBackend worlds of one robot, each stepped in turn. Layout "one
    world": the first world with n - 1 more copies of the URDF, ``spacing_m`` apart in y,
    stepped once per physics step. Returns the per-robot sim s per wall s and per CPU s of
    both (2-arrays) and ``identical``: whether robot 0's final base pose and joint states are
    bit for bit the same in both layouts (the one-world solver sees more bodies).
    """
    cfg = SimConfig().noiseless()
    steps = int(seconds * cfg.physics_hz)

    def wobble(k: int, q0: list[float]) -> list[float]:
        return [q + 0.05 * np.sin(2 * np.pi * 2.0 * k / cfg.physics_hz + j)
                for j, q in enumerate(q0)]

    def state(c: int, rid: int, joints: list[int]) -> np.ndarray:
        pos, orn = p.getBasePositionAndOrientation(rid, physicsClientId=c)
        js = [s[:2] for s in p.getJointStates(rid, joints, physicsClientId=c)]
        return np.concatenate([pos, orn, np.ravel(js)])

    # --- one world per robot
    worlds = [SimBackend(cfg, seed=0) for _ in range(n)]
    q0 = worlds[0].true_joint_angles_rad().tolist()
    t0 = clock()
    for k in range(steps):
        q = wobble(k, q0)
        for b in worlds:
            _hold(b.client_id, b.robot_id, b._joint_ids, q)
            p.stepSimulation(physicsClientId=b.client_id)
    sep = since(t0)
    ref = state(worlds[0].client_id, worlds[0].robot_id, worlds[0]._joint_ids)
    for b in worlds:
        b.close()

    # --- n robots in one world
    b = SimBackend(cfg, seed=0)
    c, joints = b.client_id, b._joint_ids
    base_pos, base_orn = p.getBasePositionAndOrientation(b.robot_id, physicsClientId=c)
    robots = [b.robot_id]
    for i in range(1, n):
        rid = p.loadURDF(str(urdf_path()), [0.0, spacing_m * i, 1.0],
                         flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
        for j, qj in zip(joints, q0):
            p.resetJointState(rid, j, float(qj), 0.0, physicsClientId=c)
        p.resetBasePositionAndOrientation(
            rid, [base_pos[0], base_pos[1] + spacing_m * i, base_pos[2]], base_orn,
            physicsClientId=c)
        robots.append(rid)
    # the first robot's world was settled by SimBackend; re-create the others' start
    t0 = clock()
    for k in range(steps):
        q = wobble(k, q0)
        for rid in robots:
            _hold(c, rid, joints, q)
        p.stepSimulation(physicsClientId=c)
    one = since(t0)
    identical = bool(np.array_equal(state(c, robots[0], joints), ref))
    b.close()
    sim = n * steps / cfg.physics_hz
    return {"worlds": sim / sep, "one_world": sim / one, "identical": identical}
