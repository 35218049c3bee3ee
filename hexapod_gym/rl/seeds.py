"""Training seeds: one training run per seed, in this process one after another or as Ray tasks,
and one summary of them all (``hexapod-gym train --seeds 0-9 [--ray-address ADDR]``).

Every run is :func:`hexapod_gym.rl.training.train` of the same configuration with its own seed
into ``<out>/seed<k>`` (model, VecNormalize, provenance, evaluations as a single run writes
them). On a Ray cluster each run is one task reserving :func:`cpus_per_run` CPUs (its vector
env's worker processes); what it returns - folder, steps, wall time, final and best evaluation
reward, the machine it ran on - comes back to the driver, which writes the summary
(``<out>/seeds.md`` and ``seeds.json``). The run folders are written where the task ran: give
``--out`` on a file system every node shares to find them all under it.
"""

from __future__ import annotations

import json
import logging
import math
import platform
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hexapod_gym._tables import markdown_table
from hexapod_gym.rl.hyperparams import ExperimentConfig

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SeedRun:
    """One training run of a seed group."""

    config: ExperimentConfig
    out: Path
    seed: int
    total_timesteps: int | None = None
    #: progress: "bar" (tqdm, on a terminal), "lines" (a line every 10 %) or "none"
    progress: str = "lines"
    #: the command line that started the group (recorded in each run's provenance.json)
    command: str = ""
    #: a checkpoint to continue from (a single run; a seed group starts from scratch)
    resume_from: Path | None = None


def cpus_per_run(config: ExperimentConfig) -> int:
    """The CPUs one run keeps busy: its vector env's worker processes, ceil(n_envs /
    robots_per_process) for the batched PhantomX env and n_envs for any other env (one process
    per env), at least 1 (the learner shares a core with them)."""
    from hexapod_gym.rl.training import _has_robot_vector_env

    n = max(1, int(config.n_envs))
    if n > 1 and _has_robot_vector_env(config.env_id):
        return max(1, math.ceil(n / max(1, int(config.robots_per_process))))
    return n


def run_seed(run: SeedRun) -> dict[str, Any]:
    """Train one seed; returns its summary record (:func:`record`)."""
    from hexapod_gym.rl.training import ProgressLines, train

    steps = run.total_timesteps or run.config.n_timesteps
    lines = ([ProgressLines(steps, label=f"train seed{run.seed}")]
             if run.progress == "lines" else [])
    extra = {"command": run.command} if run.command else None
    model = train(run.config, run.out, seed=run.seed, total_timesteps=run.total_timesteps,
                  resume_from=run.resume_from, progress_bar=run.progress == "bar", callbacks=lines, provenance_extra=extra)
    return record(run.out, run.seed, model.num_timesteps)


def record(folder: Path, seed: int, steps: int | None = None) -> dict[str, Any]:
    """A run's line of the summary, from what it wrote: seed, folder, steps and wall time
    (provenance.json), the last and the best mean evaluation reward (eval/evaluations.npz;
    None without evaluations) and the machine that trained it."""
    from hexapod_gym.rl.training import learning_curve

    prov = json.loads((folder / "provenance.json").read_text())
    try:
        _, mean, _ = learning_curve(folder)
        final, best = float(mean[-1]), float(mean.max())
    except (FileNotFoundError, IndexError, ValueError):
        final = best = None
    return {"seed": int(seed), "folder": str(folder),
            "steps": int(steps if steps is not None else prov["total_timesteps"]),
            "wall_time_s": float(prov["wall_time_s"]),
            "final_eval_reward": final, "best_eval_reward": best,
            "host": prov.get("machine", {}).get("hostname", platform.node())}


def _run_seed_task(run: SeedRun) -> dict[str, Any]:
    """:func:`run_seed` as a Ray task: the task's process shows the training's progress
    records (Ray forwards them to the driver's terminal)."""
    from hexapod_gym._log import show_progress

    show_progress()
    return run_seed(run)


def train_seeds(runs: list[SeedRun], ray_address: str | None = None) -> list[dict[str, Any]]:
    """Every run (in this process one after another, or one Ray task each on the cluster at
    ``ray_address``); their records in the order of ``runs``."""
    if ray_address is None:
        return [run_seed(r) for r in runs]
    from hexapod_gym._cluster import ray_map

    cpus = max(cpus_per_run(r.config) for r in runs)
    return ray_map(_run_seed_task, runs, ray_address, num_cpus=cpus,
                   on_result=lambda rec: log.info(f"train: seed {rec['seed']} done on "
                                                  f"{rec['host']}: {rec['steps']} steps in "
                                                  f"{rec['wall_time_s']:.0f} s"))


def _reward(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def summary_markdown(records: list[dict[str, Any]], header: str = "") -> str:
    """The table of the seed group: one row per run."""
    lines = ["# Training seeds", ""] + ([header, ""] if header else []) + [markdown_table(
        ["seed", "folder", "steps", "wall [s]", "final eval reward", "best eval reward", "host"],
        [(r["seed"], r["folder"], r["steps"], f"{r['wall_time_s']:.1f}",
          _reward(r["final_eval_reward"]), _reward(r["best_eval_reward"]), r["host"])
         for r in records])]
    finals = [r["final_eval_reward"] for r in records if r["final_eval_reward"] is not None]
    if finals:
        mean = sum(finals) / len(finals)
        lines += ["", (f"Final eval reward over {len(finals)} seed(s): mean {mean:.2f}, "
                       f"min {min(finals):.2f}, max {max(finals):.2f}.")]
    return "\n".join(lines) + "\n"


def write_summary(out: Path, records: list[dict[str, Any]], header: str = "") -> Path:
    """``<out>/seeds.md`` and ``<out>/seeds.json``; returns the Markdown file."""
    (out / "seeds.json").write_text(json.dumps({"runs": records}, indent=1) + "\n")
    path = out / "seeds.md"
    path.write_text(summary_markdown(records, header))
    return path


def command_line(argv: list[str]) -> str:
    """``hexapod-gym train ...`` as the user typed it (for the provenance of every run)."""
    return shlex.join(["hexapod-gym", "train", *argv]) if argv else shlex.join(sys.argv)
