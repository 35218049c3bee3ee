"""Posture-vs-time plots like the dissertation's figures (Figures 6.7-6.12, 7.7-7.14).

One PNG per scenario variant: height [mm], roll and pitch [deg] against time, ground truth
(solid) and the controller's estimate (thin dotted) for compensated (blue) and uncompensated
(red) runs on the same axes, setpoints as black dashed lines, the balance board's tilt in
magenta, and a fourth panel with the compensated run's per-leg saturation history (upper limit
^, lower limit v). matplotlib with the Agg backend (no display needed).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hexapod_gym.episode.experiments import get_experiment
from hexapod_gym.robot import geometry
from hexapod_gym.scenarios.result import ScenarioResult

COLOURS = {"compensated": "tab:blue", "uncompensated": "tab:red"}


def plot_variant(results: Sequence[ScenarioResult], path: str | Path) -> Path:
    """Plot the runs of one scenario variant (any modes) into ``path`` (PNG)."""
    if not results:
        raise ValueError("nothing to plot")
    r0 = results[0]
    spec = get_experiment(r0.name)
    fig, axes = plt.subplots(4, 1, figsize=(11, 10), sharex=True,
                             gridspec_kw={"height_ratios": [1, 1, 1, 0.7]})
    ax_h, ax_r, ax_p, ax_s = axes
    for r in results:
        a = r.trace.arrays()
        e = r.estimate.arrays()
        t = a["t_s"]
        c = COLOURS.get(r.mode, "k")
        ax_h.plot(t, 1e3 * a["height_m"], color=c, lw=1.0, label=f"{r.mode} (ground truth)")
        ax_h.plot(t, 1e3 * e["height_m"], color=c, lw=0.7, ls=":", label=f"{r.mode} (estimate)")
        ax_r.plot(t, np.degrees(a["roll_rad"]), color=c, lw=1.0)
        ax_r.plot(t, np.degrees(e["roll_rad"]), color=c, lw=0.7, ls=":")
        ax_p.plot(t, np.degrees(a["pitch_rad"]), color=c, lw=1.0)
        ax_p.plot(t, np.degrees(e["pitch_rad"]), color=c, lw=0.7, ls=":")
    ref = next((r for r in results if r.mode == "compensated"), r0)
    a = ref.trace.arrays()
    ax_h.plot(a["t_s"], 1e3 * a["height_setpoint_m"], "k--", lw=0.9, label="setpoint")
    ax_r.plot(a["t_s"], np.degrees(a["roll_setpoint_rad"]), "k--", lw=0.9)
    ax_p.plot(a["t_s"], np.degrees(a["pitch_setpoint_rad"]), "k--", lw=0.9)
    if "board_roll_rad" in ref.signals:
        ax_r.plot(a["t_s"], np.degrees(ref.signals["board_roll_rad"]), "m-", lw=0.9,
                  label="board")
        ax_p.plot(a["t_s"], np.degrees(ref.signals["board_pitch_rad"]), "m-", lw=0.9)
        ax_r.legend(loc="upper right", fontsize=8)
    ax_h.set_ylabel("height [mm]")
    ax_r.set_ylabel("roll [deg]")
    ax_p.set_ylabel("pitch [deg]")
    for ax in (ax_h, ax_r, ax_p):
        ax.grid(True, alpha=0.3)
    ax_h.legend(loc="best", fontsize=8, ncol=3)
    _saturation_panel(ax_s, ref)
    ax_s.set_xlabel("time [s]")
    title = f"{spec.title} ({spec.section})"
    if r0.variant:
        title += f" - {r0.variant}"
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _saturation_panel(ax, r: ScenarioResult) -> None:
    t = r.signals["t_s"]
    side = r.saturation_side
    for leg in range(geometry.N_LEGS):
        up = side[:, leg] > 0
        lo = side[:, leg] < 0
        ax.plot(t[up], np.full(up.sum(), leg + 0.15), "^", ms=2.5, color="tab:orange", ls="")
        ax.plot(t[lo], np.full(lo.sum(), leg - 0.15), "v", ms=2.5, color="tab:purple", ls="")
    osc = [s.leg_name for s in r.saturation if s.oscillating]
    ax.set_yticks(range(geometry.N_LEGS), geometry.LEG_NAMES)
    ax.set_ylim(-0.6, geometry.N_LEGS - 0.4)
    ax.set_ylabel(f"saturated\n({r.mode})")
    ax.set_title("leg saturation: ^ upper, v lower limit"
                 + (f"; oscillating: {', '.join(osc)}" if osc else ""), fontsize=9)
    ax.grid(True, alpha=0.3)


def plot_results(
    results: Sequence[ScenarioResult], out_dir: str | Path, stem: str | None = None
) -> list[Path]:
    """One PNG per (scenario, variant) of ``results``, both modes on the same axes."""
    groups: dict[tuple[str, str], list[ScenarioResult]] = {}
    for r in results:
        groups.setdefault((r.name, r.variant), []).append(r)
    paths = []
    for (name, variant), rs in groups.items():
        base = stem or name
        fname = f"{base}_{variant}.png" if variant else f"{base}.png"
        paths.append(plot_variant(rs, Path(out_dir) / fname))
    return paths
