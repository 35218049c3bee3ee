"""Speed benchmark of the simulator: simulated seconds per wall second on one core.

Two rows, same model, same world, same physics rate:

* ``bare PyBullet`` - ``stepSimulation`` only, the robot held standing by PyBullet's built-in
  position motors (no actuator model, no sensors: the floor of what this model can cost;
  :func:`hexapod_gym.perf.bare_pybullet.standing_flat`);
* ``SimBackend`` - the servo interface: the AX-12A torque law every physics step, foot-force
  contacts rotated into the sensor frames and filtered, IMU and present-position sampling, and a
  goal write + sensor read every control period (the open-loop tripod shuffle).

    python -m hexapod_gym.perf.sim_speed [--seconds 20] [--physics-hz 500]
    hexapod-gym speed [...]
"""

from __future__ import annotations

import argparse

from hexapod_gym._command import positive_float, positive_int, standalone
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.perf.bare_pybullet import standing_flat
from hexapod_gym.perf.timing import clock, machine_summary, one_core, since
from hexapod_gym.tools.scripted import shuffle_goal_ticks


def bare_pybullet(seconds: float, physics_hz: float) -> float:
    """Simulated s per wall s of stepSimulation alone on the backend's world."""
    return float(standing_flat(seconds, physics_hz)[0])


def sim_backend(seconds: float, physics_hz: float) -> float:
    """Simulated s per wall s of the servo interface running the tripod shuffle."""
    backend = SimBackend(SimConfig(physics_hz=physics_hz), seed=0)
    n = int(seconds / backend.control_period_s)
    goals = [shuffle_goal_ticks(i * backend.control_period_s) for i in range(n)]
    t0 = clock()
    for goal in goals:
        backend.write_goal_ticks(goal)
        backend.step()
        backend.read_present_ticks()
        backend.read_imu()
        backend.read_foot_forces_n()
    wall = since(t0)[0]
    backend.close()
    return seconds / wall


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym speed``."""
    ap.add_argument("--seconds", type=positive_float, default=20.0, help="simulated seconds per row")
    ap.add_argument("--physics-hz", type=positive_float, default=SimConfig().physics_hz,
                    help=f"physics rate [Hz] (default {SimConfig().physics_hz:g})")
    ap.add_argument("--repeats", type=positive_int, default=3, help="best of N")


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym speed``: print the table, exit status 0."""
    _measure(args)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.perf.sim_speed``: the same as ``hexapod-gym speed``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym speed",
                      description="simulator speed benchmark")


def measure(argv: list[str] | None = None) -> dict[str, float]:
    """Run the benchmark, print the table and return the speed of each row [sim s / wall s]."""
    ap = argparse.ArgumentParser(prog="hexapod-gym speed")
    add_arguments(ap)
    return _measure(ap.parse_args(argv))


def _measure(args: argparse.Namespace) -> dict[str, float]:
    with one_core():
        rows = {
            "bare PyBullet stepping": max(bare_pybullet(args.seconds, args.physics_hz)
                                          for _ in range(args.repeats)),
            "SimBackend (AX-12A + sensors)": max(sim_backend(args.seconds, args.physics_hz)
                                                 for _ in range(args.repeats)),
        }
    bare = rows["bare PyBullet stepping"]
    print(f"machine: {machine_summary()}, physics {args.physics_hz:g} Hz, "
          f"best of {args.repeats} x {args.seconds:g} simulated s, one core")
    from hexapod_gym._tables import markdown_table

    print(markdown_table(
        ["what", "sim s / wall s", "us per physics step", "cost vs bare"],
        [[name, f"{speed:.2f}", f"{1e6 / (speed * args.physics_hz):.0f}", f"{bare / speed:.2f}x"]
         for name, speed in rows.items()]))
    return rows


if __name__ == "__main__":
    raise SystemExit(main())
