"""Sensitivity report of a study: Optuna parameter importances (fANOVA, or PED-ANOVA where
scikit-learn is missing), one slice plot per parameter set (PNG), and a markdown table of each
knob's classical value, best value and importance (``results/tune/sensitivity.md``)."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from hexapod_gym._tables import markdown_table
from hexapod_gym.tuning import export, space

#: Fewest complete trials for importances (fANOVA's forest needs a spread of points).
MIN_TRIALS_FOR_IMPORTANCE = 4


def importances(study) -> tuple[dict[str, float], str]:
    """Normalised importance of each knob for the score over complete, finite trials, and the
    evaluator's name. Penalised trials (falls, short distance) are left out, so the
    importances describe the score among workable gains, not what makes the robot fall."""
    import optuna

    feasible = [t for t in export.ranked(study)]
    if len(feasible) < MIN_TRIALS_FOR_IMPORTANCE:
        return {}, "none (too few feasible trials)"
    view = optuna.create_study(direction="minimize")
    view.add_trials(feasible)
    try:
        import sklearn  # noqa: F401

        evaluator, name = optuna.importance.FanovaImportanceEvaluator(seed=0), "fANOVA"
    except ImportError:
        evaluator, name = optuna.importance.PedAnovaImportanceEvaluator(), "PED-ANOVA"
    try:
        imp = optuna.importance.get_param_importances(view, evaluator=evaluator)
    except (RuntimeError, ValueError, ZeroDivisionError) as exc:  # degenerate studies
        return {}, f"{name} failed: {exc}"
    return {k: float(v) for k, v in imp.items()}, name


def slice_plots(study, out: Path) -> list[Path]:
    """One slice plot (score vs each knob, feasible trials) per mode, as PNG in ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trials = export.ranked(study)
    paths = []
    for mode in space.MODES:
        ks = space.KNOBS[mode]
        cols = 4
        rows = math.ceil(len(ks) / cols)
        fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.6 * rows), squeeze=False)
        for ax, k in zip(axes.flat, ks):
            xs = [t.params[k.name] for t in trials if k.name in t.params]
            ys = [t.value for t in trials if k.name in t.params]
            order = [t.number for t in trials if k.name in t.params]
            sc = ax.scatter(xs, ys, c=order, cmap="viridis", s=12)
            ax.axvline(k.get(_classical(mode)), color="tab:red", lw=1, ls="--")
            # the search bounds as the x range, set before the scale: with one trial (or all
            # at one value) autoscaling has a zero-width range to work from, and warns
            if k.log:
                pad = (k.high / k.low) ** 0.03
                ax.set_xlim(k.low / pad, k.high * pad)
                ax.set_xscale("log")
            else:
                pad = 0.03 * (k.high - k.low)
                ax.set_xlim(k.low - pad, k.high + pad)
            ax.set_title(k.name.split(".", 1)[1] + (f" [{k.unit}]" if k.unit else ""),
                         fontsize=8)
            ax.tick_params(which="both", labelsize=6)
        for ax in list(axes.flat)[len(ks):]:
            ax.axis("off")
        if trials:
            fig.colorbar(sc, ax=axes, shrink=0.6, label="trial")
        fig.suptitle(f"{mode} set: score of feasible trials vs each knob (red: dissertation)",
                     fontsize=9)
        path = out / f"slice_{mode}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)
    return paths


def _classical(mode: str):
    from hexapod_gym.control.params import params_for

    return params_for(mode)  # type: ignore[arg-type]


def write_report(study, out: Path, shipped_trial: int | None = None) -> Path:
    """Write ``sensitivity.md``, ``importances.json`` and the slice plots into ``out``
    (``shipped_trial``: the trial shipped as the tuned policy, shown in its own column)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    imp, evaluator = importances(study)
    plots = slice_plots(study, out)
    best = export.ranked(study)
    b = best[0] if best else None
    lines = ["# Sensitivity of the tuned classical controller", "",
             export.summary(study).replace("tune: ", ""), "",
             (f"Importances: {evaluator} over the feasible trials (no fall, >= 95 % distance), "
             "normalised to sum 1. Score: 1 = the dissertation's gains, lower is better "
             "(hexapod_gym.tuning.objective)."), ""]
    ship = None if shipped_trial is None else study.trials[shipped_trial]

    def cell(t, name: str) -> str:
        return f"{t.params[name]:.4g}" if t is not None and name in t.params else "-"

    lines.append(markdown_table(
        ["knob", "unit", "bounds", "dissertation",
         f"best training trial ({'-' if b is None else b.number})",
         f"shipped trial ({'-' if shipped_trial is None else shipped_trial})", "importance"],
        [(k.name, k.unit or "-", f"[{k.low:g}, {k.high:g}]{' log' if k.log else ''}",
          f"{k.get(_classical(k.mode)):.4g}", cell(b, k.name), cell(ship, k.name),
          f"{imp[k.name]:.3f}" if k.name in imp else "-")
         for k in sorted(space.knobs(), key=lambda k: -imp.get(k.name, -1.0))]))
    lines += ["", *[f"![{p.stem}]({p.name})" for p in plots], ""]
    path = out / "sensitivity.md"
    path.write_text("\n".join(lines))
    payload: dict[str, Any] = {"study": study.study_name, "evaluator": evaluator,
                               "importances": imp,
                               "best_trial": None if b is None else b.number,
                               "shipped_trial": shipped_trial}
    (out / "importances.json").write_text(json.dumps(payload, indent=1) + "\n")
    return path
