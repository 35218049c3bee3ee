"""Policies the benchmark compares: ``uncompensated``, ``classical``, tuned classical gain sets
(``classical_tuned``) and trained residual models.

A policy is named by a string: ``uncompensated`` and ``classical`` are the dissertation's gait
without and with posture control (zero residual); anything else is a folder given by path, or
the name of a folder under ``baselines/`` (the shipped policies): a trained model (``model.zip``,
``vecnormalize.pkl``, ``provenance.json``), or a tuned classical controller (``params.json``:
the classical controller, zero residual, with the standing and walking parameter sets of
``hexapod-gym tune``, :mod:`hexapod_gym.tuning`). :func:`resolve` checks every name before
anything is simulated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym import resources
from hexapod_gym.control.params_io import PARAMS_FILE, read_params_file, tuned_policy_dir
from hexapod_gym.episode.experiments import get_experiment

BUILTIN = ("uncompensated", "classical")
#: Where shipped policies live: the repository's ``baselines/`` folder (installed: package data).
BASELINES_DIR = resources.baselines_dir()


@dataclass(frozen=True)
class PolicySpec:
    """A resolved policy: its label, kind and (for trained models) folder and settings."""

    label: str
    kind: str  # "uncompensated" | "classical" | "trained"
    path: Path | None = None
    action_repeat: int = 1
    #: A tuned classical policy's params.json (None: the dissertation's sets).
    params_file: Path | None = None

    @property
    def controller_mode(self) -> str:
        return "uncompensated" if self.kind == "uncompensated" else "compensated"

    def env_overrides(self, env_kwargs: dict[str, Any]) -> dict[str, Any]:
        """Keyword arguments this policy adds to ``PhantomXPosture-v0``'s: the controller mode,
        and for a tuned classical policy the parameter set of the task's mode."""
        out: dict[str, Any] = {"controller_mode": self.controller_mode}
        if self.params_file is not None:
            mode = get_experiment(env_kwargs.get("task", "walk_table_e1")).episodic.params
            out["controller_params"] = read_params_file(self.params_file)[mode]
        return out


def resolve(name: str) -> PolicySpec:
    """Turn a policy name or path into a :class:`PolicySpec`; FileNotFoundError if missing."""
    if name in BUILTIN:
        return PolicySpec(name, name)
    candidates = [Path(name), BASELINES_DIR / name]
    for c in candidates:
        folder = c if c.is_dir() else (c.parent if c.suffix == ".zip" and c.is_file() else None)
        if folder is not None and (folder / "model.zip").is_file():
            repeat = 1
            prov = folder / "provenance.json"
            if prov.is_file():
                repeat = int(json.loads(prov.read_text())["config"].get("action_repeat", 1))
            # a residual trained on tuned gains carries them (rl.training copies params.json)
            params_file = folder / PARAMS_FILE if (folder / PARAMS_FILE).is_file() else None
            if params_file is not None:
                read_params_file(params_file)
            return PolicySpec(folder.name, "trained", folder, repeat, params_file=params_file)
    tuned = tuned_policy_dir(name)
    if tuned is not None:
        params_file = tuned / PARAMS_FILE
        read_params_file(params_file)  # checked now, before anything is simulated
        return PolicySpec(tuned.name, "classical", tuned, params_file=params_file)
    raise FileNotFoundError(
        f"policy {name!r}: not 'uncompensated' or 'classical', and no model.zip or params.json "
        f"at {candidates[0]} or {candidates[1]}"
    )


class ZeroResidual:
    """The built-in policies: the classical controller (or the uncompensated gait) with no
    residual - the zero action."""

    def __init__(self, action_shape: tuple[int, ...]) -> None:
        self.action_shape = tuple(action_shape)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.action_shape, dtype=np.float32)


def make_policy(spec: PolicySpec, action_shape: tuple[int, ...]):
    """obs -> action for one episode of ``spec``: the zero residual for the built-ins, the
    trained model (:func:`hexapod_gym.rl.policies.load_trained_policy`) otherwise."""
    if spec.kind != "trained":
        return ZeroResidual(action_shape)
    from hexapod_gym.rl.policies import load_trained_policy

    assert spec.path is not None
    return load_trained_policy(spec.path)
