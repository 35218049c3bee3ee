"""From a study to a shipped policy: the best trials, their check on the VALIDATION pool, and
the ``classical_tuned`` folder (``params.json`` + ``provenance.json``)."""

from __future__ import annotations

import json
import logging
import math
import subprocess
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from hexapod_gym import resources
from hexapod_gym._version import __version__
from hexapod_gym.control.params import PostureParams, params_for
from hexapod_gym.control.params_io import PARAMS_FILE, write_params_file
from hexapod_gym.tuning import objective as obj
from hexapod_gym.tuning import space

log = logging.getLogger(__name__)

PROVENANCE_FILE = "provenance.json"


def _complete(study) -> list:
    import optuna

    return [t for t in study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
            if t.value is not None and math.isfinite(t.value)]


def ranked(study, feasible_only: bool = True) -> list:
    """Complete trials by training score, best first (feasible ones only by default)."""
    trials = _complete(study)
    if feasible_only:
        trials = [t for t in trials if t.user_attrs.get("feasible", False)]
    return sorted(trials, key=lambda t: (t.value, t.number))


def classical_trial(study):
    """The enqueued trial with the dissertation's gains (None if it has not finished)."""
    return next((t for t in _complete(study) if t.user_attrs.get("classical")), None)


def summary(study) -> str:
    """A few lines: trials, the classical score, the best feasible trial."""
    done = _complete(study)
    best = ranked(study)
    ref = classical_trial(study)
    lines = [(f"tune: study {study.study_name!r}: {len(study.trials)} trials, {len(done)} complete, "
             f"{len(best)} feasible (no fall, >= 95 % distance)")]
    if ref is not None:
        lines.append(f"  classical (trial {ref.number}): score {ref.value:.4f}")
    if best:
        b = best[0]
        lines.append(f"  best feasible: trial {b.number} score {b.value:.4f} (walking "
                     f"{b.user_attrs.get('walking', float('nan')):.3f}, standing "
                     f"{b.user_attrs.get('standing', float('nan')):.3f})")
    return "\n".join(lines)


def sets_of(trial, modes: tuple[str, ...] = space.MODES) -> dict[str, PostureParams]:
    """The two parameter sets of a trial's knob values; modes not in ``modes`` keep the
    dissertation's set."""
    values = {k: float(v) for k, v in trial.params.items()}
    space.check_bounds(values)
    return {m: space.apply(m, values) if m in modes else params_for(m)  # type: ignore[arg-type]
            for m in space.MODES}


def _git_commit() -> str | None:
    root = resources.source_root()
    if root is None:
        return None
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--",
                                "hexapod_gym"], capture_output=True, text=True, timeout=10,
                               check=False).stdout.strip()
        return out + ("-dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return None


def _relative(url: str) -> str:
    """A storage URL without machine paths (a SQLite file relative to the working folder)."""
    if url.startswith("sqlite:///") and not url.startswith("sqlite:////"):
        return url
    if url.startswith("sqlite:////"):
        path = Path(url[len("sqlite:///"):])
        try:
            return "sqlite:///" + path.relative_to(Path.cwd()).as_posix()
        except ValueError:
            return "sqlite:///" + path.name
    return url.split("@")[-1]  # no credentials


def _run_set(job) -> dict[str, dict]:
    episodes, sets = job
    return obj.run_set(episodes, sets)


def validate_and_ship(study, spec, cfg: obj.ObjectiveConfig, folder: Path, top: int = 3,
                      n_fields: int = 10, progress: bool = True, workers: int = 1,
                      modes: tuple[str, ...] = space.MODES) -> Path:
    """Check the ``top`` best feasible trials (and the classical gains) on ``n_fields`` fields
    of the VALIDATION pool and the step tests (in ``workers`` processes), and write the
    feasible one with the lowest validation score to ``folder``. Only the sets of ``modes``
    are the trial's; the others stay the dissertation's (e.g. ``("walking",)`` when the tuned
    standing set loses a dissertation criterion, :mod:`hexapod_gym.tuning.criteria`).
    Returns the folder."""
    bad = [m for m in modes if m not in space.MODES]
    if bad or not modes:
        raise ValueError(f"modes must be a non-empty subset of {space.MODES}, got {modes}")
    candidates = ranked(study)[:top]
    if not candidates:
        raise RuntimeError(f"study {study.study_name!r} has no feasible complete trial to ship")
    episodes = obj.validation_episodes(cfg, n_fields)
    if progress:
        log.info(f"tune: validating trials {[t.number for t in candidates]} on {len(episodes)} "
                 f"validation episodes ...")
    t0 = time.time()
    jobs = [(episodes, None)] + [(episodes, sets_of(t, modes)) for t in candidates]
    if workers <= 1:
        runs = [_run_set(j) for j in jobs]
    else:
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=get_context("spawn")) as pool:
            runs = list(pool.map(_run_set, jobs))
    reference = runs[0]
    checked = []
    for t, metrics in zip(candidates, runs[1:]):
        s = obj.score(cfg, episodes, metrics, reference)
        checked.append((t, s))
        if progress:
            log.info(f"  trial {t.number}: training {t.value:.4f} validation {s.value:.4f} "
                     f"(walking {s.walking:.3f}, standing {s.standing:.3f}, falls {s.falls}, "
                     f"distance {s.distance_fraction:.3f})")
    feasible = [(t, s) for t, s in checked if s.feasible] or checked
    winner, wscore = min(feasible, key=lambda ts: (ts[1].value, ts[0].number))
    folder = Path(folder)
    write_params_file(folder / PARAMS_FILE, sets_of(winner, modes))
    on_family = (f" on {cfg.plants} plants per episode of the plant family {cfg.family} (the "
                 "score averaged over them)") if cfg.plants else " on the nominal plant"
    prov: dict[str, Any] = {
        "policy": folder.name,
        "kind": "classical",
        "description": "classical posture controller (Tikam 2018, Ch. 6-7) with gains and "
                       "limits tuned by hexapod-gym tune (Optuna) on the training terrain pool"
                       + on_family,
        "study_name": study.study_name,
        "storage": _relative(spec.storage),
        "sampler": study.user_attrs.get("sampler", spec.sampler),
        "sampler_seed": spec.seed,
        "trials": len(study.trials),
        "complete_trials": len(_complete(study)),
        "trial": winner.number,
        "tuned_modes": list(modes),
        "training_score": winner.value,
        "classical_training_score": getattr(classical_trial(study), "value", None),
        "objective": cfg.to_dict(),
        "training_field_seeds": study.user_attrs.get("field_seeds"),
        "validation_field_seeds": sorted({e.env_kwargs["terrain_seed"] for e in episodes
                                          if e.walks}),
        "plant_seeds": {"training": sorted({e.seed for e in obj.training_episodes(cfg)}),
                        "validation": sorted({e.seed for e in episodes})} if cfg.plants else None,
        "validation": [{"trial": t.number, "training_score": t.value, "score": s.value,
                        "walking": s.walking, "standing": s.standing, "falls": s.falls,
                        "distance_fraction": s.distance_fraction} for t, s in checked],
        "validation_score": wscore.value,
        "values": {k: v for k, v in winner.params.items() if k.split(".", 1)[0] in modes},
        "classical_values": space.classical_values(),
        "commit": _git_commit(),
        "hexapod_gym_version": __version__,
        "validation_wall_s": time.time() - t0,
    }
    (folder / PROVENANCE_FILE).write_text(json.dumps(prov, indent=1, default=float) + "\n")
    if progress:
        log.info(f"tune: shipped trial {winner.number} (validation score {wscore.value:.4f}, "
                 f"classical 1.0) to {folder}")
    return folder


def shipped_trial(policy: str, study) -> int | None:
    """The trial of ``study`` that the tuned ``policy`` (folder or baselines/ name) ships, if
    its provenance names this study."""
    from hexapod_gym.control.params_io import tuned_policy_dir

    folder = tuned_policy_dir(policy)
    prov = None if folder is None else folder / PROVENANCE_FILE
    if prov is None or not prov.is_file():
        return None
    data = json.loads(prov.read_text())
    if data.get("study_name") != study.study_name or not 0 <= data.get("trial", -1) < len(
            study.trials):
        return None
    return int(data["trial"])
