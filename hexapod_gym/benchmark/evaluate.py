"""``hexapod-gym evaluate``: policies against the classical controller on the test set, with
statistics a reviewer can check.

    hexapod-gym evaluate --policies ppo_residual                      # the shipped residual
    hexapod-gym evaluate --groups ppo=runs/ppo_s0,runs/ppo_s1,runs/ppo_s2   # 3 training seeds
    hexapod-gym evaluate --policies classical --terrain-seeds 20000-20009 --terrain-files my.csv
    hexapod-gym evaluate --policies ppo_residual --ray-address auto   # the runs as Ray tasks

The test set (:func:`test_variants`): random block fields of the *test* pool
(:data:`hexapod_gym.terrain.seeds.TEST_SEEDS`, never trained on, never used to select a model;
``--terrain-seeds`` picks others, and a seed of the training or validation pool is refused unless
``--allow-non-test-seeds``), block fields from files (``--terrain-files``, CSV heights in cm),
the Table E.1 field forward and backward from three starts and its mirrored, reversed and
transposed variants, the first random fields again on domain-randomised plants
(``--randomized-plants``), and the regression checks: walking on flat ground, standing, the height
step test. Every policy runs on every variant with the same seeds, so each variant gives one
*paired* difference to the baseline (``--baseline``, default ``classical``; ``--reference
classical classical_tuned`` adds tables against further references, e.g. the tuned classical
gains of ``hexapod-gym tune``); the report gives
their mean with a 95 % bootstrap interval per terrain group (:mod:`hexapod_gym.benchmark.stats`),
falls, distance, and for groups of training seeds (``--groups``) the per-seed means with their
mean and interquartile mean. With two or more references the report also names the best of
them in each terrain group (:func:`best_references`: lowest mean RMS tilt, RMS height error for
the height step) and compares every other policy against that group's best
(:func:`compare_to_best`): a claim about learning is made against the best classical
controller of each group, not the weakest.

The goal (the residual-RL question): on the random fields (nominal and randomised plants) and on
Table E.1, RMS roll and RMS
pitch at least 20 % lower than the baseline with the interval below zero, no more falls, at
least 95 % of its distance, and flat walking and standing no worse than it by more than 5 %.
An interval over fewer than :data:`~hexapod_gym.benchmark.stats.MIN_INTERVAL_N` paired runs is
reported as not meaningful, and the goal check then says "too few fields" instead of judging.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from collections import defaultdict
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym._cluster import add_ray_address, require_ray, workers_text
from hexapod_gym._command import UsageError, require, standalone, writable_folder
from hexapod_gym._tables import markdown_table
from hexapod_gym.benchmark.report import write_report
from hexapod_gym.benchmark.runner import Job, default_workers, run_jobs
from hexapod_gym.benchmark.stats import (
    MIN_INTERVAL_N,
    Estimate,
    bootstrap_mean,
    iqm,
    relative_paired_differences,
)
from hexapod_gym.benchmark.suites import SHORT_STEP_HOLDS, Variant, expand
from hexapod_gym.envs.randomization import RANDOMIZED_PLANT_FAMILY, DomainRandomization
from hexapod_gym.policies import PolicySpec, resolve
from hexapod_gym.policies.resolver import CONTROLLER_MODES
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.registry import TABLE_E1_VARIANTS
from hexapod_gym.terrain.seeds import TEST_SEEDS, format_seeds, parse_seeds, pool_of

#: The goal of the research question.
GOAL_RMS_REDUCTION = 0.20
GOAL_DISTANCE_FRACTION = 0.95
GOAL_REGRESSION = 0.05
#: Random test fields by default: the first 50 of the test pool.
DEFAULT_TEST_FIELDS = 50
#: Random test fields walked again on domain-randomised plants, by default (the first ones).
DEFAULT_RANDOMIZED_PLANTS = 20
#: The plant family of those runs (the training recipe's, train/ppo_posture*.yml; the one
#: ``classical_robust`` is tuned on):
#: :data:`~hexapod_gym.envs.randomization.RANDOMIZED_PLANT_FAMILY`.
RANDOMIZED_PLANT = RANDOMIZED_PLANT_FAMILY


def gated_lines(specs: Iterable[PolicySpec]) -> list[str]:
    """A line for the report's header naming the trained models whose residual is gated to some
    controller modes (their ``deploy.json``): elsewhere they run their base controller."""
    gated = [f"{s.label} ({', '.join(s.residual_modes)} only)" for s in specs
             if s.kind == "trained" and s.residual_modes != CONTROLLER_MODES]
    if not gated:
        return []
    line = (f"Residuals gated by their deploy.json (the base controller, zero residual, in the "
            f"other tasks): {'; '.join(gated)}.")
    return [line, ""]


def check_plant_family(family: Mapping[str, Any] | None) -> dict[str, Any]:
    """The randomised plants' family as ``domain_randomization`` keywords: None ->
    :data:`RANDOMIZED_PLANT`; a mapping -> its terms over :class:`~hexapod_gym.envs.
    randomization.DomainRandomization`'s defaults with the field kept the variant's
    (``terrain_seed`` False). ValueError naming an unknown term, a bad range, or
    ``terrain_seed`` true (a new field per run is not the variant's field); TypeError for
    anything but a mapping."""
    if family is None:
        return dict(RANDOMIZED_PLANT)
    if not isinstance(family, Mapping):
        raise TypeError(f"the plant family must be a mapping of domain randomisation terms, "
                        f"got {type(family).__name__}")
    if family.get("terrain_seed", False):
        raise ValueError("the plant family's terrain_seed must be false: each randomised run "
                         "walks its variant's field")
    out = {**family, "terrain_seed": False}
    DomainRandomization.coerce(out)  # raises naming the bad term or range
    return out


#: Terrain groups of the report: the uneven ones (the claim) and the regression checks.
UNEVEN_GROUPS = ("random_fields", "table_e1", "random_fields_dr")
REGRESSION_GROUPS = ("flat_walk", "stand", "height_step")
#: Metrics compared per group.
WALK_METRICS = ("rms_roll_deg", "rms_pitch_deg", "max_abs_roll_deg", "max_abs_pitch_deg")
STAND_METRICS = ("rms_roll_deg", "rms_pitch_deg", "rms_height_error_mm")


def test_variants(terrain_seeds: list[int], terrain_files: list[Path] | None = None,
                  table_e1: bool = True, regressions: bool = True,
                  walk_s: float = 20.0, randomized_plants: int = 0,
                  plant_family: Mapping[str, Any] | None = None) -> list[Variant]:
    """The evaluation runs before the policy is chosen (see the module docstring); each
    variant's ``scenario`` is its terrain group. ``randomized_plants``: the first that many
    random fields once more on a domain-randomised plant (``plant_family``, the
    ``domain_randomization`` keywords; default :data:`RANDOMIZED_PLANT`; group
    ``random_fields_dr``), drawn from the variant's seed: every policy meets the same plant."""
    if randomized_plants < 0:
        raise ValueError(f"randomized_plants must be >= 0, got {randomized_plants}")
    family = check_plant_family(plant_family)
    out: list[Variant] = []
    for s in terrain_seeds:
        out.append(Variant("random_fields", f"field{s}", {
            "task": "walk_random_blocks", "terrain_seed": int(s), "episode_seconds": walk_s}))
    for s in terrain_seeds[:randomized_plants]:
        out.append(Variant("random_fields_dr", f"field{s}_dr", {
            "task": "walk_random_blocks", "terrain_seed": int(s), "episode_seconds": walk_s,
            "domain_randomization": dict(family)}, int(s)))
    for f in terrain_files or []:
        field = BlockField.from_csv(f)
        out.append(Variant("random_fields", f"file_{Path(f).stem}", {
            "task": "walk_table_e1", "terrain": field, "episode_seconds": walk_s}))
    if table_e1:
        base = expand("full", ["walk_table_e1"])  # forward and backward from three starts
        out += [dataclasses.replace(v, scenario="table_e1") for v in base]
        forward = [v for v in base if v.label.startswith("fwd")]
        for terrain in TABLE_E1_VARIANTS:
            out += [Variant("table_e1", f"{terrain.removeprefix('table_e1_')}_{v.label}",
                            {**v.env_kwargs, "terrain": terrain}, v.seed) for v in forward]
    if regressions:
        out.append(Variant("flat_walk", "fwd", {"task": "walk_flat", "episode_seconds": walk_s}))
        out.append(Variant("stand", "", {"task": "stand", "episode_seconds": 10.0}))
        out.append(Variant("height_step", "", {"task": "height_step", "episode_seconds": 20.0,
                                               "task_options": SHORT_STEP_HOLDS}))
    return out


def _by_variant(results: list[dict[str, Any]]) -> dict[str, dict[tuple[str, str], dict]]:
    """policy -> (group, variant) -> row."""
    out: dict[str, dict[tuple[str, str], dict]] = defaultdict(dict)
    for r in results:
        row = r["row"]
        out[row["policy"]][(row["scenario"], row["variant"])] = row
    return out


def paired(results: list[dict[str, Any]], policy: str, baseline: str, group: str,
           metric: str) -> np.ndarray:
    """Relative paired differences policy / baseline - 1 of ``metric`` over the variants of
    ``group`` that both ran (variants where the baseline's value is 0 are left out)."""
    rows = _by_variant(results)
    keys = sorted(k for k in rows.get(policy, {}) if k[0] == group and k in rows.get(baseline, {}))
    p = [rows[policy][k][metric] for k in keys]
    b = [rows[baseline][k][metric] for k in keys]
    keep = [i for i, v in enumerate(b) if v > 0]
    return relative_paired_differences([p[i] for i in keep], [b[i] for i in keep])


Baseline = str | dict[str, str]
"""A policy label, or per terrain group the label to compare against (:func:`best_references`)."""


def _base(baseline: Baseline, group: str) -> str | None:
    return baseline if isinstance(baseline, str) else baseline.get(group)


#: The metrics the best reference of a group is chosen by (the lowest mean over its runs).
BEST_BY: dict[str, tuple[str, ...]] = {
    **{g: ("rms_roll_deg", "rms_pitch_deg") for g in (*UNEVEN_GROUPS, "flat_walk", "stand")},
    "height_step": ("rms_height_error_mm",)}


def best_references(results: list[dict[str, Any]], references: list[str]) -> dict[str, str]:
    """Per terrain group that ran: the reference of ``references`` with the lowest mean over
    the group's runs of the mean of its :data:`BEST_BY` metrics (a tie: the first given)."""
    out = {}
    groups = {r["row"]["scenario"] for r in results}
    for group in [g for g in (*UNEVEN_GROUPS, *REGRESSION_GROUPS) if g in groups]:
        scores = {}
        for ref in references:
            rows = _group_rows(results, ref, group)
            if rows:
                scores[ref] = float(np.mean([np.mean([r[m] for m in BEST_BY[group]])
                                             for r in rows]))
        if scores:
            out[group] = min(scores, key=lambda k: (scores[k], references.index(k)))
    return out


def compare_to_best(results: list[dict[str, Any]], policy: str,
                    best: dict[str, str]) -> dict[str, Any]:
    """:func:`compare_policy` of ``policy`` against each group's best reference (``best``,
    :func:`best_references`); each group's entry names its ``reference``. A group whose best
    is ``policy`` itself is left out."""
    by_ref = {ref: compare_policy(results, policy, ref) for ref in set(best.values())
              if ref != policy}
    return {group: {**by_ref[ref][group], "reference": ref} for group, ref in best.items()
            if ref != policy and group in by_ref[ref]}


def _group_rows(results, policy: str, group: str) -> list[dict]:
    return [r["row"] for r in results if r["row"]["policy"] == policy
            and r["row"]["scenario"] == group]


def compare_policy(results: list[dict[str, Any]], policy: str, baseline: str) -> dict[str, Any]:
    """Every group's paired estimates, falls and distance of ``policy`` against ``baseline``."""
    out: dict[str, Any] = {}
    groups = {r["row"]["scenario"] for r in results}
    for group in [g for g in (*UNEVEN_GROUPS, *REGRESSION_GROUPS) if g in groups]:
        metrics = WALK_METRICS if group in (*UNEVEN_GROUPS, "flat_walk") else STAND_METRICS
        est = {}
        for m in metrics:
            d = paired(results, policy, baseline, group, m)
            if d.size:
                est[m] = bootstrap_mean(d)
        pol, base = _group_rows(results, policy, group), _group_rows(results, baseline, group)
        dist_b = sum(r.get("walked_m", 0.0) for r in base)
        out[group] = {
            "estimates": est,
            "falls": int(sum(r.get("fell", 0.0) for r in pol)),
            "baseline_falls": int(sum(r.get("fell", 0.0) for r in base)),
            "distance_fraction": (sum(r.get("walked_m", 0.0) for r in pol) / dist_b
                                  if dist_b > 0 else float("nan")),
            "runs": len(pol),
        }
    return out


def _too_few(group: str, n: int) -> str:
    return (f"too few fields: {group} has {n} paired run(s), fewer than {MIN_INTERVAL_N}, so its "
            f"95 % interval is not meaningful")


def goal_verdict(ok: bool | None) -> str:
    """The report's word for a goal check: yes, no, or too few fields (None)."""
    return "too few fields" if ok is None else ("yes" if ok else "no")


def goal_met(comparison: dict[str, Any]) -> tuple[bool | None, list[str]]:
    """Whether the comparison meets the goal (module docstring), and what fails. None (with
    the reason first in the list) when an uneven group has fewer than
    :data:`~hexapod_gym.benchmark.stats.MIN_INTERVAL_N` paired runs: its interval, on which the
    goal rests, is not meaningful, so the goal is neither met nor missed."""
    why: list[str] = []
    few: dict[str, int] = {}  # group -> paired runs, where too few
    for group in UNEVEN_GROUPS:
        c = comparison.get(group)
        if c is None:
            continue
        for m in ("rms_roll_deg", "rms_pitch_deg"):
            e: Estimate | None = c["estimates"].get(m)
            if e is not None and not e.interval_meaningful:
                few[group] = e.n
                continue
            if e is None or e.mean > -GOAL_RMS_REDUCTION or not e.below_zero:
                why.append(f"{group} {m} {e.percent() if e else 'n/a'} (goal <= -20 %, CI < 0)")
        if c["falls"] > c["baseline_falls"]:
            why.append(f"{group} falls {c['falls']} > {c['baseline_falls']}")
        if not c["distance_fraction"] >= GOAL_DISTANCE_FRACTION:
            why.append(f"{group} distance {100 * c['distance_fraction']:.1f} % < 95 %")
    for group in REGRESSION_GROUPS:
        c = comparison.get(group)
        if c is None:
            continue
        for m, e in c["estimates"].items():
            if m.startswith("rms") and e.mean > GOAL_REGRESSION:
                why.append(f"{group} {m} {e.percent_cell()} (regression > 5 %)")
    if few:
        return None, [_too_few(g, n) for g, n in few.items()] + why
    return not why, why


def comparison_markdown(name: str, baseline: str, comparison: dict[str, Any]) -> list[str]:
    """One table per policy: groups x metrics, mean relative change [95 % CI]."""
    rows = []
    for group, c in comparison.items():
        cells = [c["estimates"][m].percent_cell() if m in c["estimates"] else "-"
                 for m in (*WALK_METRICS, "rms_height_error_mm")]
        dist = c["distance_fraction"]
        rows.append([group, *([c["reference"]] if "reference" in c else []), c["runs"], *cells,
                     f"{c['falls']} / {c['baseline_falls']}",
                     f"{100 * dist:.1f} %" if np.isfinite(dist) else "-"])
    per_group = any("reference" in c for c in comparison.values())
    lines = [f"### {name} vs {baseline}", "", markdown_table(
        ["group", *(["reference"] if per_group else []), "runs", "RMS roll", "RMS pitch",
         "max roll", "max pitch", "RMS height err", "falls (policy / baseline)", "distance"],
        rows)]
    ok, why = goal_met(comparison)
    lines += ["", f"Goal met: **{goal_verdict(ok)}**" + ("" if ok else " - " + "; ".join(why)),
              ""]
    return lines


def seed_group_markdown(name: str, members: list[str], baseline: Baseline,
                        results: list[dict[str, Any]], label: str | None = None) -> list[str]:
    """Across training seeds: per-seed mean relative change, their mean and IQM, and the
    interval of all seeds' paired differences pooled (``baseline`` one label, or one per
    group; ``label`` names it in the heading, default the baseline)."""
    rows = []
    for group in UNEVEN_GROUPS:
        ref = _base(baseline, group)
        if ref is None:
            continue
        for m in ("rms_roll_deg", "rms_pitch_deg"):
            per = [paired(results, s, ref, group, m) for s in members]
            per = [d for d in per if d.size]
            if not per:
                continue
            means = [float(d.mean()) for d in per]
            pooled = bootstrap_mean(np.concatenate(per))
            fields = min(d.size for d in per)
            rows.append([group, m, ", ".join(f"{100 * x:+.1f} %" for x in means),
                         f"{100 * np.mean(means):+.1f} %", f"{100 * iqm(means):+.1f} %",
                         pooled.percent() if fields >= MIN_INTERVAL_N else
                         f"{100 * pooled.mean:+.1f} % ({fields} field(s), no CI)"])
    lines = [f"### {name}: {len(members)} training seeds vs {label or baseline}", "",
             markdown_table(["group", "metric", "per seed", "mean", "IQM", "pooled [95 % CI]"], rows)]
    ok, why = group_goal_met(results, members, baseline)
    return lines + ["", f"Goal met across the {len(members)} seeds (seed-mean RMS roll and pitch "
                    f"<= -20 % with the pooled CI < 0; each seed: no more falls, >= 95 % of the "
                    f"distance, no regression > 5 %): **{goal_verdict(ok)}**"
                    + ("" if ok else " - " + "; ".join(why)), ""]


def group_goal_met(results: list[dict[str, Any]], members: list[str],
                   baseline: Baseline) -> tuple[bool | None, list[str]]:
    """The goal for training seeds of one configuration: on every uneven group the mean over
    seeds of each seed's mean RMS roll / pitch change is <= -20 % and the bootstrap interval of
    all seeds' paired differences pooled lies below zero; falls, distance and the regression
    checks as :func:`goal_met` for each seed. None when a group has fewer than
    :data:`~hexapod_gym.benchmark.stats.MIN_INTERVAL_N` fields (pooling the seeds pools runs
    on the same fields: it adds no fields)."""
    why: list[str] = []
    few: dict[str, int] = {}  # group -> fields, where too few
    groups = {r["row"]["scenario"] for r in results}
    for group in [g for g in UNEVEN_GROUPS if g in groups and _base(baseline, g)]:
        ref = _base(baseline, group)
        for m in ("rms_roll_deg", "rms_pitch_deg"):
            per = [d for d in (paired(results, s, ref, group, m) for s in members) if d.size]
            if not per:
                continue
            fields = min(d.size for d in per)
            if fields < MIN_INTERVAL_N:
                few[group] = fields
                continue
            mean = float(np.mean([d.mean() for d in per]))
            pooled = bootstrap_mean(np.concatenate(per))
            if mean > -GOAL_RMS_REDUCTION or not pooled.below_zero:
                why.append(f"{group} {m} seed mean {100 * mean:+.1f} %, pooled {pooled.percent()}")
    for s in members:
        _, member_why = goal_met(compare_policy(results, s, baseline) if isinstance(baseline, str)
                                 else compare_to_best(results, s, baseline))
        why += [f"{s}: {w}" for w in member_why
                if "goal <= -20 %" not in w and not w.startswith("too few fields")]
    if few:
        return None, [_too_few(g, n) for g, n in few.items()] + why
    return not why, why


def plot_learning_curves(specs: list[PolicySpec], out: Path) -> list[Path]:
    """Mean validation return vs timesteps (EvalCallback's log) of each trained model, one
    figure with every model that has one (the seeds of a group side by side)."""
    from hexapod_gym.rl.training import learning_curve

    curves = []
    for spec in specs:
        if spec.kind != "trained" or spec.path is None:
            continue
        try:
            curves.append((spec.label, *learning_curve(spec.path)))
        except FileNotFoundError:
            continue
    if not curves:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, steps, mean, std in curves:
        ax.plot(steps, mean, marker="o", ms=3, label=label)
        ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
    ax.set_xlabel("policy steps")
    ax.set_ylabel("mean return on the validation pool")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "learning_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return [path]


def plot_training_curves(specs: list[PolicySpec], out: Path,
                         window: int = 10) -> list[Path]:
    """The posture of the training episodes (TensorBoard's ``posture/rms_roll_deg`` and
    ``posture/rms_pitch_deg``, kept by ``hexapod_gym.rl.ship`` in ``eval/training_curves.json``)
    vs timesteps for every trained model that has them, a running mean over ``window`` logged
    points; the training plants are domain-randomised and the policy explores, so the levels are
    not the test set's - the trend is what it shows. Models trained on a task mixture get a
    second figure, ``training_curves_groups.png``, each group's curves side by side."""
    from hexapod_gym.rl.ship import TRAINING_CURVES

    found = []
    for spec in specs:
        if spec.kind != "trained" or spec.path is None:
            continue
        f = spec.path / "eval" / TRAINING_CURVES
        if f.is_file():
            found.append((spec.label, json.loads(f.read_text())))
    if not found:
        return []
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tags = ("posture/rms_roll_deg", "posture/rms_pitch_deg", "reward_terms/tilt")
    fig, axes = plt.subplots(1, len(tags), figsize=(4.2 * len(tags), 3.6))
    for ax, tag in zip(axes, tags):
        for label, curves in found:
            pts = np.asarray(curves.get(tag, []), dtype=float)
            if len(pts) == 0:
                continue
            k = max(1, min(window, len(pts)))
            smooth = np.convolve(pts[:, 1], np.ones(k) / k, mode="valid")
            ax.plot(pts[k - 1:, 0], smooth, label=label)
        ax.set_title(tag, fontsize=9)
        ax.set_xlabel("policy steps")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    path = out / "training_curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    paths = [path]
    # a task mixture's models: the same per group (hexapod_gym.rl.curves)
    from hexapod_gym.rl.curves import group_curves, plot_group_curves

    by_group = {label: group_curves(curves) for label, curves in found}
    if any(len(g) > 1 for g in by_group.values()):
        paths.append(plot_group_curves(by_group, out / "training_curves_groups.png", window))
    return paths


def _as_json(comparison: dict[str, Any]) -> dict[str, Any]:
    return {g: {**c, "estimates": {m: dataclasses.asdict(e) for m, e in c["estimates"].items()}}
            for g, c in comparison.items()}


def build_parser() -> argparse.ArgumentParser:
    """The standalone parser (``python -m hexapod_gym.benchmark.evaluate``)."""
    ap = argparse.ArgumentParser(prog="hexapod-gym evaluate", description=__doc__.splitlines()[0])
    add_arguments(ap)
    return ap


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym evaluate``."""
    ap.add_argument("--policies", nargs="*", default=[],
                    help="models (folders, zips, baselines/ names) or built-in policies")
    ap.add_argument("--groups", nargs="*", default=[], metavar="NAME=PATH,PATH,...",
                    help="training seeds of one configuration, reported together")
    ap.add_argument("--baseline", default="classical", help="what every policy is compared to")
    ap.add_argument("--reference", nargs="+", default=None, metavar="POLICY",
                    help="references every policy is compared to, each in its own tables "
                         "(e.g. classical classical_tuned: the learned residuals against the "
                         "dissertation's and the tuned gains); the first is the baseline of the "
                         "goal check (default: --baseline alone)")
    ap.add_argument("--terrain-seeds", default=None,
                    help=f"random test fields, e.g. 20000-20049 (default: the first "
                         f"{DEFAULT_TEST_FIELDS} of the test pool)")
    ap.add_argument("--terrain-files", nargs="*", type=Path, default=[],
                    help="block fields as CSV grids of heights [cm]")
    ap.add_argument("--allow-non-test-seeds", action="store_true",
                    help="accept seeds of the training or validation pool (then no test)")
    ap.add_argument("--no-table-e1", action="store_true", help="leave out Table E.1")
    ap.add_argument("--no-regressions", action="store_true",
                    help="leave out flat walking, standing and the height step test")
    ap.add_argument("--randomized-plants", type=int, default=DEFAULT_RANDOMIZED_PLANTS,
                    metavar="N", help="walk the first N random fields once more on domain-"
                    "randomised plants (group random_fields_dr; 0: none)")
    ap.add_argument("--plant-family", default=None, metavar="JSON",
                    help="the randomised plants' family as a JSON object of domain "
                         "randomisation terms, e.g. '{\"command_latency_steps\": [0, 3]}' "
                         "(default: RANDOMIZED_PLANT_FAMILY, the training recipes')")
    ap.add_argument("--walk-seconds", type=float, default=20.0, help="length of each walk [s]")
    ap.add_argument("--backend", choices=("sim", "mujoco"), default="sim",
                    help="engine of every run: sim (PyBullet, where the models train) or mujoco "
                         "(a policy trained in one engine tested in the other)")
    ap.add_argument("--out", type=Path, default=Path("results") / "evaluation",
                    help="folder of report.md, evaluation.json, runs and plots "
                         "(default results/evaluation)")
    ap.add_argument("--workers", type=int, default=None,
                    help="processes (default: all cores)")
    add_ray_address(ap, "runs")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bar (drawn only when stderr is a terminal; otherwise a "
                         "line every 10 %%)")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.benchmark.evaluate``: the same as ``hexapod-gym evaluate``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym evaluate",
                      description=__doc__.splitlines()[0])


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym evaluate``: run the test set, write the report, print the verdicts."""
    try:
        seeds = (list(TEST_SEEDS[:DEFAULT_TEST_FIELDS]) if args.terrain_seeds is None
                 else parse_seeds(args.terrain_seeds))
    except (TypeError, ValueError) as exc:
        raise UsageError(f"--terrain-seeds: {exc}")
    leaked = [s for s in seeds if pool_of(s) in ("train", "validation")]
    if leaked and not args.allow_non_test_seeds:
        raise UsageError(f"--terrain-seeds {format_seeds(leaked)} lie in the "
                 f"{' and '.join(sorted({pool_of(s) for s in leaked}))} pool: a model was "
                 "trained or selected on them (pass --allow-non-test-seeds to run anyway)")
    if not args.walk_seconds > 0:
        raise UsageError(f"--walk-seconds must be > 0, got {args.walk_seconds}")
    if args.randomized_plants < 0:
        raise UsageError(f"--randomized-plants must be >= 0, got {args.randomized_plants}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    try:
        family = check_plant_family(None if args.plant_family is None
                                    else json.loads(args.plant_family))
    except (json.JSONDecodeError, TypeError, ValueError) as exc:
        raise UsageError(f"--plant-family: {exc}") from None
    try:
        specs: dict[str, PolicySpec] = {}
        references = [args.baseline] if args.reference is None else list(args.reference)
        for name in ["uncompensated", "classical", *references, *args.policies]:
            spec = resolve(name)
            specs.setdefault(spec.label, spec)
        groups: dict[str, list[str]] = {}
        for g in args.groups:
            gname, sep, paths = g.partition("=")
            if not sep or not gname or not paths:
                raise UsageError(f"--groups takes NAME=PATH,PATH,..., got {g!r}")
            members = []
            for i, path in enumerate(paths.split(",")):
                spec = dataclasses.replace(resolve(path), label=f"{gname}#{i}")
                specs[spec.label] = spec
                members.append(spec.label)
            groups[gname] = members
        variants = test_variants(seeds, args.terrain_files, not args.no_table_e1,
                                 not args.no_regressions, args.walk_seconds,
                                 args.randomized_plants, family)
        if args.backend != "sim":
            variants = [dataclasses.replace(v, env_kwargs={**v.env_kwargs,
                                                           "backend": args.backend})
                        for v in variants]
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(str(exc)) from None
    require("matplotlib", *(["mujoco"] if args.backend == "mujoco" else []))
    require_ray(args.ray_address)
    writable_folder(args.out)
    ref_labels = list(dict.fromkeys(resolve(r).label for r in references))
    baseline = ref_labels[0]
    jobs = [Job(s, v) for v in variants for s in specs.values()]
    workers = args.workers or default_workers()
    where = workers_text(workers, args.ray_address)
    print(f"evaluate: {len(variants)} variants x {len(specs)} policies = {len(jobs)} runs on "
          f"{where}; random fields {format_seeds(seeds) if seeds else 'none'}",
          flush=True)
    t0 = time.perf_counter()
    results = run_jobs(jobs, workers=workers, ray_address=args.ray_address,
                       progress=not args.no_progress, label="evaluate")
    wall = time.perf_counter() - t0
    compared = [s for s in specs if s != baseline]
    comparisons = {name: compare_policy(results, name, baseline) for name in compared}
    body = []
    for name in compared:
        body += comparison_markdown(name, baseline, comparisons[name])
    for gname, members in groups.items():
        body += seed_group_markdown(gname, members, baseline, results)
    # Further references (--reference): every other policy against each, in its own tables.
    extra: dict[str, dict[str, Any]] = {}
    for ref in ref_labels[1:]:
        body += [f"## Against {ref}", ""]
        extra[ref] = {}
        for name in [s for s in specs if s != ref]:
            extra[ref][name] = compare_policy(results, name, ref)
            body += comparison_markdown(name, ref, extra[ref][name])
        for gname, members in groups.items():
            body += seed_group_markdown(gname, members, ref, results)
    best: dict[str, str] = {}
    to_best: dict[str, dict[str, Any]] = {}
    if len(ref_labels) > 1:
        best = best_references(results, ref_labels)
        body += ["## Against the best reference of each group", "",
                 "The reference with the lowest mean RMS roll and pitch of each group (the "
                 "height step: RMS height error) over " + ", ".join(ref_labels) + ":", "",
                 markdown_table(["group", "best reference"], [[g, r] for g, r in best.items()]),
                 ""]
        for name in [s for s in specs if s not in ref_labels and s != "uncompensated"]:
            to_best[name] = compare_to_best(results, name, best)
            body += comparison_markdown(name, "the best reference", to_best[name])
        for gname, members in groups.items():
            body += seed_group_markdown(gname, members, best, results, "the best reference")
    curves = plot_learning_curves(list(specs.values()), args.out)
    if curves:
        body += ["## Learning curves (validation pool)", "",
                 *[f"![{p.stem}]({p.name})" for p in curves], ""]
    train_curves = plot_training_curves(list(specs.values()), args.out)
    if train_curves:
        body += ["## Training episodes (domain-randomised training pool, exploring policy)", "",
                 *[f"![{p.stem}]({p.name})" for p in train_curves], ""]
    header = "\n".join([
        "# Evaluation on the test set" if not leaked else
        "# Evaluation off the test set (fields of the training or validation pool)", "",
        (f"{len(jobs)} runs in {wall:.0f} s wall on {where}, engine "
        f"{'PyBullet' if args.backend == 'sim' else args.backend}. Random fields: "
        f"{format_seeds(seeds) if seeds else 'none'} ({'test pool' if not leaked else 'NOT all test'}); "
        f"files: {', '.join(str(f) for f in args.terrain_files) or 'none'}; Table E.1 and its "
        f"variants: {'no' if args.no_table_e1 else 'yes'}; randomised plants: "
        f"{args.randomized_plants} from {json.dumps(family)}. Each cell: mean relative change of "
        f"the paired runs against {baseline} with its 95 % bootstrap interval"
        + (f" (and against {', '.join(ref_labels[1:])} below)" if extra else "") + "; "
        f"over fewer than {MIN_INTERVAL_N} paired runs the interval is not meaningful (the "
        f"percentile bootstrap of so few values is little more than the values themselves and "
        f"covers the true mean far less often than 95 %: hexapod_gym.benchmark.stats."
        f"MIN_INTERVAL_N), so such a cell gives the mean and n only, and the goal check says "
        f"'too few fields'."), "", *gated_lines(specs.values()),
        "## Paired comparisons", "", *body,
    ])
    report = write_report(results, args.out, header)
    (args.out / "evaluation.json").write_text(json.dumps({
        "baseline": baseline, "terrain_seeds": seeds, "wall_s": wall, "backend": args.backend,
        "groups": groups, "comparisons": {n: _as_json(c) for n, c in comparisons.items()},
        **({"references": {ref: {n: _as_json(c) for n, c in by.items()}
                           for ref, by in extra.items()}} if extra else {}),
        **({"best_references": best,
            "against_best": {n: _as_json(c) for n, c in to_best.items()}} if best else {}),
    }, indent=1, default=float) + "\n")
    print("\n".join(body))
    print(f"report: {report} ({wall:.0f} s wall)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
