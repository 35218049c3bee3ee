"""Wrappers used in training and evaluation."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from hexapod_gym.envs.repeat import RepeatSums, repeated_metadata


class ActionRepeat(gym.Wrapper):
    """Hold each action for ``repeat`` env steps and sum the rewards
    (:mod:`hexapod_gym.envs.repeat`, the vector env's ``action_repeat`` too).

    With ``repeat=5`` a residual policy decides at 20 Hz, the VMC rate of the posture controller
    (§6.1.2.2), over 10 ms control periods. The last step's ``info`` is returned, with each
    ``reward_*`` term summed over the held steps.

    One wrapped step is ``repeat`` env steps of simulated time, and ``render()`` gives one
    frame per wrapped step, so ``metadata["render_fps"]`` is the env's divided by ``repeat``
    (what gymnasium's RecordVideo writes the video at: 20 fps for ``repeat=5`` over the
    env's 100, so a video lasts as long as the simulated time it shows).
    """

    def __init__(self, env: gym.Env, repeat: int = 5) -> None:
        super().__init__(env)
        if repeat < 1:
            raise ValueError(f"repeat must be >= 1, got {repeat}")
        self.repeat = int(repeat)
        self.metadata = repeated_metadata(env.metadata, self.repeat)

    def step(self, action: Any):
        sums = RepeatSums()
        for _ in range(self.repeat):
            obs, reward, terminated, truncated, info = self.env.step(action)
            sums.add(reward, info)
            if terminated or truncated:
                break
        return sums.result(obs, terminated, truncated, info)
