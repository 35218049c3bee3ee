"""Speed benchmark of the simulator: simulated seconds per wall second on one core.

Two rows, same model, same world, same physics rate:

* ``bare PyBullet`` - ``stepSimulation`` only, the robot held standing by PyBullet's built-in
  position motors (no actuator model, no sensors: the floor of what this model can cost);
* ``SimBackend`` - the servo interface: the AX-12A torque law every physics step, foot-force
  contacts rotated into the sensor frames and filtered, IMU and present-position sampling, and a
  goal write + sensor read every control period (the open-loop tripod shuffle).

    python -m hexapod_gym.tools.speed [--seconds 20] [--physics-hz 500]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import pybullet as p

from hexapod_gym.backends.sim import SimBackend, SimConfig
from hexapod_gym.tools.scripted import shuffle_goal_ticks


def _pin_to_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
        except OSError:
            pass


def bare_pybullet(seconds: float, physics_hz: float) -> float:
    """Simulated s per wall s of stepSimulation alone on the backend's world."""
    backend = SimBackend(SimConfig(physics_hz=physics_hz).noiseless(), seed=0)
    c, rid = backend.client_id, backend.robot_id
    q = backend.true_joint_angles_rad()
    p.setJointMotorControlArray(rid, backend._joint_ids, p.POSITION_CONTROL,
                                targetPositions=q.tolist(), forces=[1.39] * 18,
                                physicsClientId=c)
    n = int(seconds * physics_hz)
    t0 = time.perf_counter()
    for _ in range(n):
        p.stepSimulation(physicsClientId=c)
    wall = time.perf_counter() - t0
    backend.close()
    return seconds / wall


def sim_backend(seconds: float, physics_hz: float) -> float:
    """Simulated s per wall s of the servo interface running the tripod shuffle."""
    backend = SimBackend(SimConfig(physics_hz=physics_hz), seed=0)
    n = int(seconds / backend.control_period_s)
    goals = [shuffle_goal_ticks(i * backend.control_period_s) for i in range(n)]
    t0 = time.perf_counter()
    for goal in goals:
        backend.write_goal_ticks(goal)
        backend.step()
        backend.read_present_ticks()
        backend.read_imu()
        backend.read_foot_forces_n()
    wall = time.perf_counter() - t0
    backend.close()
    return seconds / wall


def main(argv: list[str] | None = None) -> int:
    """Command-line entry (``hexapod-gym speed``): print the table, exit status 0."""
    measure(argv)
    return 0


def measure(argv: list[str] | None = None) -> dict[str, float]:
    """Run the benchmark, print the table and return the speed of each row."""
    ap = argparse.ArgumentParser(description="simulator speed benchmark")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per row")
    ap.add_argument("--physics-hz", type=float, default=SimConfig().physics_hz)
    ap.add_argument("--repeats", type=int, default=3, help="best of N")
    args = ap.parse_args(argv)
    _pin_to_one_core()
    rows = {
        "bare PyBullet stepping": max(bare_pybullet(args.seconds, args.physics_hz)
                                      for _ in range(args.repeats)),
        "SimBackend (AX-12A + sensors)": max(sim_backend(args.seconds, args.physics_hz)
                                             for _ in range(args.repeats)),
    }
    bare = rows["bare PyBullet stepping"]
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"python {platform.python_version()}, physics {args.physics_hz:g} Hz, "
          f"best of {args.repeats} x {args.seconds:g} simulated s, one core")
    print("| what | sim s / wall s | us per physics step | cost vs bare |")
    print("|---|---|---|---|")
    for name, speed in rows.items():
        us = 1e6 / (speed * args.physics_hz)
        print(f"| {name} | {speed:.2f} | {us:.0f} | {bare / speed:.2f}x |")
    return rows


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
