"""Benchmark outputs: every run's metrics as CSV and JSON, a Markdown report with summary tables
and the dissertation's figures beside ours, posture-vs-time plots and the spread of tilt."""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.scenarios.dissertation import MEASURED

#: The tuned classical baseline (hexapod-gym tune): when it ran, the verdicts compare the other
#: policies against it too.
TUNED_REFERENCE = "classical_tuned"
#: Summary columns: (row key, heading, format).
SUMMARY = (
    ("max_abs_roll_deg", "max roll [deg]", "{:.2f}"),
    ("max_abs_pitch_deg", "max pitch [deg]", "{:.2f}"),
    ("rms_roll_deg", "RMS roll [deg]", "{:.2f}"),
    ("rms_pitch_deg", "RMS pitch [deg]", "{:.2f}"),
    ("fraction_within_2deg", "within ±2°", "{:.2f}"),
    ("rms_height_error_mm", "RMS height err [mm]", "{:.1f}"),
    ("min_feet_in_contact", "min feet in contact", "{:.1f}"),
    ("walked_m", "walked [m]", "{:.2f}"),
)


def write_rows(results: list[dict[str, Any]], out: Path) -> tuple[Path, Path]:
    """runs.csv and runs.json (every run's metrics, one row each)."""
    rows = [r["row"] for r in results]
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    csv_path, json_path = out / "runs.csv", out / "runs.json"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    json_path.write_text(json.dumps(
        [{**r["row"], "step_responses": r["step_responses"]} for r in results], indent=1,
        default=float) + "\n")
    return csv_path, json_path


def grouped(results: list[dict[str, Any]]) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """scenario -> policy -> rows, in first-seen order."""
    out: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for r in results:
        out[r["row"]["scenario"]][r["row"]["policy"]].append(r["row"])
    return out


def _mean_std(values: list[float], fmt: str) -> str:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return "-"
    if v.size == 1:
        return fmt.format(v[0])
    return f"{fmt.format(v.mean())} ± {fmt.format(v.std())}"


def summary_markdown(results: list[dict[str, Any]]) -> str:
    """One table: scenario x policy, mean ± std over runs, with falls and the dissertation."""
    table = []
    for scenario, by_policy in grouped(results).items():
        for policy, rows in by_policy.items():
            falls = int(sum(r.get("fell", 0.0) for r in rows))
            table.append([scenario, policy, len(rows), falls]
                         + [_mean_std([r.get(k, float("nan")) for r in rows], fmt)
                            for k, _, fmt in SUMMARY])
    lines = [markdown_table(["scenario", "policy", "runs", "falls", *(h for _, h, _ in SUMMARY)],
                            table)]
    lines += ["", "What the dissertation measured:", ""]
    lines += [f"- **{name}**: {text}" for name, text in MEASURED.items()
              if name in grouped(results)]
    steps = [(r["row"]["scenario"], r["row"]["policy"], s) for r in results
             for s in r["step_responses"]]
    if steps:
        by: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
        for sc, pol, s in steps:
            by[(sc, pol)].append(s)
        step_rows = []
        for (sc, pol), ss in by.items():
            rise = [s["rise_time_s"] for s in ss if np.isfinite(s["rise_time_s"])
                    and s["rise_time_s"] > 0]
            unit = "mm" if sc == "height_step" else "deg"
            step_rows.append([sc, pol, len(ss), f"{np.mean(rise) if rise else float('nan'):.2f}",
                              f"{max(s['overshoot'] for s in ss):.2f}",
                              f"{max(abs(s['steady_state_error']) for s in ss):.2f} {unit}"])
        lines += ["", "Step tests (mean over steps of each run):", "", markdown_table(
            ["scenario", "policy", "steps", "rise 10-90 % [s]", "max overshoot",
             "max abs steady-state error"], step_rows)]
    return "\n".join(lines)


def _mean(rows: list[dict[str, Any]], key: str) -> float:
    v = np.asarray([r.get(key, np.nan) for r in rows], dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else float("nan")


def _change(new: float, old: float) -> str:
    return f"{100 * (new / old - 1):+.0f} %" if old > 0 and np.isfinite(new) else "n/a"


#: What a step test tracks: its tracking error is the verdict's metric (key, label, unit).
TRACKED = {"height_step": ("rms_height_error_mm", "RMS height error", "mm"),
           "rocks_height_step": ("rms_height_error_mm", "RMS height error", "mm"),
           "roll_step": ("rms_roll_deg", "RMS roll error", "deg"),
           "pitch_step": ("rms_pitch_deg", "RMS pitch error", "deg")}


def _versus(rows: list[dict[str, Any]], ref: list[dict[str, Any]], tracked) -> str:
    """The change of the tracked metric (or RMS roll / pitch) of ``rows`` against ``ref``."""
    if tracked:
        key, label, _ = tracked
        return f"{label} {_change(_mean(rows, key), _mean(ref, key))}"
    r, p = _mean(rows, "rms_roll_deg"), _mean(rows, "rms_pitch_deg")
    rr, rp = _mean(ref, "rms_roll_deg"), _mean(ref, "rms_pitch_deg")
    return f"RMS roll/pitch {_change(r, rr)} / {_change(p, rp)}"


def verdicts(results: list[dict[str, Any]]) -> list[str]:
    """One line per scenario, means over runs: the classical controller against the
    uncompensated gait (step tests: the tracking error of the stepped variable; the others:
    max |roll| and |pitch|), every other policy's RMS roll and pitch (step tests: the tracking
    error) against the classical controller's, falls, and what the dissertation measured."""
    lines = []
    for scenario, by in grouped(results).items():
        parts = []
        base, unc = by.get("classical"), by.get("uncompensated")
        tracked = TRACKED.get(scenario)
        if base and unc:
            if tracked:
                key, label, unit = tracked
                c, u = _mean(base, key), _mean(unc, key)
                parts.append(f"classical {label} {c:.2f} {unit} vs uncompensated {u:.2f} "
                             f"({_change(c, u)})")
            else:
                r, p = _mean(base, "max_abs_roll_deg"), _mean(base, "max_abs_pitch_deg")
                ur, up = _mean(unc, "max_abs_roll_deg"), _mean(unc, "max_abs_pitch_deg")
                parts.append(f"classical max roll/pitch {r:.2f}/{p:.2f} deg vs uncompensated "
                             f"{ur:.2f}/{up:.2f} ({_change(r, ur)} / {_change(p, up)})")
        for policy, rows in by.items():
            if policy in ("classical", "uncompensated") or not base:
                continue
            falls = int(sum(x.get("fell", 0.0) for x in rows))
            base_falls = int(sum(x.get("fell", 0.0) for x in base))
            parts.append(f"{policy} {_versus(rows, base, tracked)} vs classical, falls {falls} "
                         f"(classical {base_falls})")
            tuned = by.get(TUNED_REFERENCE)
            if tuned and policy != TUNED_REFERENCE:  # the second reference, when it ran
                parts.append(f"{policy} {_versus(rows, tuned, tracked)} vs {TUNED_REFERENCE}")
        if scenario in MEASURED:
            parts.append(f"dissertation: {MEASURED[scenario]}")
        lines.append(f"- **{scenario}**: " + "; ".join(parts))
    return lines


def plot_posture(results: list[dict[str, Any]], out: Path) -> list[Path]:
    """Per scenario: height, roll and pitch vs time of every policy on the first variant (the
    same terrain and start), setpoints dashed - like the dissertation's Figures 7.11-7.14."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    paths = []
    first_variant: dict[str, str] = {}
    for r in results:
        first_variant.setdefault(r["row"]["scenario"], r["row"]["variant"])
    for scenario, variant in first_variant.items():
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        setpoints_drawn = False
        for r in results:
            row = r["row"]
            if row["scenario"] != scenario or row["variant"] != variant:
                continue
            tr = r["trace"]
            axes[0].plot(tr["t_s"], 1e3 * tr["height_m"], label=row["policy"], lw=1)
            axes[1].plot(tr["t_s"], tr["roll_deg"], lw=1)
            axes[2].plot(tr["t_s"], tr["pitch_deg"], lw=1)
            if not setpoints_drawn:
                axes[0].plot(tr["t_s"], 1e3 * tr["height_setpoint_m"], "k--", lw=0.8,
                             label="setpoint")
                axes[1].plot(tr["t_s"], tr["roll_setpoint_deg"], "k--", lw=0.8)
                axes[2].plot(tr["t_s"], tr["pitch_setpoint_deg"], "k--", lw=0.8)
                setpoints_drawn = True
        axes[0].set_ylabel("height [mm]")
        axes[1].set_ylabel("roll [deg]")
        axes[2].set_ylabel("pitch [deg]")
        axes[2].set_xlabel("time [s]")
        axes[0].legend(loc="best", fontsize=8)
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle(f"{scenario} {variant}".strip())
        fig.tight_layout()
        path = out / f"posture_{scenario}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def plot_spread(results: list[dict[str, Any]], out: Path) -> Path:
    """Box plots of max and RMS roll/pitch over runs, per scenario and policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = grouped(results)
    scenarios = list(groups)
    policies: list[str] = []
    for by in groups.values():
        policies += [p for p in by if p not in policies]
    keys = [("max_abs_roll_deg", "max |roll| [deg]"), ("max_abs_pitch_deg", "max |pitch| [deg]"),
            ("rms_roll_deg", "RMS roll [deg]"), ("rms_pitch_deg", "RMS pitch [deg]")]
    fig, axes = plt.subplots(2, 2, figsize=(max(8, 1.6 * len(scenarios) * len(policies) / 2), 7))
    width = 0.8 / max(1, len(policies))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, (key, title) in zip(axes.ravel(), keys):
        for j, pol in enumerate(policies):
            data = [[r.get(key, np.nan) for r in groups[s].get(pol, [])] or [np.nan]
                    for s in scenarios]
            pos = np.arange(len(scenarios)) + (j - (len(policies) - 1) / 2) * width
            bp = ax.boxplot(data, positions=pos, widths=width * 0.9, patch_artist=True,
                            manage_ticks=False)
            for patch in bp["boxes"]:
                patch.set_facecolor(colours[j % len(colours)])
                patch.set_alpha(0.6)
            ax.plot([], [], color=colours[j % len(colours)], lw=6, alpha=0.6, label=pol)
        ax.set_xticks(np.arange(len(scenarios)))
        ax.set_xticklabels(scenarios, rotation=30, ha="right", fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    path = out / "tilt_spread.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_report(results: list[dict[str, Any]], out: Path, header: str,
                 perf_md: str | None = None) -> Path:
    """report.md with the summary, the plots and (optionally) the performance section."""
    out.mkdir(parents=True, exist_ok=True)
    write_rows(results, out)
    posture = plot_posture(results, out)
    spread = plot_spread(results, out)
    parts = [header, "", "## Verdicts", "", *verdicts(results), "", "## Summary", "",
             summary_markdown(results), "", "## Posture vs time", ""]
    parts += [f"![{p.stem}]({p.name})" for p in posture]
    parts += ["", "## Spread of tilt over runs", "", f"![spread]({spread.name})", ""]
    if perf_md:
        parts += ["## Performance", "", perf_md, ""]
    path = out / "report.md"
    path.write_text("\n".join(parts) + "\n")
    return path
