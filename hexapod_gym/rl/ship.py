"""Ship a trained run as a named policy in ``baselines/`` (model, VecNormalize, provenance).

    python -m hexapod_gym.rl.ship runs/ppo_seed0 --name ppo_residual [--final] [--residual-modes walking]

By default the best model on the held-out evaluation fields (EvalCallback's ``best/``) is
shipped; ``--final`` ships the last one. The run's provenance is copied and extended with which
model was selected and from where, so the shipped folder is self-describing. ``--residual-modes``
writes the folder's ``deploy.json`` (:mod:`hexapod_gym.policies.resolver`): the controller modes
the residual acts in, the base controller alone in the others.
"""

from __future__ import annotations

import argparse
import json
import shutil
from collections.abc import Sequence
from pathlib import Path

from hexapod_gym import resources
from hexapod_gym.control.params_io import MODES, check_residual_modes, write_residual_modes

BASELINES_DIR = resources.baselines_dir()

#: Shipped policies must stay small (issue 5: a few MB at most).
MAX_SHIPPED_BYTES = 5 * 1024 * 1024


#: The training scalars a shipped folder keeps (from the run's TensorBoard log), beside the
#: validation curve: the reward terms, the episode posture metrics and SB3's mean return.
TRAINING_CURVES = "training_curves.json"
CURVE_TAGS = ("rollout/ep_rew_mean", "reward_terms/", "posture/rms_", "posture/max_abs_",
              "posture/fell", "posture/distance_x_m", "curriculum/")


def kept_curve(tag: str) -> bool:
    """Whether :func:`training_curves` keeps ``tag``: one of :data:`CURVE_TAGS`, or its per-group
    form of a task mixture (``posture/<group>/rms_roll_deg``, ``reward_terms/<group>/tilt``)."""
    if tag.startswith(CURVE_TAGS):
        return True
    head, _, rest = tag.partition("/")
    group, _, metric = rest.partition("/")
    return bool(group and metric) and head in ("posture", "reward_terms") and \
        f"{head}/{metric}".startswith(CURVE_TAGS)


def training_curves(run_dir: Path) -> dict[str, list[list[float]]]:
    """``{tag: [[step, value], ...]}`` of the kept scalars (:func:`kept_curve`) in ``run_dir/tb``
    (every event file, in step order); {} when there is no log or no TensorBoard."""
    files = sorted((Path(run_dir) / "tb").glob("*/events.out.tfevents.*"))
    if not files:
        return {}
    try:
        from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    except ImportError:  # pragma: no cover - the rl extra brings tensorboard
        return {}
    out: dict[str, list[list[float]]] = {}
    for f in files:
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags().get("scalars", []):
            if kept_curve(tag):
                out.setdefault(tag, []).extend([float(e.step), float(e.value)]
                                               for e in acc.Scalars(tag))
    return {t: sorted(v) for t, v in sorted(out.items())}


def ship(run_dir: Path, name: str, final: bool = False, dest_root: Path = BASELINES_DIR,
         residual_modes: Sequence[str] | None = None) -> Path:
    """Copy ``run_dir``'s best (or final) model into ``dest_root/name``; returns that folder.
    ``residual_modes``: the controller modes ("standing" / "walking") the residual acts in,
    written as the folder's ``deploy.json`` (None: all, and no file)."""
    run_dir = Path(run_dir)
    if residual_modes is not None:
        check_residual_modes(residual_modes)  # before anything is copied
    prov_path = run_dir / "provenance.json"
    if not prov_path.is_file():
        raise FileNotFoundError(f"{prov_path} missing: is the run finished?")
    if final:
        model, vecnorm = run_dir / "model.zip", run_dir / "vecnormalize.pkl"
    else:
        model, vecnorm = run_dir / "best" / "best_model.zip", run_dir / "best" / "vecnormalize.pkl"
    for f in (model, vecnorm):
        if not f.is_file():
            raise FileNotFoundError(f"{f} missing")
    dest = Path(dest_root) / name
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(model, dest / "model.zip")
    shutil.copyfile(vecnorm, dest / "vecnormalize.pkl")
    base = run_dir / "params.json"  # the tuned gains a residual was trained on (rl.training)
    if base.is_file():
        shutil.copyfile(base, dest / "params.json")
    curve = run_dir / "eval" / "evaluations.npz"  # the learning curve, for `hexapod-gym evaluate`
    if curve.is_file():
        (dest / "eval").mkdir(exist_ok=True)
        shutil.copyfile(curve, dest / "eval" / "evaluations.npz")
    curves = training_curves(run_dir)
    if curves:
        (dest / "eval").mkdir(exist_ok=True)
        (dest / "eval" / TRAINING_CURVES).write_text(json.dumps(curves) + "\n")
    # None also removes the deploy.json of an earlier, gated copy shipped under this name
    write_residual_modes(dest, residual_modes)
    prov = json.loads(prov_path.read_text())
    prov["shipped"] = {"name": name, "source_run": str(run_dir),
                       "selected": "final model" if final else
                       "best mean return on the held-out evaluation fields (EvalCallback)"}
    (dest / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")
    size = sum(f.stat().st_size for f in dest.rglob("*") if f.is_file())
    if size > MAX_SHIPPED_BYTES:
        raise ValueError(f"{dest} is {size / 1e6:.1f} MB, more than the 5 MB a shipped policy may be")
    return dest


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--name", required=True)
    ap.add_argument("--final", action="store_true", help="ship the last model, not the best")
    ap.add_argument("--residual-modes", nargs="+", default=None, metavar="MODE",
                    choices=MODES,
                    help="the controller modes the residual acts in (deploy.json; default all)")
    args = ap.parse_args(argv)
    dest = ship(args.run, args.name, args.final, residual_modes=args.residual_modes)
    print(f"shipped {args.run} as {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
