"""Training curves of runs side by side, per task-mixture group (issue 32's ablations).

For each run folder (``LABEL=RUN_DIR``, a ``hexapod-gym train`` output), the validation return
EvalCallback logged (``eval/evaluations.npz``) and, from TensorBoard, the training episodes'
RMS roll, RMS pitch and fall rate pooled and per group of a task mixture
(``posture/<group>/...``; a run without a mixture has the pooled curves only); a running mean
over ``--window`` logged points. Training episodes explore and run on randomised plants, so the
levels are not the test set's: the trend and the groups' order is what this shows. Prints, per
run and group, the mean over the last fifth of the logged points.

    PYTHONPATH=. python studies/mixture_curves.py blocks=runs/pilot_blocks_hist5_seed0 \\
        mixture=runs/pilot_mixture_seed0 --pooled-as blocks --out results/mixture_curves
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from _report import add_out, tee

METRICS = ("rms_roll_deg", "rms_pitch_deg", "fell")


def _runs(pairs: list[str]) -> dict[str, Path]:
    out = {}
    for pair in pairs:
        label, sep, path = pair.partition("=")
        if not sep or not label:
            raise SystemExit(f"give runs as LABEL=RUN_DIR, got {pair!r}")
        if not (Path(path) / "tb").is_dir():
            raise SystemExit(f"{path}: no tb/ folder (not a training run?)")
        out[label] = Path(path)
    return out


def group_curves(curves: dict[str, list[list[float]]]) -> dict[str, dict[str, np.ndarray]]:
    """{group: {metric: (n, 2) [step, value]}}: "all" the pooled curves, then each group's."""
    out: dict[str, dict[str, np.ndarray]] = {}
    for tag, pts in curves.items():
        parts = tag.split("/")
        if parts[0] != "posture" or parts[-1] not in METRICS or len(parts) not in (2, 3):
            continue
        group = "all" if len(parts) == 2 else parts[1]
        out.setdefault(group, {})[parts[-1]] = np.asarray(pts, dtype=float)
    return dict(sorted(out.items(), key=lambda kv: (kv[0] != "all", kv[0])))


def _smooth(pts: np.ndarray, window: int) -> tuple[np.ndarray, np.ndarray]:
    k = max(1, min(window, len(pts)))
    return pts[k - 1:, 0], np.convolve(pts[:, 1], np.ones(k) / k, mode="valid")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="LABEL=RUN_DIR of each run")
    ap.add_argument("--pooled-as", default=None, metavar="GROUP",
                    help="draw a run without a mixture in this group's panels too (e.g. "
                         "blocks: a block-field-only run beside a mixture's block group)")
    ap.add_argument("--window", type=int, default=10, help="running mean over logged points")
    add_out(ap, "mixture_curves")
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from hexapod_gym.rl.ship import training_curves
    from hexapod_gym.rl.training import learning_curve

    runs = _runs(args.runs)
    args.out.mkdir(parents=True, exist_ok=True)
    with tee(args.out):
        per_run = {label: group_curves(training_curves(path)) for label, path in runs.items()}
        if args.pooled_as:
            for curves in per_run.values():
                if set(curves) == {"all"}:
                    curves[args.pooled_as] = curves["all"]
        groups = sorted({g for c in per_run.values() for g in c},
                        key=lambda g: (g != "all", g))
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        cols = len(groups) + 1
        fig, axes = plt.subplots(len(METRICS), cols, figsize=(3.0 * cols, 2.4 * len(METRICS)),
                                 squeeze=False)
        color = {label: f"C{k}" for k, label in enumerate(runs)}  # one colour per run
        for label, path in runs.items():
            try:
                t, mean, _ = learning_curve(path)
                axes[0, 0].plot(t, mean, label=label, color=color[label])
            except FileNotFoundError:
                pass
        axes[0, 0].set_title("validation return", fontsize=9)
        axes[0, 0].legend(fontsize=7)
        for r in range(1, len(METRICS)):
            axes[r, 0].axis("off")
        print(f"{'run':<12} {'group':<12} " + " ".join(f"{m:>14}" for m in METRICS)
              + "   (mean of the last fifth of the logged points)")
        for c, group in enumerate(groups, start=1):
            for r, metric in enumerate(METRICS):
                ax = axes[r, c]
                for label, curves in per_run.items():
                    pts = curves.get(group, {}).get(metric)
                    if pts is not None and len(pts):
                        ax.plot(*_smooth(pts, args.window), label=label, color=color[label])
                ax.set_title(f"{group}: {metric}", fontsize=9)
                ax.grid(alpha=0.3)
                if r == len(METRICS) - 1:
                    ax.set_xlabel("policy steps", fontsize=8)
            for label, curves in per_run.items():
                if group not in curves:
                    continue
                tail = []
                for metric in METRICS:
                    pts = curves[group].get(metric)
                    tail.append(float(np.mean(pts[-max(1, len(pts) // 5):, 1]))
                                if pts is not None and len(pts) else float("nan"))
                print(f"{label:<12} {group:<12} " + " ".join(f"{v:>14.3f}" for v in tail))
        fig.tight_layout()
        path = args.out / "curves.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
