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


@pytest.mark.parametrize("engine", engines.ENGINES)
def test_link_masses_are_the_urdfs_with_the_payload_on_the_body(engine):
    pytest.importorskip(engine)
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.robot.urdf import TOTAL_MASS_KG

    cfg = SimConfig(settle_s=0.05, payload_kg=0.25, link_mass_scale=tuple([1.0] * 24 + [2.0]))
    with engines.make_sim_backend(engine, cfg) as b:
        m = b.link_masses_kg()
    assert len(m) == 25 and m["RR_foot"] == pytest.approx(0.01)
    assert m["LF_foot"] == pytest.approx(0.02)  # the last link's factor
    assert sum(m.values()) == pytest.approx(TOTAL_MASS_KG + 0.25 + 0.01, abs=1e-9)
