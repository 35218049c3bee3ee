"""Run benchmark jobs: one (policy, variant) episode each, in processes or on a Ray cluster.

Every policy runs through the same environment (``PhantomXPosture-v0``): the built-in policies
as the zero residual on the compensated or uncompensated controller, trained models with their
own action repeat and VecNormalize statistics. Results depend only on the job (seeded), not on
how many workers ran them or in which order.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

import numpy as np

from hexapod_gym.benchmark.suites import Variant
from hexapod_gym.policies import PolicySpec, make_policy

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Job:
    policy: PolicySpec
    variant: Variant

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.variant.scenario, self.variant.label, self.policy.label)


def run_job(job: Job) -> dict[str, Any]:
    """Run one episode; returns the row (metrics) and the posture trace arrays."""
    import gymnasium as gym  # the env is registered: importing this package registered it

    from hexapod_gym.episode.experiments import get_experiment

    kw = dict(job.variant.env_kwargs)
    kw.update(job.policy.env_overrides(kw))
    env = gym.make("PhantomXPosture-v0", **kw)
    try:
        mode = get_experiment(kw.get("task", "walk_table_e1")).episodic.params
        policy = make_policy(job.policy, env.action_space.shape, mode)
        obs, _ = env.reset(seed=job.variant.seed)
        trace: dict[str, list[float]] = {k: [] for k in (
            "t_s", "roll_deg", "pitch_deg", "height_m", "height_setpoint_m",
            "roll_setpoint_deg", "pitch_setpoint_deg", "x_m")}
        t0 = time.perf_counter()
        done, info, action = False, {}, None
        n = 0
        while not done:
            if n % job.policy.action_repeat == 0:
                action = policy(obs)
            obs, _, terminated, truncated, info = env.step(action)
            n += 1
            done = terminated or truncated
            sp = info["setpoints"]
            trace["t_s"].append(info["time_s"])
            trace["roll_deg"].append(math.degrees(info["roll_rad"]))
            trace["pitch_deg"].append(math.degrees(info["pitch_rad"]))
            trace["height_m"].append(info["height_m"])
            trace["height_setpoint_m"].append(sp[0])
            trace["roll_setpoint_deg"].append(math.degrees(sp[1]))
            trace["pitch_setpoint_deg"].append(math.degrees(sp[2]))
            trace["x_m"].append(float(info["base_position_m"][0]))
        wall = time.perf_counter() - t0
    finally:
        env.close()
    metrics = {k: v for k, v in info["episode_metrics"].items()
               if isinstance(v, (int, float, bool, np.floating, np.integer))}
    row = {"scenario": job.variant.scenario, "variant": job.variant.label,
           "policy": job.policy.label, "seed": job.variant.seed,
           "terminated": bool(terminated), **{k: float(v) for k, v in metrics.items()},
           "wall_s": wall}
    row["sim_s_per_wall_s"] = row["duration_s"] / wall if wall > 0 else math.inf
    # Forward and backward walks: the distance walked, whatever the direction.
    row["walked_m"] = abs(row.get("distance_x_m", 0.0))
    return {"row": row, "trace": {k: np.asarray(v) for k, v in trace.items()},
            "step_responses": info["episode_metrics"].get("step_responses", [])}


Progress = Callable[[int, int, dict[str, Any]], None]


def run_jobs(
    jobs: Iterable[Job],
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    label: str = "benchmark",
) -> list[dict[str, Any]]:
    """Run all jobs (in ``workers`` processes, or on the Ray cluster at ``ray_address``) and
    return their results in a deterministic order (scenario, variant, policy). ``progress``:
    a bar named ``label`` on a terminal, else a line every 10 % (:func:`_progress_bar`)."""
    jobs = list(jobs)
    if not jobs:
        raise ValueError("no benchmark jobs to run")
    bar = _progress_bar(len(jobs), progress, label)
    results: list[dict[str, Any]] = []
    if ray_address is not None:
        results = _run_ray(jobs, ray_address, bar)
    elif workers <= 1:
        for job in jobs:
            results.append(run_job(job))
            bar(results[-1])
    else:
        ctx = get_context("forkserver")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = [pool.submit(run_job, j) for j in jobs]
            for f in as_completed(futures):
                results.append(f.result())
                bar(results[-1])
    bar(None)
    order = {j.key: i for i, j in enumerate(jobs)}
    results.sort(key=lambda r: order[(r["row"]["scenario"], r["row"]["variant"],
                                      r["row"]["policy"])])
    return results


def _run_ray(jobs: list[Job], address: str, bar) -> list[dict[str, Any]]:
    """One Ray task per job (:func:`hexapod_gym._cluster.ray_map`), each result into ``bar``
    as it comes back."""
    from hexapod_gym._cluster import ray_map

    return ray_map(run_job, jobs, address, on_result=bar)


#: Without a terminal the progress is a line on stderr at every this many percent of the runs.
PROGRESS_LINE_PERCENT = 10


def _progress_bar(total: int, enabled: bool, label: str = "benchmark"):
    """A callable that advances a tqdm bar named ``label`` when stderr is a terminal;
    otherwise (a log file, a pipe) or without tqdm it prints a line on stderr at every
    :data:`PROGRESS_LINE_PERCENT` % of the runs, so a log gets a few lines, not a redrawn bar."""
    if not enabled:
        return lambda result: None
    bar = None
    if sys.stderr.isatty():
        try:
            from tqdm import tqdm

            bar = tqdm(total=total, desc=label, unit="run", dynamic_ncols=True)
        except ImportError:  # pragma: no cover - tqdm comes with the rl extra
            pass
    count = [0]
    t0 = time.perf_counter()
    next_percent = [PROGRESS_LINE_PERCENT]

    def advance(result: dict[str, Any] | None) -> None:
        if result is None:
            if bar is not None:
                bar.close()
            return
        count[0] += 1
        r = result["row"]
        text = f"{r['scenario']}/{r['variant'] or '-'} {r['policy']}"
        if bar is not None:
            bar.set_postfix_str(text, refresh=False)
            bar.update(1)
        elif 100 * count[0] >= next_percent[0] * total:
            pct = 100 * count[0] // total
            log.info(f"{label}: {count[0]}/{total} runs ({pct} %), "
                     f"{time.perf_counter() - t0:.0f} s; last {text}")
            next_percent[0] = (pct // PROGRESS_LINE_PERCENT + 1) * PROGRESS_LINE_PERCENT

    return advance


def default_workers() -> int:
    """Processes to use: the cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)
