"""Writing scenario results: metrics tables (Markdown, CSV, JSON) and the traces (npz).

For a batch of results of one scenario, :func:`write_outputs` writes into ``out_dir``:

* ``<name>.md``   - a compact Markdown table of the key metrics, one row per run, plus the
  saturation-oscillation findings;
* ``<name>.csv``  - every metric, one row per run;
* ``<name>.json`` - every metric, the step characterisation and the per-leg saturation
  statistics of every run (:meth:`ScenarioResult.summary_dict`);
* ``<name>_traces.npz`` - the recorded time series of every run (keys ``<variant>/<mode>/<signal>``).

Plots are written by :mod:`hexapod_gym.scenarios.plot`.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hexapod_gym.episode.experiments import get_experiment
from hexapod_gym.scenarios.result import ScenarioResult

#: Key metrics shown in the Markdown table, by scenario kind (all metrics go to CSV/JSON).
KEY_METRICS: dict[str, tuple[str, ...]] = {
    "step": ("rise_time_median_s", "rise_time_max_s", "overshoot_max_pct", "sse_max_abs_mm",
             "sse_max_abs_deg", "est_sse_max_abs_mm", "est_sse_max_abs_deg",
             "cross_height_max_mm", "cross_roll_max_deg", "cross_pitch_max_deg"),
    "stand": ("max_abs_roll_deg", "max_abs_pitch_deg", "ss_max_abs_roll_deg",
              "ss_max_abs_pitch_deg", "ss_est_feet_in_contact_min", "ss_feet_loaded",
              "ss_true_contact_frac_min", "board_max_abs_roll_deg", "board_max_abs_pitch_deg"),
    "walk": ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg",
             "fraction_within_2deg", "min_feet_in_contact", "x_min_m", "x_max_m",
             "max_abs_yaw_deg", "off_platform", "shank_load_time_frac"),
}
COMMON_METRICS = ("fell", "saturated_fraction_max", "max_alternations_in_window",
                  "oscillating_legs", "sim_s_per_wall_s")


def fmt(v: object, digits: int = 3) -> str:
    """A number for a table: ``digits`` significant figures, "n/a" for None/nan."""
    if v is None:
        return "n/a"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        if not math.isfinite(float(v)):
            return "n/a"
        x = float(v)
        if x == int(x) and abs(x) < 1e6:
            return str(int(x))
        return f"{x:.{digits}g}"
    return str(v)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub Markdown table of :func:`fmt` cells (a ``|`` inside a cell, as in ``|roll|``, is
    escaped), through :func:`hexapod_gym._tables.markdown_table`."""
    from hexapod_gym._tables import markdown_table as table

    return table([fmt(h) for h in header], [[fmt(c) for c in r] for r in rows]) + "\n"


def key_columns(results: Sequence[ScenarioResult]) -> list[str]:
    """The Markdown table's metric columns present in ``results``."""
    kinds = {get_experiment(r.name).kind for r in results}
    cols: list[str] = []
    for kind in ("step", "stand", "walk"):
        if kind in kinds:
            cols += [c for c in KEY_METRICS[kind] if any(c in r.metrics for r in results)]
    return cols + [c for c in COMMON_METRICS if any(c in r.metrics for r in results)]


def results_markdown(results: Sequence[ScenarioResult], title: str | None = None) -> str:
    """Markdown: the key-metric table and the saturation-oscillation findings."""
    cols = key_columns(results)
    rows = [[r.name, r.variant or "-", r.mode, *[r.metrics.get(c) for c in cols]]
            for r in results]
    out = f"## {title}\n\n" if title else ""
    out += markdown_table(["scenario", "variant", "mode", *cols], rows)
    osc = [(r, s) for r in results for s in r.saturation if s.oscillating]
    out += "\n"
    if osc:
        out += "Legs oscillating between their saturation limits:\n\n"
        for r, s in osc:
            out += (f"- {r.label} {r.mode}: leg {s.leg_name}, {s.max_alternations_in_window} "
                    f"alternations within {r.options['osc_window_s']:g} s, first at "
                    f"{s.first_oscillation_s:.2f} s; saturated {100 * s.saturated_fraction:.1f} "
                    f"% of the time\n")
    else:
        out += "No leg oscillated between its saturation limits.\n"
    return out


def write_outputs(
    results: Sequence[ScenarioResult], out_dir: str | Path, name: str | None = None
) -> dict[str, Path]:
    """Write the Markdown, CSV, JSON and npz files of ``results``; returns their paths."""
    if not results:
        raise ValueError("no results to write")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = name or results[0].name
    paths = {k: out / f"{stem}{suffix}" for k, suffix in
             (("md", ".md"), ("csv", ".csv"), ("json", ".json"), ("npz", "_traces.npz"))}
    spec_titles = {r.name: get_experiment(r.name).title for r in results}
    title = "; ".join(dict.fromkeys(spec_titles.values()))
    paths["md"].write_text(results_markdown(results, title))
    keys: list[str] = []
    for r in results:
        keys += [k for k in r.metrics if k not in keys]
    with paths["csv"].open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scenario", "variant", "mode", "seed", "wall_s", *keys])
        for r in results:
            w.writerow([r.name, r.variant, r.mode, r.seed, f"{r.wall_s:.3f}",
                        *[_csv(r.metrics.get(k)) for k in keys]])
    paths["json"].write_text(json.dumps([r.summary_dict() for r in results], indent=1,
                                        allow_nan=False))
    arrays: dict[str, np.ndarray] = {}
    for r in results:
        base = f"{r.name}/{r.variant or 'default'}/{r.mode}"
        for k, v in r.trace.arrays().items():
            arrays[f"{base}/truth_{k}"] = v
        for k in ("height_m", "roll_rad", "pitch_rad"):
            arrays[f"{base}/est_{k}"] = np.asarray(getattr(r.estimate, k))
        for k, v in r.signals.items():
            arrays[f"{base}/{k}"] = v
    np.savez_compressed(paths["npz"], **arrays)
    return paths


def _csv(v: object) -> str:
    if v is None:
        return ""
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else f"{float(v):.6g}"
    return str(v)
