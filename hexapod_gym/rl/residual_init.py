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


def zero_action_layer(model: BaseAlgorithm) -> None:
    """Zero the last (action-mean) layer of a PPO or SAC model, in place."""
    policy = model.policy
    layer = getattr(policy, "action_net", None)
    if layer is None and hasattr(policy, "actor"):
        layer = getattr(policy.actor, "mu", None)
    if layer is None or not isinstance(layer, torch.nn.Linear):
        raise TypeError(f"don't know the action layer of {type(policy).__name__}")
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()
