"""Run every scenario in both modes and compare the simulation with the dissertation.

    python -m hexapod_gym.scenarios.report [--quick] [--seed 0] [--out results] [--jobs 2]

Prints the sim-vs-dissertation table (:mod:`hexapod_gym.scenarios.dissertation`) and writes
``<out>/report.md`` with that table, each scenario's metrics table and saturation findings,
and links to the posture-vs-time plots, which go to ``<out>/report_files/`` together with the
per-scenario CSV/JSON/npz files. ``--quick`` shortens every scenario (fewer/shorter steps, one
rock arrangement, shorter walks) for a smoke run; its verdicts are not the real ones.
Runs go to at most two worker processes (the project machines have two shared cores).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from hexapod_gym._tables import markdown_table
from hexapod_gym.episode.experiments import (
    DEFAULT_CONTROL_PERIOD_S,
    EXPERIMENTS,
    experiment_names,
    get_experiment,
)
from hexapod_gym.episode.options import parse_assignments
from hexapod_gym.scenarios.dissertation import comparison_rows, loop_rate_rows, rows_markdown
from hexapod_gym.scenarios.runner import MAX_JOBS, RunRequest, plan_runs, run_many

#: Options of the quick report, per scenario (merged over the variants' own).
QUICK_OPTIONS: dict[str, dict[str, Any]] = {
    "height_step": {"hold_s": 3.0, "max_offset": 0.025},
    "roll_step": {"hold_s": 3.0, "max_offset": 0.09},
    "pitch_step": {"hold_s": 3.0, "max_offset": 0.09},
    "rocks": {"duration_s": 6.0},
    "rocks_height_step": {"hold_s": 3.0},
    "balance_board": {"rest_s": 0.5},
    "walk_flat": {"walk_s": 8.0, "pause_s": 2.0, "tail_s": 2.0},
    "walk_table_e1": {"pause_s": 1.0, "tail_s": 1.0, "lead_s": 1.0},
    "walk_random_blocks": {"pause_s": 1.0, "tail_s": 1.0, "lead_s": 1.0,
                           "directions": "forward"},
}
#: Variants kept by the quick report (None = all).
QUICK_VARIANTS: dict[str, int | None] = {"rocks": 1, "walk_random_blocks": 1}
#: Servo-loop sensitivity runs (§6.1.4.2: the standing loop ran at up to 500 Hz, the default
#: here is 100 Hz): scenario, extra options, modes.
LOOP_PERIODS_S = (0.004, 0.002)
LOOP_RUNS: tuple[tuple[str, dict[str, Any], str], ...] = (
    ("rocks", {"control_period_s": LOOP_PERIODS_S[0]}, "both"),
    *(("height_step", {"control_period_s": period}, "compensated") for period in LOOP_PERIODS_S),
    # the real software's loop (control.hexapod_ros_loop)
    ("height_step", {"servo_loop": "hexapod_ros"}, "compensated"),
    ("walk_flat", {"servo_loop": "hexapod_ros"}, "both"),
    ("walk_table_e1", {"servo_loop": "hexapod_ros"}, "both"),
)
#: Height-step error budget at the lowest setpoint (:mod:`hexapod_gym.scenarios.force_budget`): servo
#: loop period [s] and foot friction (0 = frictionless reference) of each line.
BUDGET_RUNS: tuple[tuple[float, float], ...] = ((0.01, 1.0), (0.002, 1.0), (0.01, 0.0))
#: The lowest height setpoint of the step test (§6.2.1: 12.3 cm - 4.5 cm) [m].
BUDGET_HEIGHT_M = 0.078


#: ``--beyond``: the dissertation's criteria re-judged on what §8.3 recommends (issue 18), per
#: group of runs: (scenario, extra options). The general distribution on the tripod must keep
#: every walking criterion of the dissertation's distribution; the phase gaits use the general
#: distribution over their 4-5 stance legs; the force sources replace the 3-axis sensors.
BEYOND_GROUPS: dict[str, tuple[tuple[str, dict[str, Any]], ...]] = {
    "tripod, general distribution": tuple(
        (n, {"distribution": "general"}) for n in ("walk_flat", "walk_table_e1",
                                                   "walk_random_blocks")),
    **{f"{gait} gait (general distribution)": (
        ("walk_table_e1", {"gait": gait, "distribution": "general"}),)
       for gait in ("ripple", "tetrapod", "wave")},
    **{f"force source {source}": tuple(
        (n, {"force_source": source}) for n in ("height_step", "roll_step", "pitch_step",
                                                "walk_table_e1"))
       for source in ("sensor_z", "estimated_load", "estimated_position")},
}


def beyond_requests(seed: int = 0, quick: bool = False) -> dict[str, list[RunRequest]]:
    """The runs of each :data:`BEYOND_GROUPS` group (both modes, every variant)."""
    out: dict[str, list[RunRequest]] = {}
    for group, runs in BEYOND_GROUPS.items():
        reqs: list[RunRequest] = []
        for name, extra in runs:
            opts = {**(QUICK_OPTIONS.get(name, {}) if quick else {}), **extra}
            planned = plan_runs(name, "both", seed, opts)
            keep = QUICK_VARIANTS.get(name) if quick else None
            reqs += planned[: 2 * keep] if keep is not None else planned
        out[group] = reqs
    return out


def beyond_markdown(groups: dict[str, list[Any]], reference: list[Any]) -> str:
    """Per group: the dissertation criteria of its scenarios against the same criteria of the
    reference (default) runs - verdict counts and every criterion whose verdict changed."""
    ref_rows = {(r.scenario, r.metric): r for r in comparison_rows(reference)}
    lines = ["## Beyond the dissertation: its criteria on §8.3's recommendations", "",
             ("Each group re-runs some scenarios with one recommendation of §8.3 switched on "
             "(`--beyond`); the criteria are the dissertation's, judged as in the table above. "
             "`kept` counts criteria with the default's verdict."), ""]
    table, details = [], []
    for group, results in groups.items():
        rows = [r for r in comparison_rows(results) if r.verdict in ("PASS", "FAIL")]
        n_pass = sum(r.verdict == "PASS" for r in rows)
        same = [r for r in rows if (r.scenario, r.metric) in ref_rows
                and ref_rows[(r.scenario, r.metric)].verdict == r.verdict]
        changed = [r for r in rows if (r.scenario, r.metric) in ref_rows
                   and ref_rows[(r.scenario, r.metric)].verdict != r.verdict]
        table.append([group, len(results), f"{n_pass} / {len(rows) - n_pass}",
                      f"{len(same)} / {len(rows)}",
                      "; ".join(f"{r.scenario} {r.metric}: {ref_rows[(r.scenario, r.metric)].verdict}"
                                f" -> {r.verdict}" for r in changed) or "-"])
        details.append(f"### {group}\n\n" + rows_markdown(comparison_rows(results)))
    lines.append(markdown_table(["group", "runs", "criteria PASS / FAIL",
                                 "kept the default's verdict", "changed"], table))
    return "\n".join(lines) + "\n\n" + "\n\n".join(details) + "\n"


def report_requests(seed: int = 0, quick: bool = False,
                    names: list[str] | None = None,
                    options: dict[str, Any] | None = None) -> list[RunRequest]:
    """Every run of the report, longest first (for the worker pool). ``options``: scenario
    options given to every run (e.g. ``plant`` or ``force_loop_scales``: the criteria judged
    on a candidate plant, issue 29), over the quick forms' own."""
    reqs: list[RunRequest] = []
    for name in names or experiment_names(reproduced_only=True):
        opts = {**(QUICK_OPTIONS.get(name, {}) if quick else {}), **(options or {})}
        runs = plan_runs(name, "both", seed, opts)
        keep = QUICK_VARIANTS.get(name) if quick else None
        if keep is not None:
            runs = runs[: 2 * keep]
        reqs += runs
    for name, extra, modes in LOOP_RUNS:
        if names and name not in names:
            continue
        opts = {**(QUICK_OPTIONS.get(name, {}) if quick else {}), **(options or {}), **extra}
        if name == "rocks":
            opts["rock_seed"] = seed
        reqs += plan_runs(name, modes, seed, opts, all_variants=False)
    order = list(EXPERIMENTS)
    return sorted(reqs, key=lambda r: (_expected_s(r), -order.index(r.name)), reverse=True)


def _expected_s(r: RunRequest) -> float:
    from hexapod_gym.episode.experiments import plan

    return plan(r.name, r.seed, **r.options)[2].duration_s


def error_budget_markdown(quick: bool = False, seed: int = 0) -> str:
    """The height-step error budget section: where the steady-state error at the lowest
    setpoint comes from (:func:`hexapod_gym.scenarios.force_budget.hold_height`)."""
    from hexapod_gym.robot.ax12 import AX12AParams
    from hexapod_gym.scenarios.force_budget import HEADER, hold_height, table_row
    from hexapod_gym.terrain.base import DEFAULT_GROUND_FRICTION

    hold_s = 2.0 if quick else 5.0
    slope = AX12AParams().compliance_slope_ticks
    lines = [table_row(period, friction, slope,
                       hold_height(BUDGET_HEIGHT_M, period, friction, slope, hold_s=hold_s,
                                   seed=seed))
             for period, friction in BUDGET_RUNS]
    return (
        f"## Height-step error budget at h_d = {1e3 * BUDGET_HEIGHT_M:.0f} mm\n\n"
        "Without an integral term (eq 6.14-6.15) the steady-state height error is "
        "(f_s - sum of sensor-z forces) / K_z: each newton the sensors miss of the weight costs "
        "0.67 mm. Compensated standing, 3 s at 123 mm, then h_d stepped straight to "
        f"{1e3 * BUDGET_HEIGHT_M:.0f} mm and held {hold_s:g} s; means over the last second "
        "(`python -m hexapod_gym.scenarios.force_budget`). 'Lost to tilt': vertical load the tilted "
        "sensor axes miss (§6.3.1.1); 'lost to horizontal forces': leg-against-leg forces that "
        f"foot friction (x the ground's {DEFAULT_GROUND_FRICTION:g}) locks in, projected onto the "
        "tilted axes (negative: they add to the reading). With friction the 100 Hz loop's "
        "tripod chatter keeps the time means off the static law. Friction 0 is a "
        "frictionless reference. The height above the floor exceeds the estimate by the foot "
        "dome's rolling: the contact sits r (1 - cos tilt) below the tibia tip the kinematics "
        "(and the scenarios' ground truth) use.\n\n" + markdown_table(HEADER, lines) + "\n")


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(prog="python -m hexapod_gym.scenarios.report",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short smoke version of every scenario")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--jobs", type=int, default=MAX_JOBS, help=f"worker processes (1..{MAX_JOBS})")
    ap.add_argument("--only", nargs="+", default=None, metavar="NAME",
                    help="run only these scenarios")
    ap.add_argument("--quiet", action="store_true", help="no progress lines")
    ap.add_argument("-o", "--opt", action="append", default=[], metavar="KEY=VALUE",
                    help="scenario option for every run, repeatable (e.g. force_loop_scales="
                         "'{\"standing_k_p\": 0.25}' or plant='{...}': the criteria on a "
                         "candidate plant)")
    ap.add_argument("--beyond", action="store_true",
                    help="also re-judge the criteria with §8.3's recommendations: the general "
                         "distribution on the tripod, the phase gaits, the force sources")
    args = ap.parse_args(argv)
    try:
        for n in args.only or []:
            get_experiment(n)
        if args.opt and args.beyond:
            raise ValueError("--opt with --beyond: judge a candidate plant without --beyond")
        reqs = report_requests(args.seed, args.quick, args.only,
                               parse_assignments(args.opt))
        if not 1 <= args.jobs <= MAX_JOBS:
            raise ValueError(f"--jobs must be in 1..{MAX_JOBS}, got {args.jobs}")
    except ValueError as exc:
        ap.error(str(exc))
    cmd = "python -m hexapod_gym.scenarios.report" + (" " + " ".join(argv) if argv else (
        " " + " ".join(sys.argv[1:]) if sys.argv[1:] else ""))
    print(f"{len(reqs)} runs, {args.jobs} job(s)", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    results = run_many(reqs, jobs=args.jobs, progress=not args.quiet)
    beyond = {}
    if args.beyond:
        groups = beyond_requests(args.seed, args.quick)
        flat = [r for g in groups.values() for r in g]
        print(f"--beyond: {len(flat)} more runs", file=sys.stderr, flush=True)
        done = iter(run_many(flat, jobs=args.jobs, progress=not args.quiet))
        beyond = {g: [next(done) for _ in rs] for g, rs in groups.items()}
    wall_runs = time.perf_counter() - t0

    from hexapod_gym.scenarios.output import fmt, markdown_table, results_markdown, write_outputs
    from hexapod_gym.scenarios.plot import plot_results

    files = args.out / "report_files"
    sections = []
    for name in EXPERIMENTS:
        rs = sorted((r for r in results if r.name == name), key=lambda r: (r.variant, r.mode))
        if not rs:
            continue
        write_outputs(rs, files, name)
        pngs = plot_results(rs, files, name)
        text = results_markdown(rs, f"{get_experiment(name).title} ({get_experiment(name).section})")
        text += "\n" + "\n".join(f"![{p.stem}](report_files/{p.name})" for p in pngs) + "\n"
        sections.append(text)
    rows = comparison_rows(results)
    table = rows_markdown(rows)
    loop_rows = loop_rate_rows(results)
    if loop_rows:
        sections.insert(0, (
            f"## Servo-loop period sensitivity (instead of {1e3 * DEFAULT_CONTROL_PERIOD_S:g} ms)"
            "\n\nThe dissertation's standing force loop ran in the hexapod_ros main loop, "
            "'considerably faster than 50 Hz, in general', up to 500 Hz (§6.1.4.2), blocked while "
            "the servo driver interpolated one tick per write; the default servo loop here is a "
            "fixed 100 Hz with that interpolation as a 550 ticks/s slew limit. 'hexapod_ros' runs "
            "that blocking loop itself (`-o servo_loop=hexapod_ros`, "
            "`hexapod_gym.control.hexapod_ros_loop`): the controller integrates over each "
            "iteration's Δt_k and the gait advances one iteration per pass. Same scenario, same "
            "seed; not part of the comparison above.\n\n" + markdown_table(
                ["run", "metric", "servo loop",
                 f"{1e3 * DEFAULT_CONTROL_PERIOD_S:g} ms loop", "this loop"],
                [[r.run, r.metric, r.loop, fmt(r.default_loop), fmt(r.this_loop)]
                 for r in loop_rows])))
    if args.only is None or "height_step" in args.only:
        sections.insert(0, error_budget_markdown(quick=args.quick, seed=args.seed))
    wall = time.perf_counter() - t0
    n_pass = sum(r.verdict == "PASS" for r in rows)
    n_fail = sum(r.verdict == "FAIL" for r in rows)
    sim_s = sum(r.metrics["duration_s"] for r in results)
    head = (
        f"# hexapod_gym: simulation vs Tikam (2018)\n\n"
        f"Command: `{cmd}`; seed {args.seed}; git {_git_commit()}; "
        f"{_dt.datetime.now().isoformat(timespec='seconds')}.\n"
        f"{len(results)} runs, {sim_s:.0f} s simulated, wall time {wall:.0f} s "
        f"({wall_runs:.0f} s running, {args.jobs} job(s)).\n"
        f"Criteria: {n_pass} PASS, {n_fail} FAIL"
        + (" - QUICK run: shortened scenarios, verdicts are not the real ones" if args.quick
           else "") + ".\n\n"
        "Ground truth from the simulator (the dissertation used Vicon); `info` rows are for "
        "comparison only. Definitions: `hexapod_gym.scenarios.dissertation` (criteria), "
        "`hexapod_gym.metrics.saturation` (oscillation between saturation limits).\n\n"
    )
    report = head + "## Sim vs dissertation\n\n" + table + "\n" + "\n".join(sections)
    if beyond:
        report += "\n" + beyond_markdown(beyond, results)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.md").write_text(report)
    (args.out / "report.json").write_text(json.dumps(
        {"command": cmd, "wall_s": wall, "quick": args.quick, "seed": args.seed,
         "rows": [asdict(r) for r in rows]}, indent=1, default=str))
    print(head + table)
    print(f"wrote {args.out / 'report.md'} (wall time {wall:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
