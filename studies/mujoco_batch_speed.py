"""How fast MujocoRobots runs a control period, and what each per-robot piece it replaced costs
(issue 28), side by side in one process:

    PYTHONPATH=. python studies/mujoco_batch_speed.py [--periods 200] [--repeat 3]

1. Replay: the goals of a zero-action walk on Table E.1 (recorded from PhantomXVectorEnv at
   N = 1) replayed by MujocoRobots at N = 1, 16, 64, written robot by robot
   (``backend.write_goal_ticks``) or in one call (``MujocoRobots.write_goal_ticks``), and the
   same robots as N MujocoBackends stepped one by one: us per robot and control period.
2. PhantomXVectorEnv(16, backend="mujoco"), zero actions: ``batched_physics=True`` (the N
   simulations in one MujocoRobots) vs ``False`` (one backend per robot), ms per step.
3. The replaced pieces at N = 16, timeit side by side (us per period for all 16 robots): the
   IMU (ImuModel.measure per robot vs the imu_sample kernel), the noise draws (per-step
   normal() calls per robot vs one standard_normal each and the scatter kernel), the body
   contacts (the contact loop on the copied simulation vs the contact sensors) and the goal
   writes (validate_ticks and the queue per robot vs one batched write).

Best of ``--repeat`` runs; the machine's other load shows as spread between them.
"""

from __future__ import annotations

import argparse
import time
import timeit

import numpy as np
from _report import add_out, tee

from hexapod_gym.backends.mujoco_backend import MujocoBackend
from hexapod_gym.backends.mujoco_batch import MujocoRobots
from hexapod_gym.core.imu import imu_sample, noise_counts, scatter_noise
from hexapod_gym.envs.vector import PhantomXVectorEnv
from hexapod_gym.robot import geometry
from hexapod_gym.terrain.registry import make_terrain


def record_walk(periods: int) -> tuple[object, np.ndarray]:
    """The SimConfig and the goal ticks (periods, 18) of a zero-action walk on Table E.1."""
    env = PhantomXVectorEnv(1, backend="mujoco", terrain="table_e1")
    robot = env.mujoco_robots.robots[0]
    goals: list[np.ndarray] = []
    write = robot.write_goal_ticks

    def recording(g):
        goals.append(np.array(g, dtype=np.int64))
        write(g)

    robot.write_goal_ticks = recording
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    while len(goals) < periods:
        env.step(zero)
    cfg = env.envs[0].sim_config
    env.close()
    return cfg, np.stack(goals[:periods])


def best(fn, repeat: int) -> float:
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def replay_rows(cfg, goals: np.ndarray, repeat: int) -> None:
    terrain = make_terrain("table_e1")
    periods = len(goals)
    print(f"## replay of a {periods}-period Table E.1 walk, us per robot and period")
    print("| N | MujocoRobots, per-robot writes | MujocoRobots, batched write | "
          "N MujocoBackends |")
    print("|---|---|---|---|")
    for n in (1, 16, 64):
        reps = 1 if n == 64 else repeat
        cols = []
        for batched_write in (False, True):
            def run(batched_write=batched_write, n=n):
                with MujocoRobots(n, cfg, terrain, seed=0) as robots:
                    idx = np.arange(n)
                    t = time.perf_counter()
                    for g in goals:
                        if batched_write:
                            robots.write_goal_ticks(idx, np.broadcast_to(g, (n, 18)))
                        else:
                            for b in robots.robots:
                                b.write_goal_ticks(g)
                        robots.step()
                    return time.perf_counter() - t
            cols.append(min(run() for _ in range(reps)))

        def singles(n=n):
            backends = [MujocoBackend(cfg, terrain, seed=i) for i in range(n)]
            t = time.perf_counter()
            for g in goals:
                for b in backends:
                    b.write_goal_ticks(g)
                    b.step()
            dt = time.perf_counter() - t
            for b in backends:
                b.close()
            return dt
        cols.append(min(singles() for _ in range(reps)))
        print(f"| {n} | " + " | ".join(f"{1e6 * c / (n * periods):.0f}" for c in cols) + " |")


def env_rows(periods: int, repeat: int) -> None:
    print(f"\n## PhantomXVectorEnv(16, backend='mujoco'), zero actions, {periods} steps, "
          "ms per step")
    print("| batched_physics | ms per step | sim s per CPU s (16 robots) |")
    print("|---|---|---|")
    for batched in (True, False):
        env = PhantomXVectorEnv(16, backend="mujoco", batched_physics=batched)
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape)
        for _ in range(10):
            env.step(zero)

        def run(env=env, zero=zero):
            for _ in range(periods):
                env.step(zero)
        dt = best(run, repeat) / periods
        period = env.envs[0].sim_config.control_period_s
        env.close()
        print(f"| {batched} | {1e3 * dt:.2f} | {16 * period / dt:.1f} |")


def piece_rows(cfg, goals: np.ndarray, repeat: int) -> None:
    n = 16
    number = 200
    robots = MujocoRobots(n, cfg, make_terrain("table_e1"), seed=0)
    idx = np.arange(n)
    for g in goals[:50]:
        robots.write_goal_ticks(idx, np.broadcast_to(g, (n, 18)))
        robots.step()
    st, b = robots.rows, robots._batches[0]
    rows, sims = b.rows, np.arange(n, dtype=np.int64)
    first = robots.robots[0]
    s = robots._substeps

    def us(stmt) -> float:
        return 1e6 * min(timeit.repeat(stmt, number=number, repeat=repeat)) / number

    def imu_old():
        for r in robots.robots:
            r._sample_imu()

    def imu_new():
        imu_sample(rows, sims, s - 1, b.qpos, b.qvel, first._free_q, first._free_v,
                   st.step_count, st.imu_every, st.dt, st.orient_std, st.rate_std,
                   st.orient_bias, st.rate_bias, st.orient_noise, st.rate_noise, st.imu_quat,
                   st.imu_rate, st.imu_stamp, st.imu_count)

    def noise_old():
        for r in robots.robots:
            for _ in range(s):
                r._rng.normal(0.0, r._noise_std, (geometry.N_LEGS, 3))
            r._imu_model._rng.normal(0.0, 1.0, 3)
            r._imu_model._rng.normal(0.0, 1.0, 3)

    def noise_new():
        noise_counts(rows, st.step_count, s, st.imu_every, st.daq_std, st.orient_std,
                     st.rate_std, st.normal_count)
        for r in rows[st.normal_count[rows] > 0].tolist():
            robots.robots[r]._rng.standard_normal(out=st.normals[r, :st.normal_count[r]])
        scatter_noise(rows, st.step_count, s, st.imu_every, st.daq_std, st.orient_std,
                      st.rate_std, st.normals, st.noise, st.orient_noise, st.rate_noise)

    def contacts_old():
        for r in robots.robots:
            r._data_stale = True  # as after every batched step: the loop reads a copy
            r._body_contacts_loop()

    def contacts_new():
        for r in robots.robots:
            r.body_contacts()

    g = goals[0]
    many = np.broadcast_to(g, (n, 18))

    def goals_old():
        for r in robots.robots:
            r.write_goal_ticks(g)
        st.pending_len[:] = 0

    def goals_new():
        robots.write_goal_ticks(idx, many)
        st.pending_len[:] = 0

    print(f"\n## the replaced pieces at N = {n}, us per control period (all {n} robots)")
    print("| piece | per robot in Python (before) | arrays (now) |")
    print("|---|---|---|")
    for name, old, new in (("IMU sample", imu_old, imu_new),
                           ("noise draws (DAQ 5 x (6,3) + IMU 2 x 3)", noise_old, noise_new),
                           ("body contacts", contacts_old, contacts_new),
                           ("goal writes", goals_old, goals_new)):
        print(f"| {name} | {us(old):.1f} | {us(new):.1f} |")
    robots.close()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--repeat", type=int, default=3)
    add_out(ap, "mujoco_batch_speed")
    args = ap.parse_args()
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    cfg, goals = record_walk(args.periods)
    replay_rows(cfg, goals, args.repeat)
    env_rows(args.periods // 2, args.repeat)
    piece_rows(cfg, goals, args.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
