"""Hyperparameter files that rl-baselines3-zoo reads too: one YAML per algorithm, keyed by env id.

    PhantomXPosture-v0:                       # what rl_zoo3 reads (and hexapod_gym.rl.train)
      n_envs: 2                               # robots in all
      n_timesteps: 3000000
      policy: hexapod_gym.rl.residual_init.ResidualPPOPolicy   # starts at the classical controller
      normalize: true                         # VecNormalize (observations and rewards)
      env_wrapper:
        - hexapod_gym.rl.wrappers.ActionRepeat: {repeat: 5}   # decide at 20 Hz
      callback:
        - hexapod_gym.rl.training.StopAfterWallTime: {minutes: 55}
      env_kwargs: {terrain: random_blocks, terrain_seeds: "0-9999", ...}   # gym.make kwargs
      learning_rate: 3.0e-4
      policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
      ...                                     # any other keyword of the SB3 algorithm
    hexapod_gym:                              # pipeline settings rl_zoo3 does not read
      PhantomXPosture-v0:
        robots_per_process: 1                 # robots per worker (the batched vector env)
        learner_threads: 1                    # torch threads of the learner (default 1)
        eval_env_kwargs: {terrain_seeds: "10000-10099"}   # the validation pool
        eval_freq: 16000
        n_eval_episodes: 3
        checkpoint_freq: 20000
        task_mixture:                         # optional: robot groups, each its own task
          - {name: blocks, robots: 1}         # (hexapod_gym.rl.mixture)
          - {name: flat, robots: 1, env_kwargs: {task: walk_flat, terrain_seeds: null}}

rl_zoo3 reads only the env id's entry, so ``python -m rl_zoo3.train --algo ppo --env
PhantomXPosture-v0 --gym-packages hexapod_gym -conf train/ppo.yml`` trains the same
configuration (its evaluation and checkpoints come from its own flags: ``--eval-freq``,
``--eval-episodes``, ``--save-freq``, ``--eval-env-kwargs``). The older keys ``action_repeat``,
``max_wall_minutes``, ``eval_env_kwargs``, ``eval_freq``, ``n_eval_episodes`` and
``checkpoint_freq`` inside the entry are still read here, but rl_zoo3 would pass them to the
algorithm and fail. ``policy_kwargs`` may be a string holding a Python ``dict(...)``
expression (as in rl_zoo3); it is evaluated with only ``dict`` and ``torch.nn`` activation names
in scope. ``{range: [a, b]}`` still stands for ``list(range(a, b))``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("ppo", "sac")
#: Keys that configure the experiment rather than the SB3 algorithm.
_EXPERIMENT_KEYS = ("n_envs", "robots_per_process", "learner_threads", "n_timesteps", "policy",
                    "normalize", "env_kwargs", "eval_env_kwargs", "eval_freq", "n_eval_episodes",
                    "checkpoint_freq", "action_repeat", "max_wall_minutes", "task_mixture")
#: Top-level section of pipeline-only settings (rl_zoo3 reads only the env id's entry).
PIPELINE_SECTION = "hexapod_gym"
#: The rl_zoo3 env wrapper and callback this trainer understands, by dotted name.
ACTION_REPEAT = "hexapod_gym.rl.wrappers.ActionRepeat"
WALL_TIME_STOP = "hexapod_gym.rl.training.StopAfterWallTime"


@dataclass
class ExperimentConfig:
    """One (algorithm, env id) entry of a hyperparameter file."""

    algo: str
    env_id: str
    n_envs: int = 1
    #: PhantomXPosture-v0 with n_envs > 1: robots stepped by one batched vector env in each
    #: worker process (hexapod_gym.rl.vec_env), ceil(n_envs / robots_per_process) processes;
    #: 1 = one robot per process (the default layout), n_envs = all in one process.
    robots_per_process: int = 1
    #: torch intra-op threads of the learner process. 1: the env workers (and MuJoCo's batch
    #: threads) keep the other cores; torch's default (one per core) makes its threads spin
    #: against them and cuts PPO's decisions per second (``hexapod-gym training-speed``;
    #: figures: docs/results.md, "Performance").
    learner_threads: int = 1
    n_timesteps: int = 100_000
    policy: str = "MlpPolicy"
    normalize: bool = True
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 10_000
    n_eval_episodes: int = 3
    checkpoint_freq: int = 20_000
    #: Env steps per policy decision (hexapod_gym.rl.wrappers.ActionRepeat); 1 = none.
    action_repeat: int = 1
    #: Stop training (and save) after this many minutes of wall time; None = no limit.
    max_wall_minutes: float | None = None
    #: A task mixture: robot groups with their own env_kwargs over the entry's
    #: (:mod:`hexapod_gym.rl.mixture`); None = every robot runs ``env_kwargs``.
    task_mixture: list[dict[str, Any]] | None = None
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def robot_groups(self) -> list[Any] | None:
        """The task mixture's groups over the present ``env_kwargs`` and ``n_envs`` (checked,
        :func:`~hexapod_gym.rl.mixture.parse_task_mixture`); None without a mixture."""
        if self.task_mixture is None:
            return None
        from hexapod_gym.rl.mixture import parse_task_mixture

        return parse_task_mixture(self.task_mixture, self.n_envs, self.env_kwargs, self.source)

    def policy_class_or_name(self) -> Any:
        """``policy`` for the SB3 constructor: a dotted class path (rl_zoo3 style) imported to
        its class, an SB3 alias ("MlpPolicy") as it is."""
        if "." not in self.policy:
            return self.policy
        import importlib

        module, _, name = self.policy.rpartition(".")
        try:
            return getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as exc:
            raise ValueError(f"{self.source}: policy {self.policy!r} cannot be imported: "
                             f"{exc}") from None

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (for provenance files); long integer ranges written as "range(a, b)"."""
        d = dict(self.__dict__)
        for key in ("env_kwargs", "eval_env_kwargs"):
            d[key] = {k: _compact(v) for k, v in d[key].items()}
        d["algo_kwargs"] = {k: (repr(v) if not isinstance(v, (int, float, str, bool, list, dict,
                                                             type(None))) else v)
                            for k, v in self.algo_kwargs.items()}
        return d


def _compact(value: Any) -> Any:
    if (isinstance(value, list) and len(value) > 8 and all(isinstance(x, int) for x in value)
            and value == list(range(value[0], value[-1] + 1))):
        return f"range({value[0]}, {value[-1] + 1})"
    return value


def _eval_policy_kwargs(text: str) -> dict[str, Any]:
    from torch import nn

    scope = {"dict": dict, "nn": nn, "ReLU": nn.ReLU, "Tanh": nn.Tanh, "ELU": nn.ELU}
    value = eval(text, {"__builtins__": {}}, scope)
    if not isinstance(value, dict):
        raise TypeError(f"policy_kwargs must evaluate to a dict, got {value!r}")
    return value


def _expand_ranges(kwargs: dict[str, Any]) -> dict[str, Any]:
    """Replace ``{range: [a, b]}`` values (YAML has no range) by ``list(range(a, b))``."""
    out = {}
    for k, v in kwargs.items():
        if isinstance(v, dict) and set(v) == {"range"}:
            v = list(range(*v["range"]))
        out[k] = v
    return out


def load_config(path: str | Path, env_id: str, algo: str | None = None) -> ExperimentConfig:
    """Read the entry for ``env_id`` from a hyperparameter YAML file (``<algo>.yml``)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file not found: {path}")
    algo = (algo or path.stem).lower()
    if algo not in ALGOS:
        raise ValueError(f"unknown algorithm {algo!r}; choose one of {ALGOS}")
    data = yaml.safe_load(path.read_text()) or {}
    if env_id not in data:
        envs = sorted(k for k in data if k != PIPELINE_SECTION)
        raise KeyError(f"{path} has no entry for env {env_id!r} (its envs: "
                       f"{', '.join(envs) or 'none'})")
    entry = dict(data[env_id])
    pipeline = dict((data.get(PIPELINE_SECTION) or {}).get(env_id) or {})
    unknown = sorted(set(pipeline) - set(_EXPERIMENT_KEYS))
    if unknown:
        raise ValueError(f"{path}: unknown keys {unknown} in {PIPELINE_SECTION}.{env_id}")
    entry.update(_zoo_entries(entry, path))
    entry.update(pipeline)
    experiment = {k: entry.pop(k) for k in _EXPERIMENT_KEYS if k in entry}
    for key in ("env_kwargs", "eval_env_kwargs"):
        if key in experiment:
            experiment[key] = _expand_ranges(dict(experiment[key] or {}))
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = _eval_policy_kwargs(entry["policy_kwargs"])
    cfg = ExperimentConfig(algo=algo, env_id=env_id, algo_kwargs=entry, source=str(path),
                           **experiment)
    if cfg.n_envs < 1 or cfg.n_timesteps < 1:
        raise ValueError(f"n_envs and n_timesteps must be >= 1 in {path}")
    if isinstance(cfg.robots_per_process, bool) or not isinstance(cfg.robots_per_process, int) \
            or cfg.robots_per_process < 1:
        raise ValueError(f"robots_per_process must be an integer >= 1 in {path}, got "
                         f"{cfg.robots_per_process!r}")
    if isinstance(cfg.learner_threads, bool) or not isinstance(cfg.learner_threads, int) \
            or cfg.learner_threads < 1:
        raise ValueError(f"learner_threads must be an integer >= 1 in {path}, got "
                         f"{cfg.learner_threads!r}")
    if cfg.task_mixture is not None:
        cfg.robot_groups()  # checked now, before any process starts
    return cfg


def _named(item: Any, what: str, path: Path) -> tuple[str, dict[str, Any]]:
    """(dotted name, kwargs) of an rl_zoo3 wrapper/callback entry: "a.B" or {"a.B": {...}}."""
    if isinstance(item, str):
        return item, {}
    if isinstance(item, dict) and len(item) == 1:
        (name, kwargs), = item.items()
        return name, dict(kwargs or {})
    raise ValueError(f"{path}: {what} entries are 'module.Class' or {{module.Class: {{...}}}}, "
                     f"got {item!r}")


def _zoo_entries(entry: dict[str, Any], path: Path) -> dict[str, Any]:
    """Turn rl_zoo3's ``env_wrapper`` and ``callback`` entries (popped from ``entry``) into this
    trainer's ``action_repeat`` and ``max_wall_minutes``; anything else is a clear error."""
    out: dict[str, Any] = {}
    for key, known, field_name, arg in (("env_wrapper", ACTION_REPEAT, "action_repeat", "repeat"),
                                        ("callback", WALL_TIME_STOP, "max_wall_minutes",
                                         "minutes")):
        if key not in entry:
            continue
        items = entry.pop(key)
        for item in items if isinstance(items, list) else [items]:
            name, kwargs = _named(item, key, path)
            if name != known or set(kwargs) - {arg}:
                raise ValueError(f"{path}: {key} {name} {kwargs}: hexapod_gym's trainer "
                                 f"understands {known} ({arg}=...) only")
            out[field_name] = kwargs.get(arg, 5 if field_name == "action_repeat" else None)
    return out
