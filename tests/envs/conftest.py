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
