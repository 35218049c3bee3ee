"""Wrappers used in training and evaluation."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np


class ActionRepeat(gym.Wrapper):
    """Hold each action for ``repeat`` env steps and sum the rewards.

    With ``repeat=5`` a residual policy decides at 20 Hz, the VMC rate of the posture controller
    (§6.1.2.2), over 10 ms control periods. The last step's ``info`` is returned, with each
    ``reward_*`` term summed over the held steps.
    """

    def __init__(self, env: gym.Env, repeat: int = 5) -> None:
        super().__init__(env)
        if repeat < 1:
            raise ValueError(f"repeat must be >= 1, got {repeat}")
        self.repeat = int(repeat)

    def step(self, action: Any):
        total = 0.0
        sums: dict[str, float] = {}
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            total += float(reward)
            for k, v in info.items():
                if k.startswith("reward_") and np.isscalar(v):
                    sums[k] = sums.get(k, 0.0) + float(v)
            if terminated or truncated:
                break
        info = {**info, **sums}
        return obs, total, terminated, truncated, info
