"""``hexapod-gym ladder``: policies walked over the terrain ladder, level by level.

    hexapod-gym ladder --policies uncompensated classical --levels 0-7 --seeds-per-level 3
    hexapod-gym ladder --policies classical ppo_residual --levels 4-9 --seeds 20000-20009
    hexapod-gym ladder --levels 0-9 --seeds-per-level 20 --ray-address auto   # walks as Ray tasks

Every policy walks forward across the ladder's block field (:mod:`hexapod_gym.terrain.ladder`)
of each level from each seed (``PhantomXPosture-v0``, task ``walk_table_e1`` on terrain
``ladder_<level>``: start on the platform, walk until crossed or ``--walk-seconds``). Seeds come
from the test pool (:data:`~hexapod_gym.terrain.seeds.TEST_SEEDS`, the first
``--seeds-per-level``); a seed of the training or validation pool is refused unless
``--allow-non-test-seeds`` (then the report says so). The same seeds are used at every level,
and a seed's fields differ between levels by their height scale only, so differences between
levels and between policies are paired.

Per level and policy the report gives falls, crossings, max and RMS roll and pitch and the
distance walked (means with 95 % bootstrap intervals, :mod:`hexapod_gym.benchmark.stats`); the
paired relative change of RMS roll and pitch against ``--baseline`` (significant when the
interval excludes 0); and the headline: the highest level up to which every walk crossed
without a fall. ``ladder.md``, ``ladder.json`` and ``ladder.png``
(falls, walks that did not cross, and RMS tilt vs level) go to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym._cluster import add_ray_address, require_ray, workers_text
from hexapod_gym._command import UsageError, require, standalone, writable_folder
from hexapod_gym._tables import markdown_table
from hexapod_gym.benchmark.runner import Job, default_workers, run_jobs
from hexapod_gym.benchmark.stats import (
    MIN_INTERVAL_N,
    Estimate,
    bootstrap_mean,
    relative_paired_differences,
)
from hexapod_gym.benchmark.suites import Variant
from hexapod_gym.policies import PolicySpec, resolve
from hexapod_gym.terrain.ladder import N_LEVELS, height_range_m, parse_levels
from hexapod_gym.terrain.seeds import TEST_SEEDS, format_seeds, parse_seeds, pool_of

#: Metrics summarised per level (episode metrics of the env) and their report names.
TILT_METRICS = ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg")
DEFAULT_SEEDS_PER_LEVEL = 5
DEFAULT_WALK_S = 20.0


def ladder_variants(levels: list[int], seeds: list[int],
                    walk_s: float = DEFAULT_WALK_S) -> list[Variant]:
    """One forward walk per (level, seed); the variant's scenario is ``level<L>``."""
    return [Variant(f"level{lv}", f"seed{s}", {
        "task": "walk_table_e1", "terrain": f"ladder_{lv}", "terrain_seed": int(s),
        "episode_seconds": float(walk_s)}) for lv in levels for s in seeds]


def _rows(results: list[dict[str, Any]], policy: str, level: int) -> list[dict[str, Any]]:
    return [r["row"] for r in results
            if r["row"]["policy"] == policy and r["row"]["scenario"] == f"level{level}"]


def level_summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Falls, crossings, tilt metrics and distance of one policy's walks at one level."""
    if not rows:
        raise ValueError("no runs at this level")
    out: dict[str, Any] = {
        "runs": len(rows),
        "falls": int(sum(bool(r.get("fell", 0.0)) for r in rows)),
        "crossed": int(sum(bool(r.get("crossed", 0.0)) for r in rows)),
    }
    for m in (*TILT_METRICS, "walked_m"):
        out[m] = bootstrap_mean([float(r[m]) for r in rows])
    out["worst_abs_roll_deg"] = float(max(r["max_abs_roll_deg"] for r in rows))
    out["worst_abs_pitch_deg"] = float(max(r["max_abs_pitch_deg"] for r in rows))
    return out


def highest_level_crossed(summaries: dict[int, dict[str, Any]]) -> int:
    """The highest level L such that at every level up to L (of those run, from the lowest)
    every walk crossed the field and none fell; -1 if the lowest level already failed."""
    best = -1
    for lv in sorted(summaries):
        s = summaries[lv]
        if s["falls"] or s["crossed"] < s["runs"]:
            break
        best = lv
    return best


def paired_change(results, policy: str, baseline: str, level: int, metric: str
                  ) -> Estimate | None:
    """Mean relative change policy / baseline - 1 of ``metric`` over the seeds both ran at
    ``level`` (seeds where the baseline's value is 0 left out), with its 95 % interval."""
    pol = {r["seed_label"]: r for r in _labelled(results, policy, level)}
    base = {r["seed_label"]: r for r in _labelled(results, baseline, level)}
    keys = sorted(k for k in pol if k in base and base[k][metric] > 0)
    if not keys:
        return None
    d = relative_paired_differences([pol[k][metric] for k in keys],
                                    [base[k][metric] for k in keys])
    return bootstrap_mean(d)


def _labelled(results, policy, level):
    return [{**r, "seed_label": r["variant"]} for r in _rows(results, policy, level)]


def summarise(results: list[dict[str, Any]], policies: list[str], levels: list[int],
              baseline: str) -> dict[str, Any]:
    """Per policy: per-level summaries, the paired changes against ``baseline`` and the
    highest level crossed without a fall."""
    out: dict[str, Any] = {}
    for pol in policies:
        per = {lv: level_summary(_rows(results, pol, lv)) for lv in levels}
        changes = {}
        if pol != baseline:
            for lv in levels:
                changes[lv] = {m: paired_change(results, pol, baseline, lv, m)
                               for m in ("rms_roll_deg", "rms_pitch_deg")}
        out[pol] = {"levels": per, "highest_level_crossed": highest_level_crossed(per),
                    "vs_baseline": changes}
    return out


def _ci(e: Estimate, fmt: str = "{:.2f}") -> str:
    """'mean [low, high]', or over fewer than MIN_INTERVAL_N seeds 'mean (n = k, no CI)'."""
    if not e.interval_meaningful:
        return f"{fmt.format(e.mean)} (n = {e.n}, no CI)"
    return f"{fmt.format(e.mean)} [{fmt.format(e.low)}, {fmt.format(e.high)}]"


def _significant(e: Estimate | None) -> bool:
    """The change's interval excludes 0, over enough seeds for it to mean that
    (:data:`~hexapod_gym.benchmark.stats.MIN_INTERVAL_N`)."""
    return e is not None and e.interval_meaningful and (e.high < 0 or e.low > 0)


def report_markdown(summary: dict[str, Any], baseline: str, seeds: list[int], walk_s: float,
                    test_pool: bool, wall_s: float, plot_name: str | None) -> str:
    levels = sorted(next(iter(summary.values()))["levels"])
    lines = ["# Terrain ladder", "",
             (f"Forward walks across the ladder's 10 x 10 block field (terrain ladder_<level>, "
              f"task walk_table_e1, at most {walk_s:g} s) from seeds {format_seeds(seeds)} "
              f"({'test pool' if test_pool else 'NOT all from the test pool'}), the same seeds "
              f"at every level; {wall_s:.0f} s wall. Means with 95 % bootstrap intervals over "
              f"the seeds."), "",
             "## Highest level crossed without a fall", ""]
    highest = [(pol, s["highest_level_crossed"]) for pol, s in summary.items()]
    lines.append(markdown_table(
        ["policy", "highest level", "its height range [cm]"],
        [(pol, h if h >= 0 else "none", f"{100 * height_range_m(h):.1f}" if h >= 0 else "-")
         for pol, h in highest]))
    per_level = []
    for lv in levels:
        for pol, s in summary.items():
            x = s["levels"][lv]
            per_level.append([lv, f"{100 * height_range_m(lv):.1f}", pol,
                              f"{x['falls']}/{x['runs']}", f"{x['crossed']}/{x['runs']}",
                              *(_ci(x[k]) for k in ("max_abs_roll_deg", "max_abs_pitch_deg",
                                                    "rms_roll_deg", "rms_pitch_deg", "walked_m"))])
    lines += ["", "## Per level", "", markdown_table(
        ["level", "range [cm]", "policy", "falls", "crossed", "max roll [deg]", "max pitch [deg]",
         "RMS roll [deg]", "RMS pitch [deg]", "distance [m]"], per_level)]
    compared = [p for p in summary if summary[p]["vs_baseline"]]
    if compared:
        lines += ["", f"## Paired change of RMS tilt against {baseline}", "",
                  (f"`*`: the 95 % interval excludes 0 (judged over at least {MIN_INTERVAL_N} "
                   "seeds; below that no interval is given: it would be too narrow for its "
                   "level)."), ""]
        paired_rows = []
        for lv in levels:
            for pol in compared:
                ch = summary[pol]["vs_baseline"][lv]
                paired_rows.append([lv, pol] + [
                    (e.percent_cell() + (" *" if _significant(e) else "")) if e else "-"
                    for e in (ch["rms_roll_deg"], ch["rms_pitch_deg"])])
        lines.append(markdown_table(["level", "policy", "RMS roll", "RMS pitch"], paired_rows))
        for pol in compared:
            n = sum(any(_significant(e) for e in summary[pol]["vs_baseline"][lv].values())
                    for lv in levels)
            lines.append("")
            lines.append(f"{pol}: RMS tilt significantly different from {baseline} on {n} of "
                         f"{len(levels)} levels.")
    if plot_name:
        lines += ["", f"![falls and RMS tilt vs level]({plot_name})"]
    return "\n".join(lines) + "\n"


def plot_ladder(summary: dict[str, Any], path: Path) -> Path:
    """Falls and walks that did not cross (fractions), and RMS roll / pitch (means with 95 %
    intervals) vs level."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharex=True)
    for pol, s in summary.items():
        lv = sorted(s["levels"])
        x = np.asarray(lv, dtype=float)
        falls = [s["levels"][k]["falls"] / s["levels"][k]["runs"] for k in lv]
        stuck = [1 - s["levels"][k]["crossed"] / s["levels"][k]["runs"] for k in lv]
        line, = axes[0].plot(x, falls, marker="o", label=f"{pol}: fell")
        axes[0].plot(x, stuck, marker="x", ls="--", color=line.get_color(),
                     label=f"{pol}: not crossed")
        for ax, m in zip(axes[1:], ("rms_roll_deg", "rms_pitch_deg")):
            e = [s["levels"][k][m] for k in lv]
            mean = np.array([v.mean for v in e])
            err = np.array([[v.mean - v.low for v in e], [v.high - v.mean for v in e]])
            ax.errorbar(x, mean, yerr=err, marker="o", capsize=3, label=pol)
    axes[0].set_ylabel("fraction of walks")
    axes[0].set_ylim(-0.05, 1.05)
    axes[1].set_ylabel("RMS roll [deg]")
    axes[2].set_ylabel("RMS pitch [deg]")
    for ax in axes:
        ax.set_xlabel("ladder level")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _as_json(summary: dict[str, Any]) -> dict[str, Any]:
    def conv(v):
        if isinstance(v, Estimate):
            return {"mean": v.mean, "low": v.low, "high": v.high, "n": v.n}
        if isinstance(v, dict):
            return {str(k): conv(x) for k, x in v.items()}
        return v
    return conv(summary)


def add_arguments(ap: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The ladder command's options on ``ap``."""
    ap.add_argument("--policies", nargs="+", default=["uncompensated", "classical"],
                    help="built-in policies or trained models (folders, zips, baselines/ names)")
    ap.add_argument("--baseline", default="classical", help="what the paired changes refer to")
    ap.add_argument("--levels", default=f"0-{N_LEVELS - 1}",
                    help=f"ladder levels, e.g. 0-7 or 2,4,6 (0..{N_LEVELS - 1})")
    ap.add_argument("--seeds-per-level", type=int, default=DEFAULT_SEEDS_PER_LEVEL,
                    help="the first N seeds of the test pool, at every level")
    ap.add_argument("--seeds", default=None, help="explicit seeds instead, e.g. 20000-20009")
    ap.add_argument("--allow-non-test-seeds", action="store_true",
                    help="accept seeds of the training or validation pool (then no test)")
    ap.add_argument("--walk-seconds", type=float, default=DEFAULT_WALK_S,
                    help="the longest walk [s] (a walk ends once across the field)")
    ap.add_argument("--out", type=Path, default=Path("results") / "ladder",
                    help="folder of ladder.md, ladder.json and ladder.png (default results/ladder)")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: all cores)")
    add_ray_address(ap, "walks")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bar (drawn only when stderr is a terminal; otherwise a "
                         "line every 10 %%)")
    ap.add_argument("--no-plot", action="store_true", help="skip the matplotlib figure")
    return ap


def run(args: argparse.Namespace) -> int:
    """Run the ladder for parsed ``args``; bad options raise UsageError (exit 2)."""
    try:
        levels = parse_levels(args.levels)
    except ValueError as exc:
        raise UsageError(f"--levels: {exc}")
    if args.seeds is not None:
        try:
            seeds = parse_seeds(args.seeds)
        except (TypeError, ValueError) as exc:
            raise UsageError(f"--seeds: {exc}")
    else:
        if not 1 <= args.seeds_per_level <= len(TEST_SEEDS):
            raise UsageError(f"--seeds-per-level must be in 1..{len(TEST_SEEDS)}, "
                     f"got {args.seeds_per_level}")
        seeds = list(TEST_SEEDS[:args.seeds_per_level])
    leaked = [s for s in seeds if pool_of(s) in ("train", "validation")]
    if leaked and not args.allow_non_test_seeds:
        raise UsageError(f"--seeds {format_seeds(leaked)} lie in the "
                 f"{' and '.join(sorted({pool_of(s) for s in leaked}))} pool: a model was "
                 "trained or selected on them (pass --allow-non-test-seeds to run anyway)")
    if not (args.walk_seconds > 0 and np.isfinite(args.walk_seconds)):
        raise UsageError(f"--walk-seconds must be > 0, got {args.walk_seconds}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        specs: dict[str, PolicySpec] = {}
        for name in [*args.policies, args.baseline]:
            spec = resolve(name)
            specs.setdefault(spec.label, spec)
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    if not args.no_plot:
        require("matplotlib")
    require_ray(args.ray_address)
    writable_folder(args.out)
    baseline = resolve(args.baseline).label
    variants = ladder_variants(levels, seeds, args.walk_seconds)
    jobs = [Job(s, v) for v in variants for s in specs.values()]
    workers = args.workers or default_workers()
    print(f"ladder: levels {levels} x {len(seeds)} seeds ({format_seeds(seeds)}) x "
          f"{len(specs)} policies = {len(jobs)} walks on {workers_text(workers, args.ray_address)}",
          flush=True)
    t0 = time.perf_counter()
    results = run_jobs(jobs, workers=workers, ray_address=args.ray_address,
                       progress=not args.no_progress, label="ladder")
    wall = time.perf_counter() - t0
    summary = summarise(results, list(specs), levels, baseline)
    plot = None if args.no_plot else plot_ladder(summary, args.out / "ladder.png")
    text = report_markdown(summary, baseline, seeds, args.walk_seconds, not leaked, wall,
                           plot.name if plot else None)
    (args.out / "ladder.md").write_text(text)
    (args.out / "ladder.json").write_text(json.dumps({
        "levels": levels, "seeds": seeds, "walk_s": args.walk_seconds, "baseline": baseline,
        "wall_s": wall, "summary": _as_json(summary),
        "runs": [r["row"] for r in results]}, indent=1, default=float) + "\n")
    for pol, s in summary.items():
        h = s["highest_level_crossed"]
        print(f"{pol}: highest level crossed without a fall: {h if h >= 0 else 'none'}")
    print(f"report: {args.out / 'ladder.md'} ({wall:.0f} s wall)")
    return 0


def main(argv: list[str] | None = None) -> int:
    return standalone(add_arguments, run, argv, prog="hexapod-gym ladder",
                      description=__doc__.splitlines()[0])


if __name__ == "__main__":
    raise SystemExit(main())
