"""Training curves of runs side by side, per task-mixture group (issue 32's ablations).

For each run folder (``LABEL=RUN_DIR``, a ``hexapod-gym train`` output), the validation return
EvalCallback logged (``eval/evaluations.npz``) and, from TensorBoard, the training episodes'
RMS roll, RMS pitch and fall rate pooled and per group of a task mixture
(:mod:`hexapod_gym.rl.curves`; a run without a mixture has the pooled curves only). Prints, per
run and group, the mean over the last fifth of the logged points.

    PYTHONPATH=. python studies/mixture_curves.py blocks=runs/pilot_blocks_hist5_seed0 \\
        mixture=runs/pilot_mixture_seed0 --pooled-as blocks --out results/mixture_curves
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from _report import add_out, tee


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
    from hexapod_gym.rl.curves import METRICS, group_curves, plot_group_curves, tail_means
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
        validation = {}
        for label, path in runs.items():
            try:
                t, mean, _ = learning_curve(path)
                validation[label] = (t, mean)
            except FileNotFoundError:
                pass
        path = plot_group_curves(per_run, args.out / "curves.png", args.window, validation)
        print(f"{'run':<12} {'group':<12} " + " ".join(f"{m:>14}" for m in METRICS)
              + "   (mean of the last fifth of the logged points)")
        for label, curves in per_run.items():
            for group, means in tail_means(curves).items():
                print(f"{label:<12} {group:<12} "
                      + " ".join(f"{means.get(m, float('nan')):>14.3f}" for m in METRICS))
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
