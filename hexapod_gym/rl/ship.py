"""Ship a trained run as a named policy in ``baselines/`` (model, VecNormalize, provenance).

    python -m hexapod_gym.rl.ship runs/ppo_seed0 --name ppo_residual [--final] [--residual-modes walking]

By default the best model on the held-out evaluation fields (EvalCallback's ``best/``) is
shipped; ``--final`` ships the last one. The run's provenance is copied and extended with which
model was selected and from where, so the shipped folder is self-describing. ``--residual-modes``
writes the folder's ``deploy.json`` (:mod:`hexapod_gym.policies.resolver`): the controller modes
the residual acts in, the base controller alone in the others.

Several training seeds of one recipe ship as one policy (``ship_seeds``)::

    python -m hexapod_gym.rl.ship runs/r_seed0:final runs/r_seed1 runs/r_seed2 --name N \
        --top-seed 2 --selected "why each model" --seed-selection "why seed 2"

Each run goes to ``baselines/N/seeds/seed<k>`` (k: the run's training seed, from its
provenance; ``:final`` / ``:best`` after a run picks its model, else ``--final`` decides) and the
``--top-seed`` one also to ``baselines/N`` itself, which is what the name loads; its provenance
lists the seeds (``hexapod-gym evaluate --groups N=...`` pools them).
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

#: Shipped policies must stay small (issue 5: a few MB at most): each model folder (a policy's
#: own, and each of its ``seeds/`` separately; the wheel carries only the policy's own).
MAX_SHIPPED_BYTES = 5 * 1024 * 1024

#: A kept training curve has at most this many points: longer ones are averaged over runs of
#: consecutive points (a 32-robot mixture logs ~900 points of 131 tags, 1.1 MB of JSON).
MAX_CURVE_POINTS = 300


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


def thin_curve(points: list[list[float]], max_points: int = MAX_CURVE_POINTS) -> list[list[float]]:
    """``points`` ([[step, value], ...], in step order) with at most ``max_points`` points: runs
    of ``ceil(n / max_points)`` consecutive points become one, at the run's last step with its
    mean value (the curve's last point stays last). Shorter curves are returned as they are."""
    if max_points < 1:
        raise ValueError(f"max_points must be >= 1, got {max_points}")
    n = len(points)
    if n <= max_points:
        return points
    k = -(-n // max_points)
    return [[points[min(i + k, n) - 1][0],
             sum(v for _, v in points[i:i + k]) / len(points[i:i + k])] for i in range(0, n, k)]


def training_curves(run_dir: Path) -> dict[str, list[list[float]]]:
    """``{tag: [[step, value], ...]}`` of the kept scalars (:func:`kept_curve`) in ``run_dir/tb``
    (every event file, in step order, thinned to :data:`MAX_CURVE_POINTS`); {} when there is no
    log or no TensorBoard."""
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
    return {t: thin_curve(sorted(v)) for t, v in sorted(out.items())}


def ship(run_dir: Path, name: str, final: bool = False, dest_root: Path = BASELINES_DIR,
         residual_modes: Sequence[str] | None = None, selected: str | None = None) -> Path:
    """Copy ``run_dir``'s best (or final) model into ``dest_root/name``; returns that folder.
    ``residual_modes``: the controller modes ("standing" / "walking") the residual acts in,
    written as the folder's ``deploy.json`` (None: all, and no file). ``selected``: why this
    model was kept, for the provenance (default: which of the two it is)."""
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
    which = ("final model" if final else
             "best mean return on the held-out evaluation fields (EvalCallback)")
    prov["shipped"] = {"name": name, "source_run": str(run_dir),
                       "selected": which if selected is None else f"{which}: {selected}"}
    (dest / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")
    size = sum(f.stat().st_size for f in dest.rglob("*")
               if f.is_file() and "seeds" not in f.relative_to(dest).parts[:1])
    if size > MAX_SHIPPED_BYTES:
        raise ValueError(f"{dest} is {size / 1e6:.1f} MB, more than the 5 MB a shipped policy may be")
    return dest


def run_seed(run_dir: Path) -> int:
    """The training seed of a finished run (its provenance's ``seed``)."""
    prov_path = Path(run_dir) / "provenance.json"
    if not prov_path.is_file():
        raise FileNotFoundError(f"{prov_path} missing: is the run finished?")
    seed = json.loads(prov_path.read_text()).get("seed")
    if not isinstance(seed, int):
        raise ValueError(f"{prov_path} names no integer training seed (got {seed!r})")  # noqa: TRY004 - a file's content
    return seed


def ship_seeds(runs: Sequence[tuple[Path, bool]], name: str, top_seed: int,
               seed_selection: str, dest_root: Path = BASELINES_DIR,
               residual_modes: Sequence[str] | None = None,
               selected: str | None = None) -> Path:
    """Ship the training seeds of one recipe as one policy; returns ``dest_root/name``.

    ``runs``: (run folder, final?) per seed. Each is shipped as ``name/seeds/seed<k>`` (k its
    training seed), and seed ``top_seed`` once more as ``name`` itself, whose provenance adds
    ``seeds`` (the seed folders, relative to the repository as the name's other provenance
    paths) and ``seed_selection`` (why that seed is the name's). ``selected`` goes into every
    copy's provenance (why each seed's model was kept). A repeated seed, a ``top_seed`` that is
    not one of them or a stale seed folder from an earlier ship is a ValueError, before anything
    is copied."""
    if not runs:
        raise ValueError("ship_seeds: no runs")
    seeds = [run_seed(r) for r, _ in runs]
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"ship_seeds: runs repeat a training seed ({seeds})")
    if top_seed not in seeds:
        raise ValueError(f"ship_seeds: top seed {top_seed} is not one of the runs' seeds {seeds}")
    if residual_modes is not None:
        check_residual_modes(residual_modes)
    root = Path(dest_root) / name
    stale = sorted(p.name for p in (root / "seeds").glob("seed*")
                   if p.name not in {f"seed{k}" for k in seeds})
    if stale:
        raise ValueError(f"ship_seeds: {root / 'seeds'} holds {stale}, which these runs do not "
                         "replace; remove them first")
    folders = []
    for (run_dir, final), seed in zip(runs, seeds, strict=True):
        folders.append(ship(run_dir, f"seed{seed}", final=final, dest_root=root / "seeds",
                            residual_modes=residual_modes, selected=selected))
    top_run, top_final = runs[seeds.index(top_seed)]
    dest = ship(top_run, name, final=top_final, dest_root=dest_root,
                residual_modes=residual_modes, selected=selected)
    prov = json.loads((dest / "provenance.json").read_text())
    prov["shipped"]["seed_selection"] = seed_selection
    prov["shipped"]["seeds"] = [f"{dest_root.name}/{name}/seeds/{f.name}" for f in folders]
    (dest / "provenance.json").write_text(json.dumps(prov, indent=2) + "\n")
    return dest


def _run_and_model(token: str, final: bool) -> tuple[Path, bool]:
    """``RUN``, ``RUN:final`` or ``RUN:best`` -> (RUN, final?)."""
    head, sep, tail = token.rpartition(":")
    if sep and tail in ("final", "best"):
        return Path(head), tail == "final"
    return Path(token), final


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", nargs="+",
                    help="a run folder; several: the seeds of one recipe (RUN:final / RUN:best "
                         "picks a run's model)")
    ap.add_argument("--name", required=True)
    ap.add_argument("--top-seed", type=int, default=None,
                    help="with several runs: the training seed the name itself loads")
    ap.add_argument("--selected", default=None, help="why each model was kept (provenance)")
    ap.add_argument("--seed-selection", default=None,
                    help="with several runs: why --top-seed is the name's (provenance)")
    ap.add_argument("--final", action="store_true", help="ship the last model, not the best")
    ap.add_argument("--residual-modes", nargs="+", default=None, metavar="MODE",
                    choices=MODES,
                    help="the controller modes the residual acts in (deploy.json; default all)")
    args = ap.parse_args(argv)
    runs = [_run_and_model(t, args.final) for t in args.run]
    if len(runs) == 1:
        if args.top_seed is not None or args.seed_selection is not None:
            ap.error("--top-seed and --seed-selection go with several runs (the seeds of a recipe)")
        (run, final), = runs
        dest = ship(run, args.name, final, dest_root=BASELINES_DIR,
                    residual_modes=args.residual_modes, selected=args.selected)
    else:
        if args.top_seed is None or args.seed_selection is None:
            ap.error("several runs need --top-seed and --seed-selection")
        dest = ship_seeds(runs, args.name, args.top_seed, args.seed_selection,
                          dest_root=BASELINES_DIR, residual_modes=args.residual_modes,
                          selected=args.selected)
    print(f"shipped {', '.join(args.run)} as {dest}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
