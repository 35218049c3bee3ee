"""Action repeat: one decision held for ``repeat`` control periods, the one definition that the
single env's wrapper (:class:`hexapod_gym.rl.wrappers.ActionRepeat`) and the vector env
(``PhantomXVectorEnv(action_repeat=)``) both use.

Over the held periods the rewards are summed, and each scalar ``reward_*`` term of ``info``;
the last period's observation, termination, truncation and other ``info`` are returned; an
episode that ends stops the repeat there. One repeated step is ``repeat`` periods of simulated
time and ``render()`` gives one frame per step, so ``render_fps`` is divided by ``repeat``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["RepeatSums", "repeated_metadata"]


def repeated_metadata(metadata: dict[str, Any], repeat: int) -> dict[str, Any]:
    """A copy of an env's ``metadata`` for ``repeat`` env steps per step: ``render_fps``
    divided by ``repeat`` (an int when it divides evenly)."""
    out = dict(metadata)
    fps = out.get("render_fps")
    if fps is not None and repeat > 1:
        out["render_fps"] = fps // repeat if isinstance(fps, int) and fps % repeat == 0 \
            else fps / repeat
    return out


class RepeatSums:
    """The sums of one repeated step: :meth:`add` each period's reward and info, then
    :meth:`result` with the last period's step tuple."""

    __slots__ = ("reward", "terms")

    def __init__(self) -> None:
        self.reward = 0.0
        self.terms: dict[str, float] = {}

    def add(self, reward: float, info: dict[str, Any]) -> None:
        self.reward += float(reward)
        terms = self.terms
        for k, v in info.items():
            if k.startswith("reward_") and np.isscalar(v):
                terms[k] = terms.get(k, 0.0) + float(v)

    def result(self, obs: Any, terminated: bool, truncated: bool,
               info: dict[str, Any]) -> tuple:
        """(obs, summed reward, terminated, truncated, the last info with the summed terms)."""
        return obs, self.reward, terminated, truncated, {**info, **self.terms}
