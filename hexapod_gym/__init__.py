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

#: Registered environment ids: the walking task family (default: across Table E.1) and the
#: standing one (default: standing on flat ground; the step tests, rocks and the balance board
#: through ``task=``). Both are :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv`.
ENV_ID = "PhantomXPosture-v0"
STAND_ENV_ID = "PhantomXStand-v0"
_ENTRY_POINT = "hexapod_gym.envs.phantomx_posture:PhantomXPostureEnv"
#: ``gym.make_vec`` builds N robots in one process (:class:`~hexapod_gym.envs.vector.
#: PhantomXVectorEnv`); ``vectorization_mode="sync"`` gives Gymnasium's own.
_VECTOR_ENTRY_POINT = "hexapod_gym.envs.vector:PhantomXVectorEnv"
for _id, _kwargs in ((ENV_ID, {}), (STAND_ENV_ID, {"task": "stand"})):
    if _id not in _registry:
        _register(id=_id, entry_point=_ENTRY_POINT, vector_entry_point=_VECTOR_ENTRY_POINT,
                  kwargs=_kwargs)

__all__ = ["ENV_ID", "STAND_ENV_ID", "__version__"]
