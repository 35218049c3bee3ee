"""The Optuna study of the classical baseline: storage, sampler, trials, workers.

A study lives in an Optuna RDB storage (SQLite by default), so it is resumable - running the
same command again loads the study and adds trials - and shareable: several worker processes
(``workers``), or Ray tasks on a cluster (``ray_address``, with a storage every node reaches,
e.g. PostgreSQL), run trials against the same storage. The objective's configuration and the
classical reference metrics are stored with the study at creation (``user_attrs``), so every
later worker and resume scores trials exactly the same way; the dissertation's gains are
enqueued as trial 0.
"""

from __future__ import annotations

import logging
import math
import os
import time
import warnings
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from hexapod_gym.tuning import objective as obj
from hexapod_gym.tuning import space

log = logging.getLogger(__name__)

SAMPLERS = ("tpe", "cmaes", "random")
#: Storage URL schemes accepted (SQLAlchemy dialects Optuna's RDBStorage supports).
STORAGE_SCHEMES = ("sqlite", "postgresql", "mysql")


def _optuna():
    """Optuna (the tune extra; a missing module is named by the CLI with its extra)."""
    import optuna

    return optuna


def check_storage_url(url: str) -> str:
    """``url`` if it is an RDB URL Optuna can open (``sqlite:///path``, ``postgresql://...``,
    ``mysql://...``); ValueError naming the problem otherwise. Creates a SQLite file's folder."""
    if not isinstance(url, str) or "://" not in url:
        raise ValueError(f"storage {url!r}: expected an RDB URL such as "
                         "sqlite:///results/tune/study.db or postgresql://user@host/db")
    scheme = url.split("://", 1)[0].split("+", 1)[0]
    if scheme not in STORAGE_SCHEMES:
        raise ValueError(f"storage {url!r}: scheme {scheme!r} is not one of {STORAGE_SCHEMES}")
    if scheme == "sqlite":
        path = url.split("://", 1)[1]
        if not path.startswith("/") or path in ("/", "/:memory:"):
            raise ValueError(f"storage {url!r}: a SQLite study needs a file, "
                             "sqlite:///relative/path.db or sqlite:////absolute/path.db")
        Path(path[1:]).parent.mkdir(parents=True, exist_ok=True)
    return url


#: Worker heartbeat [s] and the silence after which a RUNNING trial counts as dead (a killed
#: run's trials are then marked FAIL, so a resumed study counts them right).
HEARTBEAT_S = 60
GRACE_S = 600


def make_storage(url: str):
    """Optuna RDBStorage of ``url`` with worker heartbeats (SQLite waits up to 60 s for a lock
    held by another worker)."""
    optuna = _optuna()
    check_storage_url(url)
    kwargs = {"connect_args": {"timeout": 60}} if url.startswith("sqlite") else {}
    with warnings.catch_warnings():  # heartbeats are marked experimental
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.storages.RDBStorage(url, engine_kwargs=kwargs,
                                          heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S)


def make_sampler(name: str, seed: int | None):
    """The sampler ``name``: "tpe" (default; multivariate, constant liar for parallel workers),
    "cmaes" (needs the ``cmaes`` package) or "random"."""
    optuna = _optuna()
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, multivariate=True, constant_liar=True,
                                          n_startup_trials=10)
    if name == "cmaes":
        import cmaes  # noqa: F401 - CmaEsSampler's backend (the tune extra)
        return optuna.samplers.CmaEsSampler(seed=seed, x0=space.classical_values(),
                                            warn_independent_sampling=False)
    if name == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise ValueError(f"sampler {name!r}: one of {SAMPLERS}")


@dataclass(frozen=True)
class StudySpec:
    """Where a study lives and how it samples."""

    storage: str
    study_name: str
    sampler: str = "tpe"
    seed: int = 0


def open_study(spec: StudySpec, cfg: obj.ObjectiveConfig | None = None, worker: int = 0,
               progress: bool = True, warm_start: tuple[str, ...] = ()):
    """Load the study, or create it: store ``cfg`` and the classical reference metrics, and
    enqueue the dissertation's gains, then the knob values of each ``warm_start`` policy
    (e.g. "classical_tuned"; checked before anything runs). On resume ``cfg`` must equal the stored one (None takes
    the stored one). Returns (study, the objective configuration in force)."""
    optuna = _optuna()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = make_storage(spec.storage)
    # A resumed run or another worker must not replay the first run's random draws: the
    # sampler seed moves on with the worker index and the trials already in the study.
    try:
        existing = len(storage.get_all_trials(storage.get_study_id_from_name(spec.study_name),
                                              deepcopy=False))
    except KeyError:
        existing = 0
    sampler = make_sampler(spec.sampler, spec.seed + 1000 * worker + existing)
    study = optuna.create_study(storage=storage, study_name=spec.study_name, sampler=sampler,
                                direction="minimize", load_if_exists=True)
    stored = study.user_attrs.get("objective")
    if stored is None:
        cfg = cfg or obj.ObjectiveConfig()
        starts = {name: space.policy_values(name, cfg.modes) for name in warm_start}
        episodes = obj.training_episodes(cfg)
        if progress:
            log.info(f"tune: new study {spec.study_name!r}: classical reference on "
                     f"{len(episodes)} training episodes ...")
        reference = obj.run_set(episodes, None)
        study.set_user_attr("reference", reference)
        study.set_user_attr("field_seeds", sorted({e.env_kwargs["terrain_seed"] for e in episodes
                                                   if e.walks}))
        study.set_user_attr("sampler", spec.sampler)
        study.set_user_attr("objective", cfg.to_dict())  # last: marks the study complete
        study.enqueue_trial(space.classical_values(cfg.modes), user_attrs={"classical": True})
        for name, values in starts.items():
            study.enqueue_trial(values, user_attrs={"warm_start": name})
        return study, cfg
    stored_cfg = obj.ObjectiveConfig.from_dict(stored)
    if cfg is not None and cfg != stored_cfg:
        diff = {k: (v, stored[k]) for k, v in cfg.to_dict().items() if stored[k] != v}
        raise ValueError(f"study {spec.study_name!r} was created with another objective "
                         f"(given vs stored: {diff}); use a new --study-name or the same "
                         "options")
    return study, stored_cfg


def make_objective(cfg: obj.ObjectiveConfig, reference: dict[str, dict]):
    """The Optuna objective: draw the knobs, run the training episodes, score them."""
    episodes = obj.training_episodes(cfg)

    def objective(trial) -> float:
        values = space.suggest(trial, cfg.modes)
        try:
            sets = {m: space.apply(m, values) for m in space.MODES}
            metrics = obj.run_set(episodes, sets)
        except (ValueError, FloatingPointError) as exc:
            trial.set_user_attr("error", str(exc))
            return obj.INVALID_SCORE
        s = obj.score(cfg, episodes, metrics, reference)
        trial.set_user_attr("walking", s.walking)
        trial.set_user_attr("standing", s.standing)
        trial.set_user_attr("falls", s.falls)
        trial.set_user_attr("distance_fraction", s.distance_fraction)
        trial.set_user_attr("feasible", s.feasible)
        trial.set_user_attr("parts", s.parts)
        return s.value

    return objective


def _fmt(x: Any) -> str:
    return f"{x:.3f}" if isinstance(x, float) and math.isfinite(x) else str(x)


def _progress_callback(worker: int, t0: float):
    def report(study, trial) -> None:
        try:
            best = study.best_trial
            best_txt = f"best {best.value:.4f} (#{best.number})"
        except ValueError:
            best_txt = "best -"
        ua = trial.user_attrs
        log.info(f"[tune w{worker} {time.time() - t0:6.0f}s] trial {trial.number} "
                 f"{trial.state.name.lower()} score {_fmt(trial.value)} walk "
                 f"{_fmt(ua.get('walking'))} stand {_fmt(ua.get('standing'))} falls "
                 f"{ua.get('falls', '-')} dist {_fmt(ua.get('distance_fraction'))} | {best_txt}")
    return report


def run_worker(spec: StudySpec, target_trials: int, deadline: float, worker: int = 0,
               progress: bool = True) -> int:
    """Run trials of the stored study until it holds ``target_trials`` finished trials or the
    wall clock passes ``deadline`` (time.time()); returns the trials this worker ran."""
    optuna = _optuna()
    study, cfg = open_study(spec, None, worker, progress=False)
    objective = make_objective(cfg, study.user_attrs["reference"])
    done = {optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL,
            optuna.trial.TrialState.PRUNED}
    callbacks = [optuna.study.MaxTrialsCallback(target_trials, states=tuple(done))]
    if progress:
        callbacks.append(_progress_callback(worker, time.time()))
    before = len(study.get_trials(deepcopy=False))
    remaining = deadline - time.time()
    if remaining <= 0 or _finished(study, done) >= target_trials:
        return 0
    study.optimize(objective, timeout=remaining, callbacks=callbacks, catch=(RuntimeError,),
                   gc_after_trial=False)
    return len(study.get_trials(deepcopy=False)) - before


def _finished(study, states) -> int:
    return len(study.get_trials(deepcopy=False, states=tuple(states)))


def _worker_entry(spec: StudySpec, target: int, deadline: float, worker: int,
                  progress: bool) -> None:
    os.environ.setdefault("PYTHONHASHSEED", "0")
    if progress:  # a worker process is the front-end's hand: show its progress records
        from hexapod_gym._log import show_progress

        show_progress()
    run_worker(spec, target, deadline, worker, progress)


def run_study(spec: StudySpec, cfg: obj.ObjectiveConfig | None, n_trials: int,
              timeout_s: float | None, workers: int = 1, ray_address: str | None = None,
              progress: bool = True, warm_start: tuple[str, ...] = ()):
    """Create or resume the study and add ``n_trials`` trials (stopping early at
    ``timeout_s`` wall seconds), over ``workers`` processes or Ray tasks; a new study starts
    with the dissertation's gains and the ``warm_start`` policies' (:func:`open_study`).
    Returns the study."""
    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise ValueError(f"n_trials must be an integer >= 1, got {n_trials!r}")
    if timeout_s is not None and not timeout_s > 0:
        raise ValueError(f"timeout_s must be > 0, got {timeout_s}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    optuna = _optuna()
    study, _ = open_study(spec, cfg, 0, progress, warm_start)
    states = (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL,
              optuna.trial.TrialState.PRUNED)
    # Trials a killed run left RUNNING are failed by the heartbeat check once GRACE_S passed.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)
    start = _finished(study, states)
    target = start + n_trials
    deadline = time.time() + (timeout_s if timeout_s is not None else 10 * 365 * 86400)
    if progress:
        log.info(f"tune: study {spec.study_name!r} at {spec.storage}: {start} trials so far, "
                 f"running to {target} ({workers} {'Ray task' if ray_address else 'worker'}(s), "
                 f"sampler {spec.sampler}"
                 + (f", wall budget {timeout_s:.0f} s" if timeout_s else "") + ")")
    if ray_address is not None:
        _run_ray(spec, target, deadline, workers, ray_address, progress)
    elif workers == 1:
        run_worker(spec, target, deadline, 0, progress)
    else:
        ctx = get_context("spawn")
        procs = [ctx.Process(target=_worker_entry, args=(spec, target, deadline, w, progress))
                 for w in range(workers)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        bad = [p.exitcode for p in procs if p.exitcode != 0]
        if bad:
            raise RuntimeError(f"tune: {len(bad)} worker(s) failed (exit codes {bad})")
    study, _ = open_study(spec, None, 0, progress=False)
    return study


def _run_ray(spec: StudySpec, target: int, deadline: float, workers: int, address: str,
             progress: bool) -> None:
    """``workers`` Ray tasks (:func:`hexapod_gym._cluster.ray_map`), each a worker on the
    shared storage until the study has ``target`` trials."""
    from functools import partial

    from hexapod_gym._cluster import ray_map

    if spec.storage.startswith("sqlite"):
        log.warning("tune: note - a SQLite storage works on a Ray cluster only when every node "
                    "sees the same file; use a PostgreSQL/MySQL --storage across machines")
    ray_map(partial(_ray_worker, spec, target, deadline, progress), range(workers), address)


def _ray_worker(spec: StudySpec, target: int, deadline: float, progress: bool,
                worker: int) -> None:
    _worker_entry(spec, target, deadline, worker, progress)
