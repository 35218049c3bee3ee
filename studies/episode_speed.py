"""Speed of the vector env's batched episode layer (issue 28): side by side in one run.

    PYTHONPATH=. python studies/episode_speed.py [--robots 16] [--steps 100] [--rounds 3]

Two ``PhantomXVectorEnv(N, backend="mujoco")`` (the default Table E.1 walk, residual mode,
zero actions), one with ``batched_episode=True`` and one with False, stepped in alternating
rounds of ``--steps`` steps in the same process. Reports each one's simulated seconds per
wall second (N robots x 10 ms per step) and the episode layer's cost per robot and control
period: the per-robot ``PhantomXPostureEnv._end_period`` calls (off) against the batched
``end_period`` (on; split into the gather of the backends' readings and the kernels, and the
per-robot results: task attributes, info dicts), and the share of the backends' readings
(sensors, pose, body contacts: the same calls in both). Medians over the rounds; the readings
are timed through wrappers, which add ~1 us per call to both.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np
from _report import add_out, tee


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--task", default="walk_table_e1")
    add_out(ap, "episode_speed")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    from hexapod_gym.backends.mujoco_backend import MujocoBackend
    from hexapod_gym.envs import phantomx_posture
    from hexapod_gym.envs.batched_episodes import BatchedEpisodes as _BatchedEpisodes
    from hexapod_gym.envs.vector import PhantomXVectorEnv
    from hexapod_gym.episode import core as episode_core

    n = args.robots
    timers = {"off_end_period": 0.0, "on_end_period": 0.0, "on_results": 0.0, "reads": 0.0}
    orig_end = phantomx_posture.PhantomXPostureEnv._end_period
    orig_batch, orig_results = _BatchedEpisodes.end_period, _BatchedEpisodes._results

    def timed(key, fn):
        def wrapper(*a, **kw):
            t = time.perf_counter()
            out = fn(*a, **kw)
            timers[key] += time.perf_counter() - t
            return out
        return wrapper

    phantomx_posture.PhantomXPostureEnv._end_period = timed("off_end_period", orig_end)
    _BatchedEpisodes.end_period = timed("on_end_period", orig_batch)
    _BatchedEpisodes._results = timed("on_results", orig_results)
    # the backends' readings (sensors, pose, body contacts), timed in both paths
    orig_reads = (episode_core.read_sensors, MujocoBackend.true_body_state,
                  MujocoBackend.body_contacts)
    episode_core.read_sensors = timed("reads", orig_reads[0])
    MujocoBackend.true_body_state = timed("reads", orig_reads[1])
    MujocoBackend.body_contacts = timed("reads", orig_reads[2])

    envs = {flag: PhantomXVectorEnv(n, backend="mujoco", task=args.task, batched_episode=flag)
            for flag in (True, False)}
    zeros = np.zeros((n, 6))
    rates: dict[bool, list[float]] = {True: [], False: []}
    per_robot: dict[str, list[float]] = {"off": [], "on": [], "on_gather_kernels": [],
                                         "on_results": [], "on_reads": [], "off_reads": []}
    try:
        for env in envs.values():
            env.reset(seed=0)
            for _ in range(20):  # warm up (compile cache, first contacts)
                env.step(zeros)
        for _ in range(args.rounds):
            for flag, env in envs.items():
                for key in timers:
                    timers[key] = 0.0
                t0 = time.perf_counter()
                for _ in range(args.steps):
                    env.step(zeros)
                wall = time.perf_counter() - t0
                rates[flag].append(n * args.steps * env.dt / wall)
                calls = n * args.steps
                if flag:
                    per_robot["on"].append(timers["on_end_period"] / calls * 1e6)
                    per_robot["on_results"].append(timers["on_results"] / calls * 1e6)
                    per_robot["on_gather_kernels"].append(
                        (timers["on_end_period"] - timers["on_results"]) / calls * 1e6)
                    per_robot["on_reads"].append(timers["reads"] / calls * 1e6)
                else:
                    per_robot["off"].append(timers["off_end_period"] / calls * 1e6)
                    per_robot["off_reads"].append(timers["reads"] / calls * 1e6)
    finally:
        for env in envs.values():
            env.close()
        phantomx_posture.PhantomXPostureEnv._end_period = orig_end
        _BatchedEpisodes.end_period, _BatchedEpisodes._results = orig_batch, orig_results
        (episode_core.read_sensors, MujocoBackend.true_body_state,
         MujocoBackend.body_contacts) = orig_reads

    med = statistics.median
    print(f"N = {n} MuJoCo robots, task {args.task}, zero actions, {args.rounds} rounds x "
          f"{args.steps} steps (medians)")
    print(f"  sim s per wall s: batched_episode=True {med(rates[True]):6.2f}   "
          f"False {med(rates[False]):6.2f}   (x{med(rates[True]) / med(rates[False]):.2f})")
    print(f"  episode layer per robot and period: per-robot _end_period "
          f"{med(per_robot['off']):6.1f} us   batched {med(per_robot['on']):6.1f} us "
          f"(gather + kernels {med(per_robot['on_gather_kernels']):.1f}, results + infos "
          f"{med(per_robot['on_results']):.1f})")
    print(f"  of which the backends' readings (sensors, pose, body contacts; the backend's "
          f"to batch): {med(per_robot['off_reads']):.1f} us (per-robot), "
          f"{med(per_robot['on_reads']):.1f} us (batched); the episode layer's own: "
          f"{med(per_robot['off']) - med(per_robot['off_reads']):.1f} us -> "
          f"{med(per_robot['on']) - med(per_robot['on_reads']):.1f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
