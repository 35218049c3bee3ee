"""The engine registry: names, backend classes, installed versions."""

from importlib import metadata

import pytest

from hexapod_gym.backends import engines


def test_unknown_engine_is_named_in_the_error():
    with pytest.raises(ValueError, match="'bullet'"):
        engines.check_engine("bullet")


def test_engine_versions_read_the_package_metadata(monkeypatch):
    versions = engines.engine_versions()
    assert set(versions) == set(engines.ENGINES)
    assert versions["pybullet"] == metadata.version("pybullet")
    monkeypatch.setitem(engines.ENGINE_DISTRIBUTIONS, "mujoco", "no-such-distribution-xyz")
    assert engines.engine_versions()["mujoco"] == "not installed"
