"""The floor of what the simulator can cost: ``stepSimulation`` alone on the backend's world.

The robot is held by PyBullet's built-in position motors instead of the AX-12A model, with no
sensors and no controller. This is the one perf module that calls PyBullet directly (it
measures PyBullet itself); the worlds come from :class:`~hexapod_gym.backends.sim.SimBackend`.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from hexapod_gym.backends.sim import SimBackend, SimConfig
from hexapod_gym.perf.timing import clock, since
from hexapod_gym.robot.geometry import TICKS_PER_RAD
from hexapod_gym.robot.servo_map import ticks_to_radians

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
