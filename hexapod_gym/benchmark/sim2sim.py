"""Sim-to-sim: the dissertation's scenarios in PyBullet and MuJoCo, side by side.

    hexapod-gym sim2sim [--quick] [--single] [--names height_step rocks ...] [--seed 0]
                        [--repeats 1] [--statistic mean] [--mode both] [--jobs 2]
                        [--ray-address ADDR] [--out results/sim2sim]

Runs every reproduced scenario (:mod:`hexapod_gym.episode.experiments`) uncompensated and with
the classical controller in both engines, from the same terrain descriptions, configuration
and seeds, and prints (and writes to ``<out>/sim2sim.md`` and ``sim2sim.json``):

1. the agreement of every metric - max/RMS roll and pitch, height error, rise times,
   steady-state errors, feet in contact and the foot-force see-saw - per scenario, variant and
   mode: PyBullet, MuJoCo, the difference and, for the goal metrics of the classical controller,
   whether it is within :data:`TILT_REL` (or :data:`TILT_ABS_DEG`, whichever is larger) for
   the tilts and :data:`RISE_REL` for the rise times;
2. the dissertation's criteria (:func:`hexapod_gym.scenarios.dissertation.comparison_rows`) as
   each engine meets them.

PyBullet is the reference: the relative differences are relative to its values. ``--quick``
uses the reproduction report's shortened scenarios (:data:`hexapod_gym.scenarios.report.
QUICK_OPTIONS`); ``--single`` runs only each scenario's default variant. ``--repeats N`` runs
N run seeds (sensor noise; the terrain stays that of ``--seed``) and compares the engines' means
over them: a single run's rise time on the rocks moves with the noise seed alone.
``--statistic median`` compares medians instead: a walk's max tilt is heavy-tailed (a few of
PyBullet's Table E.1 walks tip far beyond the others), and a mean over a few seeds is then
that tail's. The measured spreads: docs/results.md, "Which engine".
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym._cluster import add_ray_address, require_ray, workers_text
from hexapod_gym._command import UsageError, positive_int, require, standalone, writable_folder
from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.engines import ENGINES, engine_versions
from hexapod_gym.episode.experiments import experiment_names
from hexapod_gym.episode.options import parse_assignments
from hexapod_gym.robot import geometry
from hexapod_gym.scenarios.dissertation import comparison_rows
from hexapod_gym.scenarios.result import ScenarioResult
from hexapod_gym.scenarios.runner import MAX_JOBS, RunRequest, expand_modes, plan_runs, run_many

#: The goal of issue 17: classical controller, max and RMS roll/pitch within 20 % or 0.3 deg
#: (whichever is larger) between the engines, rise times within 20 %.
TILT_REL = 0.20
TILT_ABS_DEG = 0.3
RISE_REL = 0.20

#: Compared metrics: key of ScenarioResult.metrics (or of :func:`extra_metrics`), and the goal
#: that applies to it ("tilt", "rise" or None: shown, not judged).
METRICS: tuple[tuple[str, str | None], ...] = (
    ("max_abs_roll_deg", "tilt"),
    ("max_abs_pitch_deg", "tilt"),
    ("rms_roll_deg", "tilt"),
    ("rms_pitch_deg", "tilt"),
    ("rms_height_error_mm", None),
    ("max_abs_height_error_mm", None),
    ("rise_time_median_s", "rise"),
    ("rise_time_max_s", "rise"),
    ("sse_max_abs_mm", None),
    ("sse_max_abs_deg", None),
    ("min_feet_in_contact", None),
    ("mean_feet_in_contact", None),
    ("seesaw_std_n", None),
    ("foot_force_std_n", None),
)


def extra_metrics(result: ScenarioResult) -> dict[str, float]:
    """The foot-force see-saw of a run: the standard deviation [N] of (sensor-z force on
    tripod A - on tripod B) over the run, and the mean over the feet of each foot's force std."""
    f = np.asarray(result.signals["force_measured_n"], dtype=float)  # (T, 6) sensor z, filtered
    a = f[:, list(geometry.TRIPOD_A)].sum(axis=1)
    b = f[:, list(geometry.TRIPOD_B)].sum(axis=1)
    return {"seesaw_std_n": float(np.std(a - b)), "foot_force_std_n": float(f.std(axis=0).mean())}


def requests(seed: int = 0, quick: bool = False, single: bool = False,
             names: Sequence[str] | None = None, mode: str = "both",
             repeats: int = 1, options: Mapping[str, Any] | None = None) -> list[RunRequest]:
    """Every run of the comparison: each scenario's variants (``single``: the default one) in
    each mode and each engine, PyBullet first; ``repeats`` run seeds from ``seed`` on.
    ``options``: scenario options for every run (``--opt``, as the reproduction report's: a
    candidate ``plant``), checked by each scenario's plan (ValueError)."""
    from hexapod_gym.scenarios.report import QUICK_OPTIONS, QUICK_VARIANTS

    expand_modes(mode)
    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    out: list[RunRequest] = []
    for name in names or experiment_names(reproduced_only=True):
        opts = {**(QUICK_OPTIONS.get(name, {}) if quick else {}), **(options or {})}
        runs = plan_runs(name, mode, seed, opts, all_variants=not single)
        keep = QUICK_VARIANTS.get(name) if quick and not single else None
        if keep is not None:
            runs = runs[: len(expand_modes(mode)) * keep]
        # the variants' resolved terrain seeds stay those of ``seed``; only the run seed moves
        runs = [replace(r, seed=seed + k, options={**_terrain_seed_of(r, seed), **r.options})
                for k in range(repeats) for r in runs]
        out += [replace(r, engine=e) for e in ENGINES for r in runs]
    return out


def _terrain_seed_of(r: RunRequest, seed: int) -> dict[str, Any]:
    """The options that pin a run's terrain to the one of run seed ``seed``."""
    from hexapod_gym.episode.experiments import plan

    opts = plan(r.name, seed, **r.options)[1]
    return {k: seed if opts[k] is None else opts[k] for k in ("rock_seed", "field_seed")
            if k in opts}


@dataclass(frozen=True)
class Agreement:
    """One metric of one run in both engines."""

    scenario: str
    variant: str
    mode: str
    metric: str
    pybullet: float
    mujoco: float
    goal: str | None

    @property
    def diff(self) -> float:
        return self.mujoco - self.pybullet

    @property
    def rel(self) -> float:
        return self.diff / abs(self.pybullet) if self.pybullet else math.inf * np.sign(self.diff)

    @property
    def tolerance(self) -> float | None:
        """The allowed |difference| of a goal metric (None: not judged)."""
        if self.goal == "tilt":
            return max(TILT_REL * abs(self.pybullet), TILT_ABS_DEG)
        if self.goal == "rise":
            return RISE_REL * abs(self.pybullet)
        return None

    @property
    def judged(self) -> bool:
        """Goal metric of the classical controller (the issue's goal)."""
        return self.tolerance is not None and self.mode == "compensated"

    @property
    def ok(self) -> bool | None:
        if not self.judged:
            return None
        return abs(self.diff) <= self.tolerance  # type: ignore[operator]


#: Statistics over the repeats of a variant that :func:`agreements` can compare.
STATISTICS = {"mean": np.mean, "median": np.median}


def agreements(results: Sequence[ScenarioResult], engines: Sequence[str],
               statistic: str = "mean") -> list[Agreement]:
    """Per (scenario, variant, mode) pair of runs, every metric of :data:`METRICS` both have."""
    by_key: dict[tuple[str, str, str], dict[str, list[ScenarioResult]]] = {}
    for r, e in zip(results, engines):
        by_key.setdefault((r.name, r.variant, r.mode), {}).setdefault(e, []).append(r)
    out = []
    for (name, variant, mode), pair in by_key.items():
        if set(pair) != {"pybullet", "mujoco"}:
            continue
        m_pb = _aggregate_metrics(pair["pybullet"], statistic)
        m_mj = _aggregate_metrics(pair["mujoco"], statistic)
        for key, goal in METRICS:
            if key in m_pb and key in m_mj:
                a, b = float(m_pb[key]), float(m_mj[key])
                if math.isfinite(a) and math.isfinite(b):
                    out.append(Agreement(name, variant, mode, key, a, b, goal))
    return out


def _aggregate_metrics(runs: Sequence[ScenarioResult], statistic: str = "mean"
                       ) -> dict[str, float]:
    """Each metric's ``statistic`` (one of :data:`STATISTICS`) over the runs (the repeats of
    one variant)."""
    if statistic not in STATISTICS:
        raise ValueError(f"statistic must be one of {tuple(STATISTICS)}, got {statistic!r}")
    stat = STATISTICS[statistic]
    each = [{**r.metrics, **extra_metrics(r)} for r in runs]
    keys = set.intersection(*(set(m) for m in each))
    return {k: float(stat([float(m[k]) for m in each])) for k in keys}


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    if not math.isfinite(v):
        return "inf" if v > 0 else ("-inf" if v < 0 else "nan")
    return f"{v:.3g}"


def agreement_markdown(rows: Sequence[Agreement]) -> str:
    out = []
    for a in rows:
        verdict = "" if a.ok is None else ("ok" if a.ok else f"**off** (tol {_fmt(a.tolerance)})")
        rel = "-" if not a.pybullet else f"{100 * a.rel:+.0f} %"
        out.append([a.scenario, a.variant or "-", a.mode, a.metric, _fmt(a.pybullet),
                    _fmt(a.mujoco), _fmt(a.diff), rel, verdict])
    return markdown_table(["scenario", "variant", "mode", "metric", "PyBullet", "MuJoCo",
                           "MuJoCo - PyBullet", "rel", "goal"], out)


def criteria_markdown(results: Sequence[ScenarioResult], engines: Sequence[str]) -> str:
    """The dissertation's criteria rows as met in each engine (classical and uncompensated)."""
    rows = {e: comparison_rows([r for r, x in zip(results, engines) if x == e])
            for e in ("pybullet", "mujoco")}
    return markdown_table(
        ["scenario", "metric", "dissertation", "PyBullet comp.", "MuJoCo comp.", "PyBullet unc.",
         "MuJoCo unc.", "PyBullet", "MuJoCo"],
        [(a.scenario, a.metric, a.dissertation, _fmt(a.compensated), _fmt(b.compensated),
          _fmt(a.uncompensated), _fmt(b.uncompensated), a.verdict, b.verdict)
         for a, b in zip(rows["pybullet"], rows["mujoco"])])


def summary_line(rows: Sequence[Agreement]) -> str:
    judged = [a for a in rows if a.judged]
    bad = [a for a in judged if not a.ok]
    return (f"classical-controller goal metrics within tolerance: {len(judged) - len(bad)}/"
            f"{len(judged)}" + ("" if not bad else " - off: " + ", ".join(
                f"{a.scenario}/{a.variant or '-'} {a.metric} ({_fmt(a.pybullet)} vs "
                f"{_fmt(a.mujoco)})" for a in bad)))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym sim2sim``."""
    ap.add_argument("--quick", action="store_true",
                    help="the reproduction report's shortened scenarios (a smoke run)")
    ap.add_argument("--single", action="store_true", help="only each scenario's default variant")
    ap.add_argument("--names", nargs="+", default=None, metavar="SCENARIO",
                    help="scenarios (default: every reproduced one)")
    ap.add_argument("--mode", default="both", choices=["both", "compensated", "uncompensated"],
                    help="controller modes run: both (default), or compensated (classical) or "
                         "uncompensated only")
    ap.add_argument("--seed", type=int, default=0, help="terrain and first run seed")
    ap.add_argument("--repeats", type=positive_int, default=1,
                    help="run seeds per variant (sensor noise; metrics averaged)")
    ap.add_argument("--statistic", default="mean", choices=tuple(STATISTICS),
                    help="what is compared over the repeats: their mean or their median")
    ap.add_argument("--jobs", type=int, default=MAX_JOBS, choices=range(1, MAX_JOBS + 1),
                    help=f"worker processes (1..{MAX_JOBS})")
    add_ray_address(ap, "runs (--jobs is then not used)")
    ap.add_argument("--out", type=Path, default=Path("results") / "sim2sim",
                    help="folder of sim2sim.md and sim2sim.json (default results/sim2sim)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    ap.add_argument("-o", "--opt", action="append", default=[], metavar="KEY=VALUE",
                    help="scenario option for every run in both engines, repeatable (e.g. "
                         "plant='{...}': a candidate plant, as the reproduction report's --opt)")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.benchmark.sim2sim``: the same as ``hexapod-gym sim2sim``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym sim2sim",
                      description=__doc__.splitlines()[0])


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym sim2sim``: every run in both engines, the tables, the files."""
    require("mujoco")  # before the PyBullet half runs: the mujoco extra is named at once
    require_ray(args.ray_address)
    try:
        reqs = requests(args.seed, args.quick, args.single, args.names, args.mode,
                        args.repeats, parse_assignments(args.opt))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    writable_folder(args.out)
    if not args.quiet:
        print(f"sim2sim: {len(reqs)} runs ({', '.join(ENGINES)}) on "
              f"{workers_text(args.jobs, args.ray_address)}", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    results = run_many(reqs, jobs=args.jobs, progress=not args.quiet,
                       ray_address=args.ray_address)
    engines = [r.engine for r in reqs]
    rows = agreements(results, engines, args.statistic)
    speed = {e: [r.metrics["sim_s_per_wall_s"] for r, x in zip(results, engines) if x == e]
             for e in ENGINES}
    cmd = "hexapod-gym sim2sim " + " ".join(getattr(args, "command_argv", []))
    versions = ", ".join(f"{e} {v}" for e, v in engine_versions().items())
    text = (f"# Sim-to-sim: PyBullet (reference) vs MuJoCo\n\n`{cmd.strip()}`\n\n"
            f"Engines: {versions}.\n\n"
            f"{summary_line(rows)}\n\n## Agreement of every metric\n\n"
            f"Goal (classical): tilts within {100 * TILT_REL:.0f} % or {TILT_ABS_DEG} deg, "
            f"rise times within {100 * RISE_REL:.0f} %.\n\n{agreement_markdown(rows)}\n\n"
            f"## Dissertation criteria in each engine\n\n{criteria_markdown(results, engines)}\n\n"
            f"Median scenario speed [sim s / wall s]: " + ", ".join(
                f"{e} {np.median(v):.2f}" for e, v in speed.items() if v)
            + f"; wall {time.perf_counter() - t0:.0f} s on "
              f"{workers_text(args.jobs, args.ray_address)}.\n")
    print(text)
    (args.out / "sim2sim.md").write_text(text)
    payload: list[dict[str, Any]] = [
        {"scenario": a.scenario, "variant": a.variant, "mode": a.mode, "metric": a.metric,
         "pybullet": a.pybullet, "mujoco": a.mujoco, "goal": a.goal, "ok": a.ok} for a in rows]
    (args.out / "sim2sim.json").write_text(json.dumps(payload, indent=1))
    print(f"wrote {args.out / 'sim2sim.md'}, {args.out / 'sim2sim.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
