"""Speed of the batched vector env against the single env: per-robot simulated seconds per
wall second and per CPU second on one core, the classical controller in the loop.

Rows (interleaved in each repeat, so background load hits them alike; best of ``--repeats``):

* ``single env`` - ``gym.make("PhantomXPosture-v0")``, zero action (the classical controller);
* ``vector N, scalar controllers`` - :class:`~hexapod_gym.envs.vector.PhantomXVectorEnv` of N
  robots, each with its own PostureController;
* ``vector N, batched controller`` - the same with one
  :class:`~hexapod_gym.control.posture_controller.BatchPostureController` for all N robots.

Every row runs the same scene (``--task``, default the env's walk across Table E.1; seed 0,
robot i seed i) for ``--seconds`` simulated seconds per robot after a short warm-up, pinned to
one core; the ratio column is the per-robot CPU speed over the single env's. ``--one-world``
adds the physics-only comparison of N robots in one PyBullet world against one world per
robot (:func:`hexapod_gym.perf.bare_pybullet.robots_per_world`); ``--controller-only`` the
controller alone (N PostureControllers vs one BatchPostureController on a recorded walk's
readings, :func:`controller_cost`). ``--layouts N`` times the
training layouts of N robots on all cores (not pinned): SB3's SubprocVecEnv of N single envs
against :func:`hexapod_gym.rl.vec_env.make_robot_vec_env` with 1, 2, 4, ... robots per process
(total simulated robot-seconds per wall second; needs the ``rl`` extra).

    python -m hexapod_gym.perf.vector_speed [--ns 1 4 16] [--seconds 2] [--repeats 3]
                                            [--action zero|random] [--controller-only]
                                            [--one-world] [--layouts N]
    hexapod-gym vector-speed [...]
"""

from __future__ import annotations

import argparse
import os
from typing import Any

import gymnasium as gym
import numpy as np

from hexapod_gym._command import positive_float, positive_int, standalone
from hexapod_gym.envs.vector import PhantomXVectorEnv
from hexapod_gym.perf.timing import clock, machine_summary, one_core, since

#: Registered by hexapod_gym/__init__.py, which runs with the first hexapod_gym import.
ENV_ID = "PhantomXPosture-v0"
#: Control periods stepped before the timing starts (first-step allocations, caches).
WARMUP_STEPS = 10


class _Row:
    """One measured configuration: a stepping function over (num robots, steps)."""

    def __init__(self, name: str, robots: int, env, action: str, seed: int = 0) -> None:
        self.name, self.robots, self.env = name, robots, env
        self.rng = np.random.default_rng(seed)
        self.action = action
        self.vector = isinstance(env, PhantomXVectorEnv)
        env.reset(seed=seed)
        self.best = np.zeros(2)

    def _actions(self) -> np.ndarray:
        shape = (self.robots, 6) if self.vector else (6,)
        if self.action == "zero":
            return np.zeros(shape, np.float32)
        return self.rng.uniform(-1, 1, shape).astype(np.float32)

    def run(self, steps: int) -> np.ndarray:
        """Step ``steps`` control periods; returns per-robot (sim s / wall s, sim s / CPU s)."""
        env = self.env
        acts = [self._actions() for _ in range(steps)]
        t0 = clock()
        for a in acts:
            out = env.step(a)
            if not self.vector and (out[2] or out[3]):
                env.reset()
        dt = since(t0)
        return steps * 0.01 * self.robots / dt

    def close(self) -> None:
        self.env.close()


def measure(ns: list[int], seconds: float, repeats: int, action: str = "zero",
            task: str | None = None, controllers: tuple[str, ...] = ("scalar", "batch"),
            ) -> list[dict]:
    """Best-of-``repeats`` per-robot speeds of the single env and the vector env rows."""
    kwargs = {} if task is None else {"task": task}
    steps = max(1, round(seconds / 0.01))
    rows = [_Row("single env", 1, gym.make(ENV_ID, **kwargs), action)]
    for n in ns:
        for ctl in controllers:
            rows.append(_Row(f"vector {n}, {ctl} controller{'s' if ctl == 'scalar' else ''}",
                             n, PhantomXVectorEnv(n, controller=ctl, **kwargs), action))
    try:
        with one_core():
            for row in rows:
                row.run(WARMUP_STEPS)
            for _ in range(repeats):
                for row in rows:
                    row.best = np.maximum(row.best, row.run(steps))
    finally:
        for row in rows:
            row.close()
    base = rows[0].best
    return [{"row": r.name, "robots": r.robots, "sim_s_per_wall_s": float(r.best[0]),
             "sim_s_per_cpu_s": float(r.best[1]), "ratio_cpu": float(r.best[1] / base[1]),
             "ratio_wall": float(r.best[0] / base[0])} for r in rows]


def controller_cost(ns: list[int], steps: int = 200, repeats: int = 3) -> list[dict]:
    """CPU microseconds per robot and control period of the controller alone: N single
    PostureControllers against one BatchPostureController of N, on the sensor readings of a
    recorded classical walk (the default env's scene; every robot gets the same readings,
    with a small per-robot foot z residual), best of ``repeats``."""
    import time

    from hexapod_gym.control.posture_controller import BatchPostureController, PostureController

    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    readings = []
    for _ in range(steps):
        readings.append(env.last_sensor_reading)
        env.step(np.zeros(6, np.float32))
    params, mode, period, cmd = (env.controller_params, env.controller_mode,
                                 env.control_period_s, env.command)
    env.close()
    out = []
    for n in ns:
        res = [np.full(6, 1e-3 * i) for i in range(n)]
        best = {"scalar": np.inf, "batch": np.inf}
        for _ in range(repeats):
            scalars = [PostureController(params, mode, period) for _ in range(n)]
            t = time.process_time()
            for ticks, imu, forces in readings:
                for i, c in enumerate(scalars):
                    c.step(ticks, imu, forces, cmd, delta_z_residual_m=res[i])
            best["scalar"] = min(best["scalar"], time.process_time() - t)
            batch = BatchPostureController(params, mode, period, n)
            t = time.process_time()
            for ticks, imu, forces in readings:
                batch.step(np.broadcast_to(ticks, (n, 18)), [imu] * n,
                           np.broadcast_to(forces, (n, 6, 3)), [cmd] * n,
                           delta_z_residual_m=res)
            best["batch"] = min(best["batch"], time.process_time() - t)
        us = {k: 1e6 * v / (steps * n) for k, v in best.items()}
        out.append({"robots": n, "scalar_us": us["scalar"], "batch_us": us["batch"],
                    "speedup": us["scalar"] / us["batch"]})
    return out


def layouts(n: int, seconds: float, task: str | None = None) -> list[dict]:
    """Total robot-sim-seconds per wall second of n robots as SB3 VecEnvs on every core:
    SubprocVecEnv of n single envs, then n robots with k = 1, 2, 4, ... per process (zero
    actions, ``seconds`` simulated per robot after a warm-up; processes start outside the
    timing)."""
    import time

    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    import hexapod_gym.envs  # noqa: F401 - registers the env for the workers
    from hexapod_gym.rl.vec_env import make_robot_vec_env, split_robots

    kwargs = {} if task is None else {"task": task}
    steps = max(1, round(seconds / 0.01))
    configs: list[tuple[str, Any]] = [(
        f"SubprocVecEnv, {n} single envs",
        lambda: make_vec_env(ENV_ID, n_envs=n, seed=0, env_kwargs=kwargs,
                             vec_env_cls=SubprocVecEnv,
                             vec_env_kwargs={"start_method": "forkserver"}))]
    k = 1
    while k <= n:
        configs.append((f"{len(split_robots(n, k))} processes x {k} robots (batched)",
                        lambda k=k: make_robot_vec_env(n, 0, kwargs, robots_per_process=k)))
        k *= 2
    out = []
    for name, make in configs:
        venv = make()
        try:
            venv.reset()
            zeros = np.zeros((n, 6), np.float32)
            for _ in range(WARMUP_STEPS):
                venv.step(zeros)
            t0 = time.perf_counter()
            for _ in range(steps):
                venv.step(zeros)
            wall = time.perf_counter() - t0
        finally:
            venv.close()
        out.append({"layout": name, "robot_sim_s_per_wall_s": steps * 0.01 * n / wall})
    return out


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym vector-speed``."""
    ap.add_argument("--ns", type=positive_int, nargs="+", default=[1, 4, 16],
                    help="robots per vector env")
    ap.add_argument("--seconds", type=positive_float, default=2.0,
                    help="simulated seconds per robot per repeat")
    ap.add_argument("--repeats", type=positive_int, default=3, help="best of N (default 3)")
    ap.add_argument("--action", choices=["zero", "random"], default="zero",
                    help="zero: the classical controller; random: residuals every step")
    ap.add_argument("--task", default=None, help="env task (default the env's)")
    ap.add_argument("--layouts", type=positive_int, default=None, metavar="N",
                    help="also: N robots as SB3 VecEnvs on every core, by processes x robots")
    ap.add_argument("--controller-only", action="store_true",
                    help="also: the controller alone, scalar vs batched, us per robot-period")
    ap.add_argument("--one-world", action="store_true",
                    help="also: N robots in one PyBullet world vs one world each (physics)")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.perf.vector_speed``: the same as ``hexapod-gym vector-speed``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym vector-speed",
                      description=__doc__.splitlines()[0])


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym vector-speed``: print the tables, exit status 0."""
    print(f"# {machine_summary()}; pinned to one core; best of {args.repeats} x "
          f"{args.seconds} s per robot; action {args.action}")
    print(f"{'row':<34} {'sim s/wall s':>13} {'sim s/CPU s':>12} {'x single (CPU)':>15}")
    for r in measure(args.ns, args.seconds, args.repeats, args.action, args.task):
        print(f"{r['row']:<34} {r['sim_s_per_wall_s']:>13.2f} {r['sim_s_per_cpu_s']:>12.2f} "
              f"{r['ratio_cpu']:>15.3f}")
    if args.controller_only:
        print("\n# controller alone (CPU us per robot and control period, recorded walk)")
        print(f"{'robots':>6} {'N PostureControllers':>21} {'BatchPostureController':>23} "
              f"{'speed-up':>9}")
        with one_core():
            for r in controller_cost(args.ns, repeats=args.repeats):
                print(f"{r['robots']:>6} {r['scalar_us']:>21.1f} {r['batch_us']:>23.1f} "
                      f"{r['speedup']:>9.2f}")
    if args.one_world:
        from hexapod_gym.perf.bare_pybullet import robots_per_world

        print("\n# physics only (flat, standing, position motors): per-robot sim s per CPU s")
        print(f"{'robots':>6} {'one world each':>15} {'all in one world':>17} {'robot 0 same':>13}")
        with one_core():
            for n in args.ns:
                r = robots_per_world(n, args.seconds)
                print(f"{n:>6} {r['worlds'][1]:>15.2f} {r['one_world'][1]:>17.2f} "
                      f"{r['identical']!s:>13}")
    if args.layouts is not None:
        print(f"\n# {args.layouts} robots on all cores ({os.cpu_count()}): robot-sim-s per wall s")
        for r in layouts(args.layouts, args.seconds, args.task):
            print(f"{r['layout']:<40} {r['robot_sim_s_per_wall_s']:>8.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
