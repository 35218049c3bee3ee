"""The one loader of trained policies: a stable-baselines3 model with its VecNormalize statistics.

:func:`load_trained_policy` reads a model folder (``model.zip``, ``vecnormalize.pkl``,
``provenance.json``, as :func:`hexapod_gym.rl.training.train` writes them) or a model ``.zip``
(e.g. ``best/best_model.zip``, its statistics beside it, its provenance beside or one folder up)
and returns a :class:`TrainedPolicy`: observation -> action, deterministic, with the frozen
statistics applied through SB3's own ``VecNormalize.load`` / ``normalize_obs``. The benchmark,
the evaluation and the rollout on the robot all load models through it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

#: The algorithms a saved model may come from.
ALGORITHMS = ("ppo", "sac")


class VecNormalizeLoadError(ValueError):
    """The model's ``vecnormalize.pkl`` cannot be used (corrupt, not VecNormalize statistics, or
    for other spaces than the model's); the message names the pkl, not the model zip."""


class _SpacesOnly(gym.Env):
    """An env that only has the model's spaces: what VecNormalize.load needs to check them."""

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):  # pragma: no cover - never stepped
        raise RuntimeError("a spaces-only env is never run")

    def step(self, action):  # pragma: no cover - never stepped
        raise RuntimeError("a spaces-only env is never run")


class TrainedPolicy:
    """A trained model as obs -> action.

    model: the SB3 algorithm. vec_normalize: its frozen VecNormalize (None: trained without).
    provenance: the training record (``{}`` when there is none). path: the model's zip.
    """

    def __init__(self, model: Any, vec_normalize: Any, provenance: dict[str, Any],
                 path: Path) -> None:
        self.model = model
        self.vec_normalize = vec_normalize
        self.provenance = provenance
        self.path = path

    @property
    def config(self) -> dict[str, Any]:
        """The training config recorded in the provenance (``{}`` when none)."""
        return dict(self.provenance.get("config") or {})

    @property
    def action_repeat(self) -> int:
        """Control periods per decision in training (the provenance's ``action_repeat``)."""
        return int(self.config.get("action_repeat", 1))

    @property
    def observation_space(self) -> gym.Space:
        return self.model.observation_space

    @property
    def action_space(self) -> gym.Space:
        return self.model.action_space

    @property
    def obs_rms(self):
        """The observation statistics applied (None: none)."""
        return None if self.vec_normalize is None else self.vec_normalize.obs_rms

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = obs if self.vec_normalize is None else self.vec_normalize.normalize_obs(obs)
        action, _ = self.model.predict(x, deterministic=True)
        return np.asarray(action, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """stable-baselines3-style ``predict`` (always deterministic)."""
        return self(obs), state


def model_zip(path: str | Path) -> Path:
    """The model zip of a model folder or the zip itself; FileNotFoundError when missing."""
    p = Path(path)
    zip_path = p / "model.zip" if p.is_dir() else p
    if not zip_path.is_file():
        raise FileNotFoundError(f"no trained model at {zip_path}")
    return zip_path


def find_provenance(zip_path: Path) -> Path | None:
    """``provenance.json`` beside the zip or one folder up (``best/best_model.zip``)."""
    return next((d / "provenance.json" for d in (zip_path.parent, zip_path.parent.parent)
                 if (d / "provenance.json").is_file()), None)


def algorithm_of(zip_path: Path) -> str:
    """'ppo' or 'sac' for a saved model, from the policy class stored in the zip."""
    from stable_baselines3.common.save_util import load_from_zip_file
    from stable_baselines3.sac.policies import SACPolicy

    data, _, _ = load_from_zip_file(str(zip_path), device="cpu", load_data=True)
    policy_class = (data or {}).get("policy_class")
    return "sac" if isinstance(policy_class, type) and issubclass(policy_class, SACPolicy) else "ppo"


def algorithm_class(name: str):
    """The SB3 class of ``name`` (one of :data:`ALGORITHMS`)."""
    from stable_baselines3 import PPO, SAC

    classes = {"ppo": PPO, "sac": SAC}
    if name not in classes:
        raise ValueError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    return classes[name]


def load_trained_policy(path: str | Path, device: str = "cpu") -> TrainedPolicy:
    """Load the model at ``path`` (folder or zip) with its VecNormalize statistics, frozen.

    Raises FileNotFoundError without a model zip and :class:`VecNormalizeLoadError` (a
    ValueError naming the pkl) when ``vecnormalize.pkl`` beside it cannot be used."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    zip_path = model_zip(path)
    model = algorithm_class(algorithm_of(zip_path)).load(str(zip_path), device=device)
    vn = None
    vn_path = zip_path.with_name("vecnormalize.pkl")
    if vn_path.is_file():
        spaces = DummyVecEnv([lambda: _SpacesOnly(model.observation_space, model.action_space)])
        try:
            vn = VecNormalize.load(str(vn_path), spaces)
        except Exception as exc:  # noqa: BLE001 - unpickling raises anything: name the pkl
            raise VecNormalizeLoadError(
                f"{vn_path}: cannot load the VecNormalize statistics beside {zip_path.name} "
                f"({type(exc).__name__}: {str(exc)[:200]})") from None
        vn.training = False
        vn.norm_reward = False
    prov_path = find_provenance(zip_path)
    provenance = json.loads(prov_path.read_text()) if prov_path is not None else {}
    return TrainedPolicy(model, vn, provenance, zip_path)
