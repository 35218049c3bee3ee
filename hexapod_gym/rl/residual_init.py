"""Start a residual policy exactly at the classical controller.

The environment's residual action is added to the classical controller's output, so a policy
whose deterministic action is 0 *is* the classical controller. Zeroing the weights and bias of the
layer that produces the action mean makes the deterministic action exactly 0 for every
observation at step 0 (PPO: Gaussian mean, ``policy.action_net``; SAC: the pre-tanh mean,
``actor.mu``, and tanh(0) = 0). Training can then only move away from the baseline by what the
gradient asks for; evaluation (deterministic) never sees exploration noise.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.sac.policies import SACPolicy


def zero_action_layer(model: BaseAlgorithm) -> None:
    """Zero the last (action-mean) layer of a PPO or SAC model, in place."""
    policy = model.policy
    layer = getattr(policy, "action_net", None)
    if layer is None and hasattr(policy, "actor"):
        layer = getattr(policy.actor, "mu", None)
    if layer is None or not isinstance(layer, torch.nn.Linear):
        raise TypeError(f"don't know the action layer of {type(policy).__name__}")
    _zero(layer)


class ResidualPPOPolicy(ActorCriticPolicy):
    """SB3's ``MlpPolicy`` for PPO with the action-mean layer zeroed at construction: the
    deterministic action is 0, i.e. the classical controller, until training moves it. Usable by
    dotted name in a hyperparameter file (``policy: hexapod_gym.rl.residual_init.
    ResidualPPOPolicy``), which rl_zoo3 resolves to this class."""

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        _zero(self.action_net)


class ResidualSACPolicy(SACPolicy):
    """SB3's SAC ``MlpPolicy`` with the pre-tanh action mean zeroed at construction (tanh(0) =
    0: the classical controller); see :class:`ResidualPPOPolicy`."""

    def _build(self, lr_schedule) -> None:
        super()._build(lr_schedule)
        _zero(self.actor.mu)


def _zero(layer: torch.nn.Module) -> None:
    if not isinstance(layer, torch.nn.Linear):
        raise TypeError(f"expected the action layer to be a Linear, got {type(layer).__name__}")
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
