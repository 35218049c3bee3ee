"""An asymmetric actor-critic: the critic sees the privileged observation, the actor does not.

The legged-RL practice (Pinto et al. 2018's asymmetric actor-critic; the teacher-student and
rapid-motor-adaptation recipes of Lee et al. 2020 and Kumar et al. 2021): the value function
is only needed in training, where the simulator's ground truth (``privileged_observations``:
body position, velocities, true attitude) and the episode's plant (``privileged_plant``:
command latency, compliance, friction, payload) are known, so the critic may see them and
judge the return better; the policy that runs on the robot must not depend on them.

:class:`AsymmetricResidualPPOPolicy` is SB3's actor-critic with separate feature extractors:
the critic's is the whole (normalised) observation, the actor's the same with the critic-only
entries multiplied by zero (:class:`MaskedFlatten`), so the actor's output is the same whatever
those entries hold: on the robot they are zeros (``policies.robot``). Its action layer starts
at zero as :class:`~hexapod_gym.rl.residual_init.ResidualPPOPolicy`'s: training starts at the
classical controller. ``critic_only`` (index ranges of the observation) comes from the env's
privileged slices (:func:`critic_only_ranges`; the trainer fills it in) and is saved with the
model.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from hexapod_gym.episode.observation import PRIVILEGED_SLICES
from hexapod_gym.rl.residual_init import ResidualPPOPolicy

__all__ = ["AsymmetricResidualPPOPolicy", "MaskedFlatten", "critic_only_ranges",
           "is_asymmetric"]


def critic_only_ranges(observation_slices: Mapping[str, slice]) -> list[list[int]]:
    """[start, stop] of each privileged slice of a layout (:data:`PRIVILEGED_SLICES`)."""
    return [[int(sl.start), int(sl.stop)] for name, sl in observation_slices.items()
            if name in PRIVILEGED_SLICES]


class MaskedFlatten(BaseFeaturesExtractor):
    """The flat observation with the entries of ``critic_only`` ([start, stop] ranges) zeroed."""

    def __init__(self, observation_space: spaces.Box, critic_only: Sequence[Sequence[int]]):
        n = int(np.prod(observation_space.shape))
        super().__init__(observation_space, n)
        mask = torch.ones(n)
        for start, stop in critic_only:
            if not 0 <= start < stop <= n:
                raise ValueError(f"critic_only range [{start}, {stop}) is outside the "
                                 f"observation's {n} entries")
            mask[start:stop] = 0.0
        self.register_buffer("mask", mask)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return torch.flatten(observations, start_dim=1) * self.mask


class AsymmetricResidualPPOPolicy(ResidualPPOPolicy):
    """PPO's actor-critic with a critic-only part of the observation (module docstring).

    critic_only: [start, stop] index ranges the actor never sees (non-empty); the other
    arguments are SB3's ActorCriticPolicy's (``share_features_extractor`` is always False).
    """

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space,
                 lr_schedule: Any, *, critic_only: Sequence[Sequence[int]] | None = None,
                 **kwargs: Any) -> None:
        if not critic_only:
            raise ValueError("AsymmetricResidualPPOPolicy needs critic_only ranges: train it on "
                             "an env with privileged_observations or privileged_plant (the "
                             "trainer fills them in from the env's privileged slices)")
        self.critic_only = [[int(a), int(b)] for a, b in critic_only]
        kwargs["share_features_extractor"] = False
        super().__init__(observation_space, action_space, lr_schedule, **kwargs)

    def _build(self, lr_schedule: Any) -> None:
        # the actor's features: the observation with the critic-only entries zeroed (before
        # the networks and the optimizer are made)
        self.pi_features_extractor = MaskedFlatten(self.observation_space, self.critic_only)
        self.features_extractor = self.pi_features_extractor
        super()._build(lr_schedule)

    def _get_constructor_parameters(self) -> dict[str, Any]:
        data = super()._get_constructor_parameters()
        data["critic_only"] = self.critic_only
        data.pop("share_features_extractor", None)
        return data


def is_asymmetric(policy: Any) -> bool:
    """Whether ``policy`` (an SB3 policy) keeps part of the observation from its actor."""
    return isinstance(policy, AsymmetricResidualPPOPolicy)
