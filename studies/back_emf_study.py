"""Issue 28 back-EMF: the Table E.1 walk and a goal replay in MuJoCo at each physics step, with
the AX-12A's speed term explicit (the default) and as implicit joint damping
(``SimConfig.back_emf``); the shuffle's convergence table is ``hexapod-gym converge``'s.

For every physics rate and back-EMF mode:

- the classical controller's Table E.1 walk (``gym.make("PhantomXPosture-v0",
  task="walk_table_e1", backend="mujoco", sim_config=SimConfig(physics_hz=..., back_emf=...))``,
  zero residual action) over ``--seeds`` reset seeds: max |roll| and |pitch| [deg] (median and
  range over the seeds), how many crossed, and the env's sim s per CPU s;
- a goal replay: the goal ticks of one classical walk (recorded once on MuJoCo at 500 Hz with
  the explicit term, seed 0; the scene of :mod:`hexapod_gym.perf.env_speed`) written to a bare
  MujocoBackend at that rate and mode, best of ``--repeats``, in sim s per CPU s of this
  process (and per wall s), plus the replay's final tilt (a replay that tips is slower or
  faster for that reason alone).

    PYTHONPATH=. python studies/back_emf_study.py [--rates 200 300 400 500 1000 2000 4000]
        [--seeds 5] [--repeats 3] [--engine mujoco] [--out docs/reports/converge/walk_mujoco]
    PYTHONPATH=. python studies/back_emf_study.py --limits   # the explicit step's limit
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np

import hexapod_gym  # noqa: F401  (registers the env)
from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.config import BACK_EMF_MODES, SimConfig
from hexapod_gym.backends.engines import engine_versions, make_sim_backend
from hexapod_gym.control.posture_controller import PostureController
from hexapod_gym.episode.core import Episode
from hexapod_gym.perf.env_speed import _scene
from hexapod_gym.perf.timing import clock, since
from hexapod_gym.tools.converge import physics_rate_error, roll_pitch_deg

#: A walk "tips" beyond this max tilt [deg] (studies/sim2sim_tails.py's TIP_DEG).
TIP_DEG = 8.0


#: make_sim_backend's engine name -> the env's backend name.
ENV_BACKEND = {"mujoco": "mujoco", "pybullet": "sim"}


def walk(hz: float, mode: str, seed: int, engine: str = "mujoco") -> dict:
    """One classical Table E.1 walk: its posture metrics and speed."""
    cfg = SimConfig(physics_hz=hz, back_emf=mode)
    env = gym.make("PhantomXPosture-v0", task="walk_table_e1", backend=ENV_BACKEND[engine],
                   sim_config=cfg)
    env.reset(seed=seed)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    steps, done, diverged = 0, False, False
    c0 = time.process_time()
    try:
        while not done:
            _, _, term, trunc, info = env.step(action)
            done, steps = term or trunc, steps + 1
    except RuntimeError:  # MuJoCo diverged
        diverged, info = True, {}
    cpu = time.process_time() - c0
    env.close()
    m = info.get("episode_metrics", {})
    return {"seed": seed, "diverged": diverged, "steps": steps,
            "max_abs_roll_deg": m.get("max_abs_roll_deg", float("nan")),
            "max_abs_pitch_deg": m.get("max_abs_pitch_deg", float("nan")),
            "crossed": bool(m.get("crossed", False)),
            "env_sim_s_per_cpu_s": steps * cfg.control_period_s / max(cpu, 1e-9)}


def record_goals() -> tuple[tuple, np.ndarray]:
    """The env_speed scene and the goal ticks of its classical walk on MuJoCo (500 Hz,
    explicit back-EMF, seed 0)."""
    scene = _scene()
    cfg, terrain, params, cmd = scene
    steps = round(10.0 / cfg.control_period_s)  # 10 s of walking
    b = make_sim_backend("mujoco", cfg, terrain, seed=0)
    episode = Episode(b, PostureController(params, "compensated", b.control_period_s),
                      command=cmd)
    episode.begin()
    goals = np.array([episode.step() for _ in range(steps)])
    b.close()
    return scene, goals


def replay(scene, goals: np.ndarray, engine: str = "mujoco") -> tuple[np.ndarray, bool]:
    """The goals written to a bare MujocoBackend as env_speed.backend_replay does (the same
    reads each control period): ((sim s per wall s, per CPU s), diverged). A replay that
    diverges counts the simulated time up to the divergence."""
    cfg, terrain, _, _ = scene
    b = make_sim_backend(engine, cfg, terrain, seed=0)
    done, diverged = 0, False
    t0 = clock()
    try:
        for goal in goals:
            b.read_present_ticks()
            b.read_imu()
            b.read_foot_forces_n()
            b.write_goal_ticks(goal)
            b.step()
            done += 1
    except RuntimeError:  # MuJoCo diverged
        diverged = True
    wall_cpu = since(t0)
    b.close()
    return done * cfg.control_period_s / np.maximum(wall_cpu, 1e-9), diverged


def replay_tilt(scene, goals: np.ndarray, engine: str = "mujoco") -> float:
    """Max |roll|, |pitch| [deg] of the replay (not timed); NaN if it diverged."""
    cfg, terrain, _, _ = scene
    b = make_sim_backend(engine, cfg, terrain, seed=0)
    worst = 0.0
    try:
        for goal in goals:
            b.write_goal_ticks(goal)
            b.step()
            worst = max(worst, *np.abs(roll_pitch_deg(b.true_base_pose()[1])))
    except RuntimeError:
        worst = float("nan")
    b.close()
    return worst


def explicit_damping_limits() -> dict[str, float]:
    """The largest step [ms] at which an explicit (semi-implicit Euler) step integrates the
    back-EMF damper B = speed_damping on the 18 servo joints stably, h < 2 / lambda_max(M^-1 B),
    at the standing pose in MuJoCo's mass matrix: with the body free (no contacts: the robot
    in the air), and for one leg with the body held (a swing leg beside five stance feet,
    roughly). The compliance spring (~8 N m/rad) binds far later (h < 2 sqrt(I / k) ~ 15 ms)."""
    import mujoco

    from hexapod_gym.backends.mujoco_backend import MujocoBackend

    cfg = SimConfig().noiseless()
    b = MujocoBackend(cfg, seed=0)
    m_full = np.zeros((b.model.nv, b.model.nv))
    mujoco.mj_fullM(b.model, b.data, m_full)
    s, damping = b._dofs, cfg.actuator.speed_damping
    b.close()
    free = np.linalg.eigvalsh(np.linalg.inv(m_full)[np.ix_(s, s)]).max()
    leg = s[:3]
    held = np.linalg.eigvalsh(np.linalg.inv(m_full[np.ix_(leg, leg)])).max()
    return {"speed_damping_nm_s_rad": damping,
            "h_max_ms_body_free": 2e3 / (damping * free),
            "h_max_ms_one_leg_body_held": 2e3 / (damping * held)}


def _finite_or_none(x):
    """NaN (a diverged run's metrics) as JSON null, recursively."""
    if isinstance(x, float) and not np.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_finite_or_none(v) for v in x]
    return x


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rates", type=float, nargs="+",
                    default=[200, 300, 400, 500, 1000, 2000, 4000])
    ap.add_argument("--modes", nargs="+", choices=BACK_EMF_MODES, default=list(BACK_EMF_MODES))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default="results/back_emf/walk_mujoco")
    ap.add_argument("--engine", choices=tuple(ENV_BACKEND), default="mujoco",
                    help="the walks' and replays' engine (the goals are MuJoCo's either way)")
    ap.add_argument("--limits", action="store_true",
                    help="only print the explicit step's stability limits for the damper")
    args = ap.parse_args(argv)
    if args.limits:
        print(json.dumps(explicit_damping_limits(), indent=1))
        return 0
    for hz in args.rates:
        why = physics_rate_error(hz)
        if why:
            ap.error(f"--rates: {why}")
    scene, goals = record_goals()
    rows = []
    for hz in args.rates:
        for mode in args.modes:
            walks = [walk(hz, mode, s, args.engine) for s in range(args.seeds)]
            rcfg = replace(scene[0], physics_hz=hz, back_emf=mode)
            rscene = (rcfg, *scene[1:])
            reps = [replay(rscene, goals, args.engine) for _ in range(args.repeats)]
            best = np.max([r[0] for r in reps], axis=0)  # (wall, CPU)
            roll = np.array([w["max_abs_roll_deg"] for w in walks])
            pitch = np.array([w["max_abs_pitch_deg"] for w in walks])
            row = {"physics_hz": hz, "step_ms": 1e3 / hz, "back_emf": mode, "walks": walks,
                   "crossed": sum(w["crossed"] for w in walks), "n": len(walks),
                   "diverged": sum(w["diverged"] for w in walks),
                   "tipped": int(np.sum(np.fmax(roll, pitch) > TIP_DEG)),
                   "max_roll_median": float(np.median(roll)),
                   "max_roll_range": [float(np.min(roll)), float(np.max(roll))],
                   "max_pitch_median": float(np.median(pitch)),
                   "max_pitch_range": [float(np.min(pitch)), float(np.max(pitch))],
                   "env_sim_s_per_cpu_s": float(np.median([w["env_sim_s_per_cpu_s"]
                                                           for w in walks])),
                   "replay_sim_s_per_wall_s": float(best[0]),
                   "replay_sim_s_per_cpu_s": float(best[1]),
                   "replay_diverged": reps[0][1],
                   "replay_max_tilt_deg": replay_tilt(rscene, goals, args.engine)}
            rows.append(row)
            print(f"{hz:.0f} Hz {mode}: crossed {row['crossed']}/{row['n']}, max roll "
                  f"{row['max_roll_median']:.2f} [{roll.min():.2f}, {roll.max():.2f}], "
                  f"pitch {row['max_pitch_median']:.2f}, replay "
                  f"{row['replay_sim_s_per_cpu_s']:.1f} sim s/CPU s", flush=True)
    ref = next((r for r in rows if r["physics_hz"] == 500 and r["back_emf"] == "explicit"),
               None)
    cells = []
    for r in rows:
        rel = (f"{r['replay_sim_s_per_cpu_s'] / ref['replay_sim_s_per_cpu_s']:.2f}x"
               if ref else "")
        diverged = f" ({r['diverged']} diverged)" if r["diverged"] else ""
        cells.append([
            f"{r['step_ms']:.3g}", f"{r['physics_hz']:.0f}", r["back_emf"],
            f"{r['crossed']}/{r['n']}{diverged}",
            (f"{r['max_roll_median']:.2f} ({r['max_roll_range'][0]:.2f}-"
             f"{r['max_roll_range'][1]:.2f})"),
            (f"{r['max_pitch_median']:.2f} ({r['max_pitch_range'][0]:.2f}-"
             f"{r['max_pitch_range'][1]:.2f})"),
            *(["diverged", "", ""] if r["replay_diverged"] else
              [f"{r['replay_sim_s_per_cpu_s']:.1f}", rel, f"{r['replay_max_tilt_deg']:.1f}"])])
    table = markdown_table(["step [ms]", "physics [Hz]", "back-EMF", "crossed",
                            "max roll [deg] median (range)", "max pitch [deg] median (range)",
                            "replay sim s / CPU s", "vs 2 ms explicit", "replay max tilt [deg]"],
                           cells)
    print(table)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"command": "PYTHONPATH=. python studies/back_emf_study.py " + " ".join(
                sys.argv[1:] if argv is None else argv),
            "engine": args.engine, "engines": engine_versions(),
            "python": platform.python_version(),
            "machine": platform.machine(), "replay_goals_s": len(goals) * 0.01,
            "tip_deg": TIP_DEG}
    out.with_suffix(".json").write_text(json.dumps(_finite_or_none({"meta": meta, "rows": rows}), indent=1,
                                                   allow_nan=False)
                                        + "\n")
    out.with_suffix(".md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
