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
from typing import Any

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


class LoadedPolicy:
    """obs -> action for one episode; trained models apply their VecNormalize statistics."""

    def __init__(self, spec: PolicySpec, action_shape: tuple[int, ...]) -> None:
        self.spec = spec
        self.action_shape = action_shape
        self._model = None
        self._obs_rms: Any = None
        self._clip_obs = 10.0
        self._epsilon = 1e-8
        if spec.kind == "trained":
            from stable_baselines3.common.vec_env import VecNormalize

            from hexapod_gym.rl.training import ALGO_CLASSES, _algo_of

            assert spec.path is not None
            # A model folder (its model.zip) or a model .zip itself (e.g. best/best_model.zip);
            # the VecNormalize statistics lie beside the zip.
            model_path = spec.path if spec.path.suffix == ".zip" else spec.path / "model.zip"
            self._model = ALGO_CLASSES[_algo_of(model_path)].load(str(model_path), device="cpu")
            vn_path = model_path.with_name("vecnormalize.pkl")
            if vn_path.is_file():
                import pickle

                with open(vn_path, "rb") as f:
                    vn: VecNormalize = pickle.load(f)
                self._obs_rms = vn.obs_rms
                self._clip_obs = vn.clip_obs
                self._epsilon = vn.epsilon

    @property
    def model(self):
        """The stable-baselines3 model (None for the built-in policies)."""
        return self._model

    @property
    def obs_rms(self):
        """The VecNormalize observation statistics applied (None: none)."""
        return self._obs_rms

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self._model is None:
            return np.zeros(self.action_shape, dtype=np.float32)
        x = obs
        if self._obs_rms is not None:
            x = np.clip((obs - self._obs_rms.mean) / np.sqrt(self._obs_rms.var + self._epsilon),
                        -self._clip_obs, self._clip_obs).astype(np.float32)
        action, _ = self._model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)
