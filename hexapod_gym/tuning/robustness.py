"""Monte Carlo robustness of the dissertation's and a tuned parameter set over the
domain-randomised plant family (:class:`~hexapod_gym.envs.randomization.DomainRandomization`,
its default ranges: link masses, payload, foot friction, AX-12A compliance slope and torque
limit, supply voltage, sensor noise and bias, command latency).

Plant k is the env's draw for ``reset(seed=k)``: both sets meet the same K plants on the same
episodes (a walk across a random block field of the TEST pool - nothing is chosen here - and
the standing pitch step test), so each plant gives one paired difference. The report gives the
mean RMS roll and pitch of each set with a 95 % bootstrap interval, the mean paired relative
change with its interval, and the falls.
"""

from __future__ import annotations

import json
import logging
import math
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.control.params import PostureParams
from hexapod_gym.control.params_io import PARAMS_FILE, read_params_file, tuned_policy_dir
from hexapod_gym.terrain.seeds import TEST_SEEDS
from hexapod_gym.tuning import objective as obj

log = logging.getLogger(__name__)

#: The plant family: the env's default randomisation ranges, terrain fixed per episode.
PLANT_FAMILY = {"terrain_seed": False}
METRICS = ("rms_roll_deg", "rms_pitch_deg", "max_abs_roll_deg", "max_abs_pitch_deg")
BOOTSTRAP_RESAMPLES = 2000


def plant_episodes(k: int, walk_seconds: float, step_hold_s: float = obj.STEP_HOLD_S
                   ) -> list[obj.Episode]:
    """The episodes on plant ``k``: a walk on test field 20000 + k, the pitch step test with
    ``step_hold_s`` holds [s]."""
    dr = dict(PLANT_FAMILY)
    holds = {"hold_s": step_hold_s, "lead_s": obj.STEP_LEAD_S}
    return [
        obj.Episode(f"plant{k}/walk", {"task": "walk_random_blocks",
                                       "terrain_seed": int(TEST_SEEDS[k % len(TEST_SEEDS)]),
                                       "episode_seconds": walk_seconds,
                                       "domain_randomization": dr}, k, True),
        obj.Episode(f"plant{k}/pitch_step", {"task": "pitch_step", "task_options": holds,
                                             "domain_randomization": dr}, k, False),
    ]


def ci95(values: np.ndarray, seed: int = 0) -> tuple[float, float, float]:
    """Mean and 95 % percentile-bootstrap interval of ``values``."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return math.nan, math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(BOOTSTRAP_RESAMPLES, v.size))].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(v.mean()), float(lo), float(hi)


def _run(args: tuple[obj.Episode, dict[str, PostureParams] | None]) -> dict[str, float]:
    ep, sets = args
    return obj.run_episode(ep, None if sets is None else sets[ep.mode])


def run(tuned: dict[str, PostureParams], plants: int, walk_seconds: float = 12.0,
        workers: int = 1, progress: bool = True, step_hold_s: float = obj.STEP_HOLD_S
        ) -> dict[str, Any]:
    """Both sets on ``plants`` random plants: {"classical"|"tuned": {episode label: metrics}}."""
    if plants < 1:
        raise ValueError(f"plants must be >= 1, got {plants}")
    episodes = [e for k in range(plants) for e in plant_episodes(k, walk_seconds, step_hold_s)]
    jobs = [(e, s) for e in episodes for s in (None, tuned)]
    if workers <= 1:
        rows = []
        for i, j in enumerate(jobs):
            rows.append(_run(j))
            if progress and (i + 1) % 4 == 0:
                print(f"  robustness {i + 1}/{len(jobs)}", flush=True)
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            rows = list(pool.map(_run, jobs))
    out: dict[str, Any] = {"classical": {}, "tuned": {}}
    for (ep, s), m in zip(jobs, rows):
        out["classical" if s is None else "tuned"][ep.label] = m
    return out


def summarise(results: dict[str, Any]) -> dict[str, Any]:
    """Per episode kind (walk, pitch_step) and metric: each set's mean [CI], the paired
    relative change [CI]; falls per set."""
    kinds = sorted({label.split("/", 1)[1] for label in results["classical"]})
    out: dict[str, Any] = {}
    for kind in kinds:
        labels = sorted(l for l in results["classical"] if l.endswith("/" + kind))
        c = results["classical"]
        t = results["tuned"]
        entry: dict[str, Any] = {"plants": len(labels)}
        for m in METRICS:
            cv = np.array([c[l][m] for l in labels])
            tv = np.array([t[l][m] for l in labels])
            keep = cv > 0
            entry[m] = {"classical": ci95(cv), "tuned": ci95(tv),
                        "relative_change": ci95(tv[keep] / cv[keep] - 1.0)}
        entry["falls"] = {"classical": int(sum(c[l].get("fell", 0) > 0 for l in labels)),
                          "tuned": int(sum(t[l].get("fell", 0) > 0 for l in labels))}
        out[kind] = entry
    return out


def _cell(x: tuple[float, float, float], pct: bool = False) -> str:
    if pct:
        return f"{100 * x[0]:+.1f} % [{100 * x[1]:+.1f}, {100 * x[2]:+.1f}]"
    return f"{x[0]:.3f} [{x[1]:.3f}, {x[2]:.3f}]"


def write_report(policy: str, plants: int, walk_seconds: float, out: Path, workers: int = 1,
                 progress: bool = True) -> Path:
    """Run :func:`run` for the tuned ``policy`` (folder or baselines/ name) and write
    ``robustness.md`` / ``robustness.json`` into ``out``."""
    folder = tuned_policy_dir(policy)
    if folder is None:
        raise FileNotFoundError(f"no tuned policy {policy!r} (a folder with {PARAMS_FILE}, or "
                                "a baselines/ name)")
    tuned = read_params_file(folder / PARAMS_FILE)
    if progress:
        log.info(f"tune: robustness of classical and {folder.name} on {plants} random plants ...")
    results = run(tuned, plants, walk_seconds, workers, progress)
    summary = summarise(results)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [f"# Monte Carlo robustness: classical vs {folder.name}", "",
             (f"{plants} plants drawn from the domain-randomised family (DomainRandomization "
             f"defaults; plant k = reset seed k), walks of {walk_seconds:g} s on test fields "
             f"20000..{20000 + plants - 1} and the pitch step test. Mean [95 % bootstrap CI]."),
             ""]
    for kind, e in summary.items():
        lines += [(f"## {kind} ({e['plants']} plants; falls classical {e['falls']['classical']}"
                  f", {folder.name} {e['falls']['tuned']})"), "",
                  markdown_table(["metric", "classical", folder.name, "paired change"],
                                 [(m, _cell(e[m]["classical"]), _cell(e[m]["tuned"]),
                                   _cell(e[m]["relative_change"], pct=True)) for m in METRICS]),
                  ""]
    path = out / "robustness.md"
    path.write_text("\n".join(lines))
    (out / "robustness.json").write_text(json.dumps(
        {"policy": folder.name, "plants": plants, "walk_seconds": walk_seconds,
         "summary": summary, "runs": results}, indent=1, default=float) + "\n")
    return path
