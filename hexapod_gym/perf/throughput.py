"""Throughput of the simulator and the env: simulated s per wall s and decisions per s, one core.

Every row runs the default env's scene (the Table E.1 block field, the walking parameter set,
walking forward at 0.082 m/s; 500 Hz physics, 10 ms control period) for the same simulated
time, and is reported as a ratio to the first row, measured side by side in the same run: each
repeat runs every row once, in turn (interleaved), and each row keeps its best repeat, so
background load on a shared machine hits the rows alike.

* ``bare PyBullet, torque-only floor`` - the backend's world with its friction motors off and a
  Python P-D law on the 18 joints at 500 Hz (:func:`~hexapod_gym.perf.bare_pybullet.torque_p_law`):
  what PyBullet costs with no constraint motors and the least Python a torque-driven robot needs;
* ``bare PyBullet, walking replay`` - PyBullet's position motors following the joint angles of
  a recorded classical walk (:func:`~hexapod_gym.perf.bare_pybullet.walking_replay`);
* ``SimBackend, goal replay`` - the servo interface replaying the recorded goal ticks;
* ``env residual, zero action`` - ``gym.make("PhantomXPosture-v0")``, the classical controller
  inside (one decision = one ``env.step``);
* ``env servo + classical policy`` - servo mode, ``env.classical_policy()`` deciding;
* ``env residual, explicit gear friction`` - the env row with ``SimConfig(gear_friction=
  "explicit")``: the friction as a torque instead of PyBullet's velocity-constraint motors
  (a different physics, off by default; what the solver's friction constraints cost);
* ``batched env, N = 1, 4, 16, 64`` - ``hexapod_gym.envs.vector.PhantomXVectorEnv`` (N robots in one
  process, zero action; N decisions per step) where that module imports, else skipped;
* ``MuJoCo: ...`` - the backend replay, the env row and the batched env (N = 16) on the MuJoCo
  engine (``backend="mujoco"``), where the optional package imports, with the ratio of the
  MuJoCo env to the PyBullet env row of the same run (goals: >= 3x; batched >= 40 sim s per
  wall s on one core);
* ``2 processes, env residual`` - two processes, each pinned to its own core, each running the
  env row's timed loop from a common start; throughput = the sum of their speeds, and its ratio
  to one process of the same run (run after the one-core rows) (the goal is >= 1.85x; it needs two idle cores).

Decisions per s are control periods per wall second (env steps, or per robot summed for the
batched env); for the bare and backend rows, the control periods they replay.

    python -m hexapod_gym.perf.throughput [--seconds 5] [--repeats 3] [--no-processes]
        [--ns 1 4 16 64]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os

import numpy as np

from hexapod_gym._command import positive_float, positive_int, standalone
from hexapod_gym.perf import env_speed
from hexapod_gym.perf.bare_pybullet import torque_p_law
from hexapod_gym.perf.timing import clock, machine_summary, one_core, since

MJ_ENV = env_speed.MJ_ENV
MJ_BATCH = 16
MJ_BATCHED = f"MuJoCo: batched env, N = {MJ_BATCH}, zero action"
MJ_BATCHED_LOOP = (f"MuJoCo: batched env, N = {MJ_BATCH}, zero action, one backend per robot "
                   f"(batched_physics=False)")
FLOOR = "bare PyBullet, torque-only floor (Python P-D law, 18 joints, 500 Hz)"
BATCH_SIZES = (1, 4, 16, 64)
#: Fewest control periods a batched row steps per robot (N = 64 would get 7 at 5 s).
MIN_BATCH_STEPS = 20


def env_residual_explicit_friction(steps: int) -> np.ndarray:
    """The env row with the explicit gear-friction option (other trajectories)."""
    import gymnasium as gym

    from hexapod_gym.backends.config import SimConfig

    env = gym.make(env_speed.ENV_ID, sim_config=SimConfig(gear_friction="explicit"))
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    t0 = clock()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            raise RuntimeError("episode ended inside the benchmark: use fewer --seconds")
    took = since(t0)
    dt = env.unwrapped.control_period_s
    env.close()
    return steps * dt / took


def vector_env_class():
    """:class:`~hexapod_gym.envs.vector.PhantomXVectorEnv`, or None where that module does not
    import (its batched rows are then skipped)."""
    try:
        from hexapod_gym.envs.vector import PhantomXVectorEnv
    except ImportError:
        return None
    return PhantomXVectorEnv


def batched_env(cls, n: int, steps: int, dt: float, backend: str = "sim",
                batched_physics: bool = True) -> np.ndarray:
    """Sim s per wall s summed over the N robots of the batched env (MuJoCo: its
    simulations stepped at once, or with ``batched_physics=False`` one backend per robot)."""
    kwargs = {"batched_physics": batched_physics} if backend == "mujoco" else {}
    env = cls(num_envs=n, backend=backend, **kwargs)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    t0 = clock()
    for _ in range(steps):
        env.step(action)
    took = since(t0)
    env.close()
    return n * steps * dt / took


def _worker(core: int, steps: int, barrier, queue) -> None:
    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {core})
        except OSError:
            pass
    # (unpickling this function imported hexapod_gym, whose __init__ registered the env)
    env_speed.env_residual(20)  # warm up imports and caches
    barrier.wait()  # both processes start their timed runs together
    queue.put(env_speed.env_residual(steps))


def two_processes(steps: int) -> float | None:
    """Simulated s per wall s of two env-residual processes on two cores, summed (None: fewer
    than 2 cores). Each runs the env row's timed loop after a common start."""
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if len(cores) < 2:
        return None
    ctx = mp.get_context("spawn")
    queue, barrier = ctx.Queue(), ctx.Barrier(2)
    procs = [ctx.Process(target=_worker, args=(core, steps, barrier, queue))
             for core in cores[:2]]
    for proc in procs:
        proc.start()
    speeds = [queue.get()[0] for _ in procs]
    for proc in procs:
        proc.join()
    return float(sum(speeds))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym throughput``."""
    ap.add_argument("--seconds", type=positive_float, default=5.0, help="simulated seconds per row")
    ap.add_argument("--repeats", type=positive_int, default=3, help="best of N, rows interleaved")
    ap.add_argument("--no-processes", action="store_true", help="skip the 2-process row")
    ap.add_argument("--ns", type=positive_int, nargs="+", default=list(BATCH_SIZES),
                    metavar="N", help="robots per batched-env row (PyBullet)")


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym throughput``: print the table, exit status 0."""
    table(args)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.perf.throughput``: the same as ``hexapod-gym throughput``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym throughput",
                      description="simulator and env throughput, one core")


def measure(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    """Run the rows, print the table, return each row's best (wall, CPU) sim s per s."""
    ap = argparse.ArgumentParser(prog="hexapod-gym throughput")
    add_arguments(ap)
    return table(ap.parse_args(argv))


def table(args: argparse.Namespace) -> dict[str, np.ndarray]:
    """The rows for parsed ``args``: print the table, return each row's best (wall, CPU)."""
    with one_core():
        best, vector_note = _measure(args)
    scene_dt = 0.01
    two = None
    one_wall = best["env residual, zero action"][0]
    if not args.no_processes:
        runs = [two_processes(round(args.seconds / scene_dt))
                for _ in range(args.repeats)]
        runs = [r for r in runs if r is not None]
        two = max(runs) if runs else None
    floor = best[FLOOR]
    print(f"machine: {machine_summary()}; one core (rows 1-{len(best)}), best of "
          f"{args.repeats} x {args.seconds:g} simulated s, rows interleaved")
    from hexapod_gym._tables import markdown_table

    rows = [[name, f"{wall:.2f}", f"{wall / scene_dt:.0f}", f"{cpu:.2f}",
             f"{floor[1] / cpu:.2f}x", f"{floor[0] / wall:.2f}x"]
            for name, (wall, cpu) in best.items()]
    if vector_note:
        rows.append([f"batched env, N = {', '.join(map(str, args.ns))}", "-", "-", "-", "-",
                     f"- ({vector_note})"])
    if args.no_processes:
        rows.append(["2 processes, env residual", "-", "-", "-", "-",
                     "- (skipped: --no-processes)"])
    elif two is None:
        rows.append(["2 processes, env residual", "-", "-", "-", "-", "- (fewer than 2 cores)"])
    else:
        rows.append(["2 processes, env residual (2 cores)", f"{two:.2f}",
                     f"{two / scene_dt:.0f}", "-", "-",
                     f"{two / one_wall:.2f}x one process (goal >= 1.85x)"])
    print(markdown_table(["what", "sim s / wall s", "decisions / s", "sim s / CPU s",
                          "cost vs torque-only floor (CPU)", "cost vs floor (wall)"], rows))
    if MJ_ENV in best:
        print(env_speed.engine_ratio_line(best))
        r = best[MJ_ENV] / best["env residual, zero action"]
        print(f"MuJoCo env / PyBullet env: {r[1]:.2f}x CPU, {r[0]:.2f}x wall (goal >= 3x); "
              f"MuJoCo batched N = {MJ_BATCH}: {best[MJ_BATCHED][0]:.1f} sim s / wall s "
              f"(goal >= 40)")
    else:
        print("(MuJoCo rows skipped: the optional mujoco package does not import)")
    return best


def _measure(args: argparse.Namespace) -> tuple[dict[str, np.ndarray], str | None]:
    scene = env_speed._scene()
    cfg, terrain = scene[0], scene[1]
    dt = cfg.control_period_s
    steps = round(args.seconds / dt)
    goals = env_speed.record_goals(scene, steps)
    cls = vector_env_class()
    note = None if cls is not None else "hexapod_gym.envs.vector does not import here: skipped"
    rows: dict[str, list[np.ndarray]] = {k: [] for k in (
        FLOOR, "bare PyBullet, walking replay", "SimBackend, goal replay",
        "env residual, zero action", "env servo + classical policy",
        "env residual, zero action, explicit gear friction (not the default physics)")}
    if cls is not None:
        for n in args.ns:
            rows[f"batched env, N = {n}, zero action"] = []
    mujoco = env_speed.mujoco_available()
    if mujoco:
        rows.update({env_speed.MJ_REPLAY: [], MJ_ENV: []})
        if cls is not None:
            rows[MJ_BATCHED] = []
            rows[MJ_BATCHED_LOOP] = []
    for _ in range(args.repeats):
        vals = [
            torque_p_law(cfg, terrain, goals),
            env_speed.bare_walking_replay(scene, goals),
            env_speed.backend_replay(scene, goals),
            env_speed.env_residual(steps),
            env_speed.env_servo_classical(steps),
            env_residual_explicit_friction(steps),
        ]
        if cls is not None:
            vals += [batched_env(cls, n, max(MIN_BATCH_STEPS, steps // n), dt)
                     for n in args.ns]
        if mujoco:
            vals += [env_speed.backend_replay(scene, goals, "mujoco"),
                     env_speed.env_residual(steps, backend="mujoco")]
            if cls is not None:
                mj_steps = max(MIN_BATCH_STEPS, steps // MJ_BATCH)
                vals += [batched_env(cls, MJ_BATCH, mj_steps, dt, "mujoco"),
                         batched_env(cls, MJ_BATCH, mj_steps, dt, "mujoco", False)]
        for k, v in zip(rows, vals):
            rows[k].append(v)
    return {k: np.max(np.array(v), axis=0) for k, v in rows.items()}, note


if __name__ == "__main__":
    raise SystemExit(main())
