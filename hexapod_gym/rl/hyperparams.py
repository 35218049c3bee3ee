"""rl-zoo style hyperparameter files: one YAML per algorithm, keyed by env id.

    PhantomXPosture-v0:
      n_envs: 2
      n_timesteps: 200000
      policy: MlpPolicy
      normalize: true                 # VecNormalize (observations and rewards)
      env_kwargs: {...}               # gym.make keyword arguments for training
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
_EXPERIMENT_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs",
                    "eval_env_kwargs", "eval_freq", "n_eval_episodes", "checkpoint_freq")


@dataclass
class ExperimentConfig:
    """One (algorithm, env id) entry of a hyperparameter file."""

    algo: str
    env_id: str
    n_envs: int = 1
    n_timesteps: int = 100_000
    policy: str = "MlpPolicy"
    normalize: bool = True
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_freq: int = 10_000
    n_eval_episodes: int = 3
    checkpoint_freq: int = 20_000
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def as_dict(self) -> dict[str, Any]:
        """Plain-data form (for provenance files)."""
        d = dict(self.__dict__)
        d["algo_kwargs"] = {k: (repr(v) if not isinstance(v, (int, float, str, bool, list, dict,
                                                             type(None))) else v)
                            for k, v in self.algo_kwargs.items()}
        return d


def _eval_policy_kwargs(text: str) -> dict[str, Any]:
    from torch import nn

    scope = {"dict": dict, "nn": nn, "ReLU": nn.ReLU, "Tanh": nn.Tanh, "ELU": nn.ELU}
    value = eval(text, {"__builtins__": {}}, scope)
    if not isinstance(value, dict):
        raise TypeError(f"policy_kwargs must evaluate to a dict, got {value!r}")
    return value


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
    if isinstance(entry.get("policy_kwargs"), str):
        entry["policy_kwargs"] = _eval_policy_kwargs(entry["policy_kwargs"])
    cfg = ExperimentConfig(algo=algo, env_id=env_id, algo_kwargs=entry, source=str(path),
                           **experiment)
    if cfg.n_envs < 1 or cfg.n_timesteps < 1:
        raise ValueError(f"n_envs and n_timesteps must be >= 1 in {path}")
    return cfg
