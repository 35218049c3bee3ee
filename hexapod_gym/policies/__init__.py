"""hexapod_gym.policies: what a policy name means, once for every front-end.

* :mod:`~hexapod_gym.policies.resolver` - :func:`resolve` turns a name (``classical``,
  ``classical_tuned``, ``ppo_residual_tuned``, a folder, a model ``.zip``) into a
  :class:`PolicySpec`; the benchmark, evaluate, the ladder, the tuner and the rollout all call
  it, so a name means the same policy everywhere. :func:`make_policy`: the spec as the env's
  obs -> action.
* :mod:`~hexapod_gym.policies.trained` - the one loader of trained models
  (:func:`~hexapod_gym.policies.trained.load_trained_policy`: a stable-baselines3 model with its
  VecNormalize statistics), which the resolver, the benchmark and the rollout use.
* :mod:`~hexapod_gym.policies.robot` - the same spec as the robot's policy (sensor readings ->
  goal ticks, :func:`load_rollout_policy`), which gives exactly the goal ticks the env's
  controller gives with that policy's action.
"""

from hexapod_gym.policies.resolver import (
    BASELINES_DIR,
    BUILTIN,
    PolicyLoadError,
    PolicyNotFound,
    PolicySpec,
    make_policy,
    resolve,
)

__all__ = ["BASELINES_DIR", "BUILTIN", "PolicyLoadError", "PolicyNotFound", "PolicySpec",
           "make_policy", "resolve"]
