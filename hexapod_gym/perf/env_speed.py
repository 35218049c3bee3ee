"""Speed of ``PhantomXPosture-v0``: simulated seconds per wall second on one core, layer by layer.

All rows but the first run the default env's scene - the Table E.1 block field, the walking
parameter set, walking forward at 0.082 m/s from x = -0.7 m - for the same simulated time at
the same physics rate (500 Hz) and control period (10 ms):

* ``bare PyBullet, standing (flat)`` - the foundation row of :mod:`hexapod_gym.perf.sim_speed`
  (flat floor, standing still; :func:`hexapod_gym.perf.bare_pybullet.standing_flat`);
* ``bare PyBullet, walking replay`` - ``stepSimulation`` only, the joints driven by PyBullet's
  built-in position motors through the joint angles of a recorded classical run: the physics of
  the same model doing the same motion on the same terrain, with no actuator model, sensors or
  controller (the floor of what the env can cost; :func:`~hexapod_gym.perf.bare_pybullet.walking_replay`);
* ``SimBackend, goal replay`` - the servo interface (AX-12A torque law, foot-force contacts and
  DAQ filter, IMU, present positions) replaying the recorded goal ticks;
* ``SimBackend + PostureController`` - the classical controller run directly on the backend;
* ``env residual, zero action`` - ``gym.make("PhantomXPosture-v0")`` with its wrappers, the
  controller inside, observation, reward, metrics and info every step;
* ``env servo + classical policy`` - servo mode driven by ``env.classical_policy()``;
* ``MujocoBackend, goal replay`` and ``env residual, zero action, MuJoCo`` - the same two rows on
  the MuJoCo engine (``backend="mujoco"``), where the optional package imports, with their ratio
  to the PyBullet rows of the same run.

Best of ``--repeats`` (the rows are interleaved in each repeat, so background load hits them
alike), in wall time and in this process's CPU time (less sensitive to other jobs on a shared
machine; the costs are compared in CPU time). ``--profile`` adds the env row's breakdown into
exclusive timed sections (CPU time) per control tick (physics, the backend's Python per physics
step, controller, observation, env layer; :mod:`hexapod_gym.perf.profile`) against the bare
walking replay of the same run, and the MuJoCo env row's where it imports; ``--cprofile`` prints a cProfile of the env row.

    python -m hexapod_gym.perf.env_speed [--seconds 10] [--repeats 5] [--profile] [--cprofile]
    hexapod-gym env-speed [...]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats

import gymnasium as gym
import numpy as np

from hexapod_gym._command import positive_float, positive_int, standalone
from hexapod_gym.backends.engines import make_sim_backend
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control.posture_controller import PostureController
from hexapod_gym.episode.core import Episode
from hexapod_gym.perf.bare_pybullet import standing_flat, walking_replay
from hexapod_gym.perf.profile import format_breakdown, section_breakdown, vector_breakdown
from hexapod_gym.perf.timing import clock, machine_summary, one_core, since

#: Registered by hexapod_gym/__init__.py, which runs with the first hexapod_gym import.
ENV_ID = "PhantomXPosture-v0"


#: The MuJoCo rows (same scene, same goals).
MJ_REPLAY = "MujocoBackend, goal replay"
MJ_ENV = "env residual, zero action, MuJoCo"
#: Robots of the batched env whose sections --profile prints (the throughput goal's N).
VECTOR_PROFILE_N = 16


def engine_ratio_line(best: dict[str, np.ndarray]) -> str:
    """MuJoCo over PyBullet, same run: backend replay and env (CPU and wall)."""
    parts = []
    for mj, pb in ((MJ_REPLAY, "SimBackend, goal replay"), (MJ_ENV, "env residual, zero action")):
        if mj in best and pb in best:
            r = best[mj] / best[pb]
            parts.append(f"{mj} / {pb}: {r[1]:.2f}x CPU, {r[0]:.2f}x wall")
    return "MuJoCo vs PyBullet (same run): " + "; ".join(parts)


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
        episode = Episode(b, PostureController(params, "compensated", b.control_period_s),
                          command=cmd)
        episode.begin()
        goals = [episode.step() for _ in range(steps)]
    return np.array(goals)


def bare_walking_replay(scene, goals: np.ndarray) -> np.ndarray:
    """stepSimulation only, PyBullet position motors following the recorded joint angles.

    Each row returns (simulated s per wall s, simulated s per CPU s of this process)."""
    cfg, terrain, _, _ = scene
    return walking_replay(cfg, terrain, goals)


def mujoco_available() -> bool:
    """Whether the optional MuJoCo engine imports here (its rows are skipped otherwise)."""
    try:
        import hexapod_gym.backends.mujoco_backend  # noqa: F401
    except ImportError:
        return False
    return True


def backend_replay(scene, goals: np.ndarray, engine: str = "pybullet") -> np.ndarray:
    cfg, terrain, _, _ = scene
    b = make_sim_backend(engine, cfg, terrain, seed=0)
    t0 = clock()
    for goal in goals:
        b.read_present_ticks()
        b.read_imu()
        b.read_foot_forces_n()
        b.write_goal_ticks(goal)
        b.step()
    wall = since(t0)
    b.close()
    return len(goals) * cfg.control_period_s / wall


def backend_controller(scene, steps: int) -> np.ndarray:
    cfg, terrain, params, cmd = scene
    b = SimBackend(cfg, terrain=terrain, seed=0)
    episode = Episode(b, PostureController(params, "compensated", b.control_period_s),
                      command=cmd)
    t0 = clock()
    episode.begin()
    for _ in range(steps):
        episode.step()
    wall = since(t0)
    b.close()
    return steps * cfg.control_period_s / wall


def env_residual(steps: int, profile: bool = False, backend: str = "sim") -> np.ndarray:
    env = gym.make(ENV_ID, backend=backend)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    prof = cProfile.Profile() if profile else None
    t0 = clock()
    if prof:
        prof.enable()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action)
        if term or trunc:
            raise RuntimeError("episode ended inside the benchmark: use fewer --seconds")
    if prof:
        prof.disable()
    wall = since(t0)
    dt = env.unwrapped.control_period_s
    env.close()
    if prof:
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    return steps * dt / wall


def env_servo_classical(steps: int) -> np.ndarray:
    env = gym.make(ENV_ID, control_mode="servo")
    obs, _ = env.reset(seed=0)
    policy = env.unwrapped.classical_policy()
    t0 = clock()
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(policy(obs))
        if term or trunc:
            raise RuntimeError("episode ended inside the benchmark: use fewer --seconds")
    wall = since(t0)
    dt = env.unwrapped.control_period_s
    env.close()
    return steps * dt / wall


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym env-speed``."""
    ap.add_argument("--seconds", type=positive_float, default=10.0,
                    help="simulated seconds per row (the default run crosses at ~13 s)")
    ap.add_argument("--repeats", type=positive_int, default=5, help="best of N")
    ap.add_argument("--profile", action="store_true",
                    help="break the env row into perf_counter sections per control tick")
    ap.add_argument("--cprofile", action="store_true", help="cProfile the env row once")


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym env-speed``: print the table (pinned to one core), exit status 0."""
    with one_core():
        _measure(args)
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.perf.env_speed``: the same as ``hexapod-gym env-speed``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym env-speed",
                      description="PhantomXPosture-v0 speed, layer by layer")


def measure(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    """Run the benchmark, print the table and return the best (wall, CPU) speed of each row."""
    ap = argparse.ArgumentParser(prog="hexapod-gym env-speed")
    add_arguments(ap)
    args = ap.parse_args(argv)
    with one_core():
        return _measure(args)


def _measure(args: argparse.Namespace) -> dict[str, np.ndarray]:
    scene = _scene()
    dt = scene[0].control_period_s
    steps = round(args.seconds / dt)
    goals = record_goals(scene, steps)
    rows: dict[str, list[np.ndarray]] = {k: [] for k in (
        "bare PyBullet, standing (flat)", "bare PyBullet, walking replay",
        "SimBackend, goal replay", "SimBackend + PostureController",
        "env residual, zero action", "env servo + classical policy")}
    mujoco = mujoco_available()
    if mujoco:
        rows.update({MJ_REPLAY: [], MJ_ENV: []})
    for _ in range(args.repeats):
        vals = [
            standing_flat(args.seconds, scene[0].physics_hz),
            bare_walking_replay(scene, goals),
            backend_replay(scene, goals),
            backend_controller(scene, steps),
            env_residual(steps),
            env_servo_classical(steps),
        ]
        if mujoco:
            vals += [backend_replay(scene, goals, "mujoco"), env_residual(steps, backend="mujoco")]
        for k, v in zip(rows, vals):
            rows[k].append(v)
    best = {k: np.max(np.array(v), axis=0) for k, v in rows.items()}
    bare = best["bare PyBullet, walking replay"]
    print(f"machine: {machine_summary()} (pinned to one core), physics "
          f"{scene[0].physics_hz:g} Hz, control {1 / dt:g} Hz, "
          f"best of {args.repeats} x {args.seconds:g} simulated s")
    from hexapod_gym._tables import markdown_table

    print(markdown_table(
        ["what", "sim s / wall s", "sim s / CPU s", "us (CPU) per control step",
         "cost vs bare walking replay (CPU)"],
        [[name, f"{wall:.2f}", f"{cpu:.2f}", f"{1e6 * dt / cpu:.0f}", f"{bare[1] / cpu:.2f}x"]
         for name, (wall, cpu) in best.items()]))
    if mujoco:
        print(engine_ratio_line(best))
    else:
        print("(MuJoCo rows skipped: the optional mujoco package does not import)")
    if args.profile:
        # best of the repeats of each section (the wrapped run is repeated like the rows)
        runs = [section_breakdown(steps) for _ in range(args.repeats)]
        breakdown = {k: min(r[k] for r in runs) for k in runs[0]}
        print()
        print(f"env residual, zero action, in sections (CPU time, best of {args.repeats}):")
        print(format_breakdown(breakdown, steps, 1e6 * dt / bare[1]))
        if mujoco:
            runs = [section_breakdown(steps, backend="mujoco") for _ in range(args.repeats)]
            breakdown = {k: min(r[k] for r in runs) for k in runs[0]}
            print()
            print(f"{MJ_ENV}, in sections (CPU time, best of {args.repeats}):")
            print(format_breakdown(breakdown, steps, 1e6 * dt / bare[1]))
            n = VECTOR_PROFILE_N
            v_steps = max(20, steps // n)
            runs = [vector_breakdown(n, v_steps) for _ in range(args.repeats)]
            breakdown = {k: min(r[k] for r in runs) for k in runs[0]}
            print()
            print(f"MuJoCo batched env, N = {n}, zero action, in sections per robot and "
                  f"control period (CPU time, best of {args.repeats}):")
            print(format_breakdown(breakdown, n * v_steps, 1e6 * dt / bare[1]))
    if args.cprofile:
        env_residual(steps, profile=True)
    return best


if __name__ == "__main__":
    raise SystemExit(main())
