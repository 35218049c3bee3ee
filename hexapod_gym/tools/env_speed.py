"""Speed of ``PhantomXPosture-v0``: simulated seconds per wall second on one core, layer by layer.

All rows but the first run the default env's scene - the Table E.1 block field, the walking
parameter set, walking forward at 0.082 m/s from x = -0.7 m - for the same simulated time at
the same physics rate (500 Hz) and control period (10 ms):

* ``bare PyBullet, standing (flat)`` - the foundation benchmark of :mod:`hexapod_gym.tools.speed`;
* ``bare PyBullet, walking replay`` - ``stepSimulation`` only, the joints driven by PyBullet's
  built-in position motors through the joint angles of a recorded classical run: the physics of
  the same model doing the same motion on the same terrain, with no actuator model, sensors or
  controller (the floor of what the env can cost);
* ``SimBackend, goal replay`` - the servo interface (AX-12A torque law, foot-force contacts and
  DAQ filter, IMU, present positions) replaying the recorded goal ticks;
* ``SimBackend + PostureController`` - the classical controller run directly on the backend;
* ``env residual, zero action`` - ``gym.make("PhantomXPosture-v0")`` with its wrappers, the
  controller inside, observation, reward, metrics and info every step;
* ``env servo + classical policy`` - servo mode driven by ``env.classical_policy()``.

Best of ``--repeats`` (the rows are interleaved in each repeat, so background load hits them
alike). ``--profile`` prints a cProfile of the env row.

    python -m hexapod_gym.tools.env_speed [--seconds 10] [--repeats 5] [--profile]
    hexapod-gym env-speed [...]
"""

from __future__ import annotations

import argparse
import cProfile
import os
import platform
import pstats
import time

import gymnasium as gym
import numpy as np
import pybullet as p

import hexapod_gym  # noqa: F401  (registers PhantomXPosture-v0)
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control.posture_controller import PostureController
from hexapod_gym.robot.servo_map import ticks_to_radians
from hexapod_gym.tools.speed import bare_pybullet

ENV_ID = "PhantomXPosture-v0"


def _pin_to_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        except OSError:
            pass


def _scene():
    """The default env's config, terrain, controller parameters and command (built once)."""
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    scene = (env.sim_config, env.terrain, env.controller_params, env.command)
    env.close()
    return scene


def record_goals(scene, steps: int) -> np.ndarray:
    """Goal ticks of a classical run on the scene (not timed)."""
    cfg, terrain, params, cmd = scene
    with SimBackend(cfg, terrain=terrain, seed=0) as b:
        ctrl = PostureController(params, "compensated", b.control_period_s)
        goals = []
        for _ in range(steps):
            goal = ctrl.step(b.read_present_ticks(), b.read_imu(), b.read_foot_forces_n(), cmd)
            b.write_goal_ticks(goal)
            b.step()
            goals.append(goal)
    return np.array(goals)


def bare_walking_replay(scene, goals: np.ndarray) -> float:
    """stepSimulation only, PyBullet position motors following the recorded joint angles."""
    cfg, terrain, _, _ = scene
    b = SimBackend(cfg.noiseless(), terrain=terrain, seed=0)
    c, rid, joints = b.client_id, b.robot_id, b._joint_ids
    targets = [ticks_to_radians(gl).tolist() for gl in goals]
    forces = [b.config.actuator.stall_torque_nm] * len(joints)
    substeps = b._substeps
    t0 = time.perf_counter()
    for q in targets:
        p.setJointMotorControlArray(rid, joints, p.POSITION_CONTROL, targetPositions=q,
                                    forces=forces, physicsClientId=c)
        for _ in range(substeps):
            p.stepSimulation(physicsClientId=c)
    wall = time.perf_counter() - t0
    b.close()
    return len(goals) * cfg.control_period_s / wall


def backend_replay(scene, goals: np.ndarray) -> float:
    cfg, terrain, _, _ = scene
    b = SimBackend(cfg, terrain=terrain, seed=0)
    t0 = time.perf_counter()
    for goal in goals:
        b.read_present_ticks()
        b.read_imu()
        b.read_foot_forces_n()
        b.write_goal_ticks(goal)
        b.step()
    wall = time.perf_counter() - t0
    b.close()
    return len(goals) * cfg.control_period_s / wall


def backend_controller(scene, steps: int) -> float:
    cfg, terrain, params, cmd = scene
    b = SimBackend(cfg, terrain=terrain, seed=0)
    ctrl = PostureController(params, "compensated", b.control_period_s)
    t0 = time.perf_counter()
    for _ in range(steps):
        goal = ctrl.step(b.read_present_ticks(), b.read_imu(), b.read_foot_forces_n(), cmd)
        b.write_goal_ticks(goal)
        b.step()
    wall = time.perf_counter() - t0
    b.close()
    return steps * cfg.control_period_s / wall


def env_residual(steps: int, profile: bool = False) -> float:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    prof = cProfile.Profile() if profile else None
    t0 = time.perf_counter()
    if prof:
        prof.enable()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            raise RuntimeError("episode ended inside the benchmark: use fewer --seconds")
    if prof:
        prof.disable()
    wall = time.perf_counter() - t0
    dt = env.unwrapped.control_period_s
    env.close()
    if prof:
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    return steps * dt / wall


def env_servo_classical(steps: int) -> float:
    env = gym.make(ENV_ID, control_mode="servo")
    obs, _ = env.reset(seed=0)
    policy = env.unwrapped.classical_policy()
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(policy(obs))
        if term or trunc:
            raise RuntimeError("episode ended inside the benchmark: use fewer --seconds")
    wall = time.perf_counter() - t0
    dt = env.unwrapped.control_period_s
    env.close()
    return steps * dt / wall


def main(argv: list[str] | None = None) -> int:
    measure(argv)
    return 0


def measure(argv: list[str] | None = None) -> dict[str, float]:
    """Run the benchmark, print the table and return the best speed of each row."""
    ap = argparse.ArgumentParser(description="PhantomXPosture-v0 speed, layer by layer")
    ap.add_argument("--seconds", type=float, default=10.0,
                    help="simulated seconds per row (the default run crosses at ~13 s)")
    ap.add_argument("--repeats", type=int, default=5, help="best of N")
    ap.add_argument("--profile", action="store_true", help="cProfile the env row once")
    args = ap.parse_args(argv)
    _pin_to_one_core()
    scene = _scene()
    steps = round(args.seconds / scene[0].control_period_s)
    goals = record_goals(scene, steps)
    rows: dict[str, list[float]] = {k: [] for k in (
        "bare PyBullet, standing (flat)", "bare PyBullet, walking replay",
        "SimBackend, goal replay", "SimBackend + PostureController",
        "env residual, zero action", "env servo + classical policy")}
    for _ in range(args.repeats):
        vals = [
            bare_pybullet(args.seconds, scene[0].physics_hz),
            bare_walking_replay(scene, goals),
            backend_replay(scene, goals),
            backend_controller(scene, steps),
            env_residual(steps),
            env_servo_classical(steps),
        ]
        for k, v in zip(rows, vals):
            rows[k].append(v)
    best = {k: max(v) for k, v in rows.items()}
    bare = best["bare PyBullet, walking replay"]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores "
          f"(pinned to one), python {platform.python_version()}, physics "
          f"{scene[0].physics_hz:g} Hz, control {1 / scene[0].control_period_s:g} Hz, "
          f"best of {args.repeats} x {args.seconds:g} simulated s")
    print("| what | sim s / wall s | us per control step | cost vs bare walking replay |")
    print("|---|---|---|---|")
    for name, speed in best.items():
        us = 1e6 * scene[0].control_period_s / speed
        print(f"| {name} | {speed:.2f} | {us:.0f} | {bare / speed:.2f}x |")
    if args.profile:
        env_residual(steps, profile=True)
    return best


if __name__ == "__main__":
    main()
