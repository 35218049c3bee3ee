"""hexapod_gym: the PhantomX MK-II hexapod in PyBullet as a Gymnasium environment.

Importing the package registers ``PhantomXPosture-v0`` with Gymnasium by entry-point string, so
``import hexapod_gym`` stays light (no PyBullet); ``gym.make("PhantomXPosture-v0", **kwargs)``
imports :mod:`hexapod_gym.envs.phantomx_posture` on first use. The env owns its time limit
(``episode_seconds``), so the registration has no ``max_episode_steps``.
``gym.make_vec("PhantomXPosture-v0", num_envs=N, **kwargs)`` builds the batched vector env
(:class:`hexapod_gym.envs.vector.PhantomXVectorEnv`: N robots in one process);
``vectorization_mode="sync"`` or ``"async"`` gives Gymnasium's own of N single envs.
"""

from gymnasium.envs.registration import register as _register
from gymnasium.envs.registration import registry as _registry

from hexapod_gym._version import __version__

#: Registered environment id.
ENV_ID = "PhantomXPosture-v0"
if ENV_ID not in _registry:
    _register(
        id=ENV_ID,
        entry_point="hexapod_gym.envs.phantomx_posture:PhantomXPostureEnv",
        vector_entry_point="hexapod_gym.envs.vector:PhantomXVectorEnv",
    )

__all__ = ["ENV_ID", "__version__"]
