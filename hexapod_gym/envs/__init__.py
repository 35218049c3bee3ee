"""hexapod_gym.envs: the Gymnasium environment ``PhantomXPosture-v0``.

    import gymnasium as gym, hexapod_gym
    env = gym.make("PhantomXPosture-v0")                # walking across the Table E.1 field

See :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv` for the keyword arguments,
spaces, reward terms and info keys, :mod:`hexapod_gym.episode.experiments` for the tasks and
:mod:`~hexapod_gym.envs.randomization` for domain randomisation.
"""

from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv, RewardWeights
from hexapod_gym.envs.policies import ClassicalServoPolicy, ZeroResidualPolicy
from hexapod_gym.envs.randomization import (
    TEST_TERRAIN_SEEDS,
    TRAIN_TERRAIN_SEEDS,
    VALIDATION_TERRAIN_SEEDS,
    DomainRandomization,
)
from hexapod_gym.episode.experiments import experiment_names
from hexapod_gym.terrain.registry import TERRAINS

#: The env's tasks: the experiments of the registry.
TASKS = tuple(experiment_names())

__all__ = [
    "TASKS",
    "TERRAINS",
    "TEST_TERRAIN_SEEDS",
    "TRAIN_TERRAIN_SEEDS",
    "VALIDATION_TERRAIN_SEEDS",
    "ClassicalServoPolicy",
    "DomainRandomization",
    "PhantomXPostureEnv",
    "RewardWeights",
    "ZeroResidualPolicy",
]
