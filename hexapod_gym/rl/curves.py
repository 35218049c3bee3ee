"""Training curves per task-mixture group: the training episodes' posture, pooled and per group.

The curves are TensorBoard's scalars as :func:`hexapod_gym.rl.ship.training_curves` keeps them
(``{tag: [[step, value], ...]}``): ``posture/<metric>`` pooled over every robot and, for a
task mixture, ``posture/<group>/<metric>`` per group (:class:`~hexapod_gym.rl.training.
EpisodeTermsLogger`). Training episodes explore and run on randomised plants, so their levels
are not an evaluation's: the trend and the groups' order is what they show. Used by
``evaluate`` (its ``training_curves_groups.png``) and ``studies/mixture_curves.py``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

__all__ = ["METRICS", "group_curves", "plot_group_curves", "tail_means"]

#: The posture metrics drawn per group.
METRICS = ("rms_roll_deg", "rms_pitch_deg", "fell")
#: The pooled curves' group name.
POOLED = "all"


def group_curves(curves: Mapping[str, list]) -> dict[str, dict[str, np.ndarray]]:
    """{group: {metric: (n, 2) [step, value]}} of :data:`METRICS`: "all" the pooled curves
    first, then each group's in name order."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for tag, pts in curves.items():
        parts = tag.split("/")
        if parts[0] != "posture" or parts[-1] not in METRICS or len(parts) not in (2, 3):
            continue
        group = POOLED if len(parts) == 2 else parts[1]
        out.setdefault(group, {})[parts[-1]] = np.asarray(pts, dtype=float).reshape(-1, 2)
    return dict(sorted(out.items(), key=lambda kv: (kv[0] != POOLED, kv[0])))


def tail_means(groups: Mapping[str, Mapping[str, np.ndarray]],
               fraction: float = 0.2) -> dict[str, dict[str, float]]:
    """Each group's metrics averaged over the last ``fraction`` of their logged points."""
    out: dict[str, dict[str, float]] = {}
    for group, metrics in groups.items():
        out[group] = {}
        for metric, pts in metrics.items():
            k = max(1, int(len(pts) * fraction))
            out[group][metric] = float(np.mean(pts[-k:, 1])) if len(pts) else float("nan")
    return out


def _smooth(pts: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    k = max(1, min(window, len(pts)))
    return pts[k - 1:, 0], np.convolve(pts[:, 1], np.ones(k) / k, mode="valid")


def plot_group_curves(runs: Mapping[str, Mapping[str, Mapping[str, np.ndarray]]], path: Path,
                      window: int = 10,
                      validation: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None
                      ) -> Path:
    """One column per group (the groups of every run), one row per metric, one line per run
    (``runs``: label -> :func:`group_curves`), a running mean over ``window`` logged points;
    ``validation`` (label -> (timesteps, mean return)) adds a first column with the validation
    return. Writes ``path`` (PNG) and returns it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = sorted({g for c in runs.values() for g in c}, key=lambda g: (g != POOLED, g))
    lead = 1 if validation else 0
    cols = max(1, len(groups) + lead)
    fig, axes = plt.subplots(len(METRICS), cols, figsize=(3.0 * cols, 2.4 * len(METRICS)),
                             squeeze=False)
    color = {label: f"C{k}" for k, label in enumerate(runs)}  # one colour per run
    if validation:
        for label, (t, mean) in validation.items():
            axes[0, 0].plot(t, mean, label=label, color=color.get(label))
        axes[0, 0].set_title("validation return", fontsize=9)
        axes[0, 0].legend(fontsize=7)
        for r in range(1, len(METRICS)):
            axes[r, 0].axis("off")
    for c, group in enumerate(groups, start=lead):
        for r, metric in enumerate(METRICS):
            ax = axes[r, c]
            for label, curves in runs.items():
                pts = curves.get(group, {}).get(metric)
                if pts is not None and len(pts):
                    ax.plot(*_smooth(pts, window), label=label, color=color[label])
            ax.set_title(f"{group}: {metric}", fontsize=9)
            ax.grid(alpha=0.3)
            if r == len(METRICS) - 1:
                ax.set_xlabel("policy steps", fontsize=8)
    if not validation and groups:
        axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
