"""The env's actions: checking them, and the servo mode's ticks.

Actions outside [-1, 1] are clipped (the Gymnasium convention) and counted by the env; NaN,
inf, complex, non-numeric and wrongly shaped actions raise ValueError. Servo mode's action is
the 18 goal positions: goal tick = rint((a + 1) * 511.5), i.e. 0..1023.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from hexapod_gym.episode.observation import HALF_TICK_RANGE
from hexapod_gym.robot import geometry

__all__ = ["CLIP_WARN_EVERY", "action_to_ticks", "check_action", "ticks_to_action",
           "warn_clipped"]

#: Out-of-range actions are clipped and counted; the warning comes at the first clipped step
#: of an episode and then at every this-many-th (with the count so far).
CLIP_WARN_EVERY = 100


def check_action(action, shape: tuple[int, ...],
                 control_mode: str) -> tuple[np.ndarray, tuple[float, float] | None]:
    """``action`` as float of ``shape``, clipped to [-1, 1], and its (min, max) when it was
    out of range (else None). ValueError on a wrong shape, non-numbers, complex, NaN or inf."""
    a = np.asarray(action)
    if a.dtype.kind not in "biuf":
        raise ValueError(f"action must be numeric (real numbers) with shape {shape}, got dtype "
                         f"{a.dtype} ({action!r:.80})")
    a = a.astype(float)
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape} ({control_mode} mode), got {a.shape}")
    lo, hi = float(a.min()), float(a.max())  # NaN propagates into min/max
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"action contains NaN or inf: {a}")
    if lo < -1.0 or hi > 1.0:
        return np.clip(a, -1.0, 1.0), (lo, hi)
    return a, None


def warn_clipped(n_clipped: int, out_of_range: tuple[float, float], step: int,
                 episode: int) -> None:
    """Gymnasium's warning for the ``n_clipped``-th clipped step of an episode, at the first
    and every :data:`CLIP_WARN_EVERY`-th (``step``: the step's 1-based index)."""
    if n_clipped == 1 or n_clipped % CLIP_WARN_EVERY == 0:
        lo, hi = out_of_range
        gym.logger.warn(
            f"action outside [-1, 1] (min {lo:g}, max {hi:g}) clipped: {n_clipped} clipped "
            f"step(s) of {step} in episode {episode} (warned at the first and every "
            f"{CLIP_WARN_EVERY}th; info['clipped_actions'] counts them)")


def ticks_to_action(ticks: np.ndarray) -> np.ndarray:
    """Servo-mode action (18,) float32 of goal ticks 0..1023 (exact inverse of
    :func:`action_to_ticks`)."""
    return (np.asarray(ticks, dtype=float) / HALF_TICK_RANGE - 1.0).astype(np.float32)


def action_to_ticks(action: np.ndarray) -> np.ndarray:
    """Goal ticks (18,) int64 of a servo-mode action in [-1, 1]."""
    a = np.asarray(action, dtype=float)
    return np.clip(np.rint((a + 1.0) * HALF_TICK_RANGE), geometry.MIN_TICK,
                   geometry.MAX_TICK).astype(np.int64)
