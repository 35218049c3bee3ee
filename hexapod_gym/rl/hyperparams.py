"""rl-zoo style hyperparameter files: one YAML per algorithm, keyed by env id.

    PhantomXPosture-v0:
      n_envs: 16                      # robots in all
      robots_per_process: 4           # PhantomXPosture-v0: 4 processes of 4 robots each
      n_timesteps: 200000
      policy: MlpPolicy
      normalize: true                 # VecNormalize (observations and rewards)
      action_repeat: 5                # policy decides every 5 env steps (20 Hz)
      max_wall_minutes: 60            # stop and save after an hour
      env_kwargs: {...}               # gym.make keyword arguments for training;
                                      # {range: [a, b]} stands for list(range(a, b))
      eval_env_kwargs: {...}          # overrides for the evaluation env (held-out seeds)
      learning_rate: 3.0e-4
      policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-2.0)"
      ...                             # any other keyword of the SB3 algorithm

Like rl-zoo, ``policy_kwargs`` may be a string holding a Python ``dict(...)`` expression; it is
evaluated with only ``dict`` and ``torch.nn`` activation names in scope.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("ppo", "sac")
#: Keys that configure the experiment rather than the SB3 algorithm.
_EXPERIMENT_KEYS = ("n_envs", "robots_per_process", "n_timesteps", "policy", "normalize", "env_kwargs",
                    "eval_env_kwargs", "eval_freq", "n_eval_episodes", "checkpoint_freq",
                    "action_repeat", "max_wall_minutes")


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
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    source: str = ""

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
        raise KeyError(f"{path} has no entry for {env_id!r} (entries: {sorted(data)})")
    entry = dict(data[env_id])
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
    return cfg
