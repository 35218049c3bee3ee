"""``hexapod-gym evaluate``: trained residual policies against the classical controller.

    hexapod-gym evaluate --policies ppo_residual [runs/ppo_seed0 ...] [--random-fields 10]
                         [--out results/evaluation] [--workers 2]

For each policy (uncompensated, classical and every trained model) and each terrain - Table E.1
forward and backward from three start positions, and held-out random block fields (seeds
``EVAL_TERRAIN_SEEDS``, never trained on) - the SPEC §5 metrics with mean and spread over runs
(the benchmark's runner and report), each model's learning curve, and the research question's
goal check: RMS roll and RMS pitch at least 20 % lower than the classical controller, no more
falls, distance walked at least 95 % of the classical controller's.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym.benchmark.policies import PolicySpec, resolve
from hexapod_gym.benchmark.report import grouped, write_report
from hexapod_gym.benchmark.runner import Job, default_workers, run_jobs
from hexapod_gym.benchmark.suites import Variant, expand
from hexapod_gym.envs.randomization import EVAL_TERRAIN_SEEDS
from hexapod_gym.rl.training import learning_curve

#: The goal of the research question (issue 5).
GOAL_RMS_REDUCTION = 0.20
GOAL_DISTANCE_FRACTION = 0.95


def variants(n_random_fields: int) -> list[Variant]:
    """Table E.1 forward and backward from three starts, and held-out random fields."""
    out = [v for v in expand("full", ["walk_table_e1"])]
    base = next(v for v in expand("full", ["walk_random_blocks"]))
    for seed in list(EVAL_TERRAIN_SEEDS)[:n_random_fields]:
        out.append(dataclasses.replace(base, label=f"terrain{seed}_fwd_dx0_dy0",
                                       env_kwargs={**base.env_kwargs, "terrain_seed": seed}))
    return out


def goal_check(results: list[dict[str, Any]], trained: list[PolicySpec]) -> str:
    """Markdown table: each trained policy vs classical on each terrain group."""
    lines = [("| terrain | policy | RMS roll vs classical | RMS pitch vs classical | falls "
             "(policy / classical) | distance vs classical | goal met |"),
             "|---|---|---|---|---|---|---|"]
    for scenario, by in grouped(results).items():
        base = by.get("classical", [])
        if not base:
            continue
        b_roll = np.mean([r["rms_roll_deg"] for r in base])
        b_pitch = np.mean([r["rms_pitch_deg"] for r in base])
        b_dist = np.mean([r["walked_m"] for r in base])
        b_falls = sum(r["fell"] for r in base)
        for spec in trained:
            rows = by.get(spec.label, [])
            if not rows:
                continue
            roll = np.mean([r["rms_roll_deg"] for r in rows]) / b_roll - 1
            pitch = np.mean([r["rms_pitch_deg"] for r in rows]) / b_pitch - 1
            dist = np.mean([r["walked_m"] for r in rows]) / b_dist
            falls = sum(r["fell"] for r in rows)
            ok = (roll <= -GOAL_RMS_REDUCTION and pitch <= -GOAL_RMS_REDUCTION
                  and falls <= b_falls and dist >= GOAL_DISTANCE_FRACTION)
            lines.append(f"| {scenario} | {spec.label} | {100 * roll:+.1f} % | "
                         f"{100 * pitch:+.1f} % | {falls:.0f} / {b_falls:.0f} | "
                         f"{100 * dist:.1f} % | {'yes' if ok else 'no'} |")
    return "\n".join(lines)


def plot_learning_curves(trained: list[PolicySpec], out: Path) -> list[Path]:
    """Mean evaluation return vs timesteps (EvalCallback's log) of each trained model."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    for spec in trained:
        assert spec.path is not None
        try:
            steps, mean, std = learning_curve(spec.path)
        except FileNotFoundError:
            continue
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(steps, mean, marker="o")
        ax.fill_between(steps, mean - std, mean + std, alpha=0.25)
        ax.set_xlabel("policy steps")
        ax.set_ylabel("mean evaluation return (held-out fields)")
        ax.set_title(f"learning curve: {spec.label}")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f"learning_curve_{spec.label}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hexapod-gym evaluate", description=__doc__.splitlines()[0])
    ap.add_argument("--policies", nargs="+", required=True, help="trained models to evaluate")
    ap.add_argument("--random-fields", type=int, default=10, help="held-out random fields")
    ap.add_argument("--out", type=Path, default=Path("results") / "evaluation")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    trained = [resolve(p) for p in args.policies]
    if any(s.kind != "trained" for s in trained):
        raise SystemExit("error: --policies takes trained models; the baselines are always run")
    specs = [resolve("uncompensated"), resolve("classical"), *trained]
    vs = variants(args.random_fields)
    jobs = [Job(s, v) for v in vs for s in specs]
    workers = args.workers or default_workers()
    print(f"evaluate: {len(vs)} terrains/starts x {len(specs)} policies = {len(jobs)} runs",
          flush=True)
    t0 = time.perf_counter()
    results = run_jobs(jobs, workers=workers, progress=not args.no_progress)
    wall = time.perf_counter() - t0
    args.out.mkdir(parents=True, exist_ok=True)
    curves = plot_learning_curves(trained, args.out)
    goals = goal_check(results, trained)
    header = "\n".join([
        "# Evaluation: residual policies vs the classical controller", "",
        (f"{len(jobs)} runs in {wall:.0f} s wall on {workers} worker(s). Terrains: Table E.1 "
        "forward and backward from 3 starts; held-out random fields "
        f"(seeds {min(EVAL_TERRAIN_SEEDS)}..., never trained on)."), "",
        "## Goal check (RMS roll and pitch >= 20 % lower, no more falls, >= 95 % distance)", "",
        goals, "", "## Learning curves", "",
        *[f"![{p.stem}]({p.name})" for p in curves],
    ])
    report = write_report(results, args.out, header)
    print(goals)
    print(f"report: {report} ({wall:.0f} s wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
