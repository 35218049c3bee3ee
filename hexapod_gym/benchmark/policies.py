"""Policies the benchmark compares: ``uncompensated``, ``classical`` and trained residual models.

A policy is named by a string: ``uncompensated`` and ``classical`` are the dissertation's gait
without and with posture control (zero residual); anything else is a trained model - a folder
with ``model.zip`` (and ``vecnormalize.pkl``, ``provenance.json``) given by path, or the name of
a folder under ``baselines/`` (the shipped policies). :func:`resolve` checks every name before
anything is simulated.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hexapod_gym import resources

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

    @property
    def controller_mode(self) -> str:
        return "uncompensated" if self.kind == "uncompensated" else "compensated"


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
            return PolicySpec(folder.name, "trained", folder, repeat)
    raise FileNotFoundError(
        f"policy {name!r}: not 'uncompensated' or 'classical', and no model.zip at "
        f"{candidates[0]} or {candidates[1]}"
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
