"""Policies a rollout can run: the classical controller, its uncompensated variant, or a file.

:func:`load_policy` is the one entry point. ``"classical"`` is the Figure 7.4 posture
controller (:class:`~hexapod_gym.control.PostureController`, compensated), ``"uncompensated"``
the same gait and IK with posture control off (SPEC §3). Anything else is a path; loaders are
picked by file suffix from a registry (:func:`register_policy_loader`), so trained models
(stable-baselines3 ``.zip`` with the Gymnasium env's observation layout) plug in later. Until a
loader is registered for a suffix, loading raises :class:`PolicyLoadError` saying so.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control import PostureController


class PolicyLoadError(ValueError):
    """A policy that does not exist or cannot be loaded; the message says why."""


class Policy(Protocol):
    """Sensors -> 18 goal ticks, once per control tick."""

    name: str

    def reset(self) -> None: ...

    def act(
        self, present_ticks: np.ndarray, imu: ImuReading, foot_forces_n: np.ndarray, command
    ) -> np.ndarray: ...

    def standing_goal_ticks(self) -> np.ndarray: ...


class ControllerPolicy:
    """A :class:`PostureController` as a policy; ``controller.diagnostics`` after each act."""

    def __init__(self, mode: str, params: str, control_period_s: float) -> None:
        self.controller = PostureController(params, mode=mode, control_period_s=control_period_s)
        self.name = "classical" if mode == "compensated" else "uncompensated"

    def reset(self) -> None:
        self.controller.reset()

    def act(self, present_ticks, imu, foot_forces_n, command) -> np.ndarray:
        return self.controller.step(present_ticks, imu, foot_forces_n, command)

    def standing_goal_ticks(self) -> np.ndarray:
        return self.controller.standing_goal_ticks()


Loader = Callable[[Path, str, float], Policy]
_LOADERS: dict[str, Loader] = {}


def register_policy_loader(suffix: str, loader: Loader) -> None:
    """Register ``loader(path, params, control_period_s) -> Policy`` for files ending in suffix."""
    _LOADERS[suffix.lower()] = loader


def _sb3_not_yet(path: Path, params: str, control_period_s: float) -> Policy:
    raise PolicyLoadError(
        f"{path}: stable-baselines3 models are not supported by the rollout yet - they need the "
        "residual policy wrapper of hexapod_gym.envs (observation layout and action scaling), "
        "which registers a '.zip' loader with hexapod_gym.real.policy.register_policy_loader"
    )


register_policy_loader(".zip", _sb3_not_yet)


def load_policy(spec: str, params: str = "standing", control_period_s: float = 0.01) -> Policy:
    """``"classical"``, ``"uncompensated"`` or the path of a trained model."""
    if params not in ("standing", "walking"):
        raise PolicyLoadError(f"params must be 'standing' or 'walking', got {params!r}")
    if spec == "classical":
        return ControllerPolicy("compensated", params, control_period_s)
    if spec == "uncompensated":
        return ControllerPolicy("uncompensated", params, control_period_s)
    path = Path(spec)
    if not path.exists():
        raise PolicyLoadError(
            f"policy {spec!r} is neither 'classical' nor 'uncompensated', and no such file exists"
        )
    loader = _LOADERS.get(path.suffix.lower())
    if loader is None:
        raise PolicyLoadError(
            f"{path}: unsupported policy file type {path.suffix or '(none)'!r}; supported: "
            f"{sorted(_LOADERS)}"
        )
    return loader(path, params, control_period_s)
