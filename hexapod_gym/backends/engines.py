"""The simulated robot by physics engine: PyBullet (the reference, the default) or MuJoCo.

:func:`make_sim_backend` is the one place that maps an engine name to its backend class; the
backend of each engine is imported only when asked for, so importing this module loads no engine
and PyBullet-only installs never import MuJoCo. Both take the same
:class:`~hexapod_gym.backends.config.SimConfig` and terrain description.
"""

from __future__ import annotations

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.terrain.base import Terrain

#: Engine names: "pybullet" (:class:`~hexapod_gym.backends.sim.SimBackend`) and "mujoco" (:class:`~hexapod_gym.backends.
#: mujoco_backend.MujocoBackend`, the optional ``mujoco`` extra).
ENGINES = ("pybullet", "mujoco")


#: The distribution that provides each engine (for :func:`engine_versions`).
ENGINE_DISTRIBUTIONS = {"pybullet": "pybullet", "mujoco": "mujoco"}


def engine_versions() -> dict[str, str]:
    """Installed version of each engine's package ("not installed" where absent), read from the
    package metadata without importing the engine. Results of chaotic runs (a foot on a block
    edge) move with the engine's version (an example: docs/results.md, "Which engine"), so
    reports record it."""
    from importlib import metadata

    out = {}
    for engine, dist in ENGINE_DISTRIBUTIONS.items():
        try:
            out[engine] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[engine] = "not installed"
    return out


def check_engine(engine: str) -> str:
    """``engine`` if it is one of :data:`ENGINES`; else ValueError naming it."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    return engine


def sim_backend_class(engine: str) -> type:
    """The backend class of ``engine`` (ImportError with the install hint for MuJoCo)."""
    if check_engine(engine) == "pybullet":
        from hexapod_gym.backends.sim import SimBackend

        return SimBackend
    try:
        from hexapod_gym.backends.mujoco_backend import MujocoBackend
    except ImportError as exc:
        raise ImportError("engine 'mujoco' needs the optional MuJoCo package: "
                          "pip install 'hexapod_gym[mujoco]'") from exc
    return MujocoBackend


def make_sim_backend(engine: str, config: SimConfig | None = None,
                     terrain: Terrain | None = None, seed: int | None = None):
    """A simulated PhantomX in ``engine`` (one of :data:`ENGINES`)."""
    return sim_backend_class(engine)(config, terrain=terrain, seed=seed)
