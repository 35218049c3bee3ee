"""The ``backend`` fixture: env tests that take it run on every simulated backend (PyBullet's
"sim" and, where the optional package is installed, "mujoco"), so a new engine needs no new
env tests."""

import importlib.util

import pytest

SIM_BACKENDS = [
    "sim",
    pytest.param("mujoco", marks=pytest.mark.skipif(
        importlib.util.find_spec("mujoco") is None,
        reason="the optional MuJoCo engine (pip install 'hexapod_gym[mujoco]') is not installed")),
]


@pytest.fixture(params=SIM_BACKENDS)
def backend(request) -> str:
    """A simulated backend name of PhantomXPostureEnv (``backend=``)."""
    return request.param


@pytest.fixture
def make_backend(backend):
    """A factory for the fixture's engine's backend itself: ``make_backend(config, seed=,
    terrain=)`` (the env backend name mapped through ``SIM_BACKENDS`` to its engine)."""
    from hexapod_gym.backends.engines import make_sim_backend
    from hexapod_gym.episode.backends import SIM_BACKENDS as ENGINE_OF

    def make(config=None, seed=None, terrain=None):
        return make_sim_backend(ENGINE_OF[backend], config, terrain=terrain, seed=seed)

    return make
