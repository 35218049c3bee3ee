"""The dissertation's criteria (:mod:`hexapod_gym.scenarios.dissertation`) with a tuned
parameter set: does ``classical_tuned`` keep every PASS of the classical controller?

The scenarios run exactly as ``python -m hexapod_gym.scenarios.report`` runs them (full
protocol, seed 0), once with the dissertation's sets and once with the tuned ones; the
uncompensated runs, which no gain affects (the gait parameters are not tuned), are shared.
The scenario runner takes its parameter set by mode name (``RunPlan.params``,
:func:`hexapod_gym.control.params.params_for`), so :func:`tuned_sets` swaps the lookup of
``hexapod_gym.scenarios.runner`` for the duration of the runs, in the process that runs them.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from hexapod_gym._tables import markdown_table
from hexapod_gym.control.params import PostureParams
from hexapod_gym.control.params_io import PARAMS_FILE, read_params_file, tuned_policy_dir

log = logging.getLogger(__name__)

#: The standing experiments (Chapter 6) and the walks with a criterion or a reference.
STANDING = ("height_step", "roll_step", "pitch_step", "rocks", "rocks_height_step",
            "balance_board")
WALKING = ("walk_flat", "walk_table_e1")


@contextlib.contextmanager
def tuned_sets(sets: dict[str, PostureParams] | None) -> Iterator[None]:
    """Within the block the scenario runner uses ``sets`` ({mode: params}) for its runs: a run
    plan's named set ("standing" / "walking") is looked up in ``sets``, where the run's plan
    gets it (``episode.experiments``, which applies the simulator's force-loop calibration on
    top, as to the tables' sets) and where the runner does; a set the plan already resolved
    (a PostureParams) is the run's own."""
    if sets is None:
        yield
        return
    from hexapod_gym.episode import experiments
    from hexapod_gym.scenarios import runner

    originals = (runner.params_for, experiments.params_for)

    def lookup(mode: str | PostureParams) -> PostureParams:
        return mode if isinstance(mode, PostureParams) else sets[mode]

    runner.params_for = experiments.params_for = lookup  # type: ignore[assignment]
    try:
        yield
    finally:
        runner.params_for, experiments.params_for = originals  # type: ignore[assignment]


def _run(args):
    req, sets = args
    from hexapod_gym.scenarios.runner import run_many

    with tuned_sets(sets):
        return run_many([req], jobs=1, progress=False)[0]


def run(sets: dict[str, PostureParams], names: tuple[str, ...] = STANDING, seed: int = 0,
        workers: int = 1, options: dict | None = None):
    """(classical results, tuned results): ScenarioResult lists of the report's runs of
    ``names`` (scenario ``options`` on top, e.g. ``max_duration_s`` for a smoke run), the
    uncompensated runs in both."""
    from hexapod_gym.scenarios.runner import plan_runs

    comp, unc = [], []
    for n in names:
        comp += plan_runs(n, "compensated", seed, options)
        unc += plan_runs(n, "uncompensated", seed, options)
    jobs = [(r, None) for r in comp + unc] + [(r, sets) for r in comp]
    if workers <= 1:
        out = [_run(j) for j in jobs]
    else:
        with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
            out = list(pool.map(_run, jobs))
    n_c, n_u = len(comp), len(unc)
    return out[: n_c + n_u], out[n_c: n_c + n_u] + out[n_c + n_u:]


def compare(classical, tuned) -> tuple[list[tuple], list[str]]:
    """Rows (scenario, metric, dissertation, classical, tuned, verdicts) and the criteria the
    tuned set loses (PASS with the classical gains, FAIL with the tuned ones)."""
    from hexapod_gym.scenarios.dissertation import FAIL, PASS, comparison_rows

    rc, rt = comparison_rows(classical), comparison_rows(tuned)
    by_t = {(r.scenario, r.metric): r for r in rt}
    rows, lost = [], []
    for r in rc:
        t = by_t.get((r.scenario, r.metric))
        tv = None if t is None else t.compensated
        verdict = "-" if t is None else t.verdict
        rows.append((r.scenario, r.metric, r.dissertation, r.compensated, tv,
                     r.verdict, verdict))
        if r.verdict == PASS and verdict == FAIL:
            lost.append(f"{r.scenario}: {r.metric}")
    return rows, lost


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.3g}"


def write_report(policy: str, out: Path, names: tuple[str, ...] = STANDING, seed: int = 0,
                 workers: int = 1, progress: bool = True) -> tuple[Path, list[str]]:
    """Run :func:`run` for the tuned ``policy`` and write ``criteria.md``; returns the path and
    the lost criteria."""
    folder = tuned_policy_dir(policy)
    if folder is None:
        raise FileNotFoundError(f"no tuned policy {policy!r} (a folder with {PARAMS_FILE})")
    sets = read_params_file(folder / PARAMS_FILE)
    if progress:
        log.info(f"tune: dissertation criteria of classical and {folder.name} on "
                 f"{', '.join(names)} ...")
    classical, tuned = run(sets, names, seed, workers)
    rows, lost = compare(classical, tuned)
    lines = [f"# Dissertation criteria: classical vs {folder.name}", "",
             (f"Scenarios {', '.join(names)} (the report's full protocol, seed {seed}); values "
             "compensated. Lost: a criterion the classical gains PASS and the tuned ones FAIL."),
             "", f"Lost criteria: **{len(lost)}**" + (": " + "; ".join(lost) if lost else ""),
             "", markdown_table(
                 ["scenario", "metric", "dissertation", "classical", folder.name,
                  "verdict classical", f"verdict {folder.name}"],
                 [(s, m, d, _fmt(c), _fmt(t), vc, vt) for s, m, d, c, t, vc, vt in rows])]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "criteria.md"
    path.write_text("\n".join(lines) + "\n")
    return path, lost
