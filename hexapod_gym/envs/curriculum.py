"""The terrain ladder's curriculum driven by the robots' episodes (legged_gym's terrain curriculum).

:class:`~hexapod_gym.terrain.ladder.TerrainCurriculum` keeps one ladder level per robot and
moves it by an episode's outcome; :class:`LadderCurriculum` decides the outcome from the
episode's own metrics and hands each robot's level to its next reset as the env's
``ladder_level`` reset option. The vector env (``PhantomXVectorEnv(curriculum=...)``) calls
:meth:`LadderCurriculum.episode_end` on each ended episode before that robot's next reset, so
the curriculum runs inside the autoreset as legged_gym's does in its ``reset_idx``.

The outcome: legged_gym moves a robot up when it walked more than half its terrain and down
when it walked less than half its commanded distance. Here a walk across a block field has a
finish line (the field's far edge + 0.25 m, ``episode_metrics["crossed"]``), so a crossing
without a fall is a success and anything else (a fall, or the time limit on the field) a
failure.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hexapod_gym.terrain.ladder import N_LEVELS, TerrainCurriculum

__all__ = ["LadderCurriculum", "episode_outcome"]


def episode_outcome(episode_metrics: dict[str, Any]) -> tuple[bool, bool]:
    """(success, failure) of one walk (module docstring): crossed without a fall, or not."""
    if "crossed" not in episode_metrics:
        raise ValueError("the curriculum needs the episode's 'crossed' metric (a walk across a "
                         "block field with a finish line)")
    fell = bool(episode_metrics.get("fell", False))
    success = bool(episode_metrics["crossed"]) and not fell
    return success, not success


class LadderCurriculum:
    """Per-robot ladder levels moved by the robots' walks (module docstring).

    n_robots: robots. max_init_level: the first levels are drawn from 0..max_init_level.
    seed: the level generator's seed (the same episodes give the same levels).
    n_levels: levels in use (the ladder's first ``n_levels``).
    """

    def __init__(self, n_robots: int, max_init_level: int = 0, seed: int = 0,
                 n_levels: int = N_LEVELS) -> None:
        self.levels = TerrainCurriculum(n_robots, max_init_level, seed, n_levels)

    @property
    def level(self) -> np.ndarray:
        """Each robot's present level, (n_robots,) int."""
        return self.levels.levels.copy()

    def reset_options(self, robot: int) -> dict[str, int]:
        """The env reset options of ``robot``'s next episode: its level."""
        return {"ladder_level": int(self.levels.levels[robot])}

    def episode_end(self, robot: int, info: dict[str, Any]) -> int:
        """Move ``robot`` by the episode that ended with ``info`` (its ``episode_metrics``);
        returns its new level."""
        metrics = info.get("episode_metrics")
        if metrics is None:
            raise ValueError(f"robot {robot}: the ended episode's info has no episode_metrics")
        success, failure = episode_outcome(metrics)
        self.levels.update(np.array([success]), np.array([failure]), np.array([robot]))
        return int(self.levels.levels[robot])
