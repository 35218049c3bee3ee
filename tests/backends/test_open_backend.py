"""episode.backends.open_backend: the one place a robot is opened by name, for the env, the
rollout and the identification (MuJoCo included)."""

from __future__ import annotations

import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.episode.backends import open_backend


@pytest.mark.parametrize("kind, cls", [("sim", "SimBackend"), ("mujoco", "MujocoBackend")])
def test_the_simulators_open_by_name_with_their_config_and_no_rig(kind, cls):
    if kind == "mujoco":
        pytest.importorskip("mujoco")
    cfg = SimConfig(settle_s=0.05, command_latency_steps=1)
    backend, rig = open_backend(kind, sim_config=cfg, seed=3)
    try:
        assert type(backend).__name__ == cls and rig is None
        assert backend.config.command_latency_steps == 1
    finally:
        backend.close()


def test_bad_kinds_and_missing_robot_configs_are_named():
    with pytest.raises(ValueError, match="backend must be one of"):
        open_backend("pybullet")
    for kind in ("emulated", "real"):
        with pytest.raises(ValueError, match=f"backend={kind!r} needs the robot's config"):
            open_backend(kind)
    with pytest.raises(ValueError, match="hil_mode"):
        open_backend("sim", hil_mode="fast")


def test_the_rollout_and_the_identification_run_in_mujoco(capsys):
    pytest.importorskip("mujoco")
    from hexapod_gym.identification import __main__ as identify
    from hexapod_gym.identification import protocol as P
    from hexapod_gym.rollout.run import main as rollout_main

    assert rollout_main(["--backend", "mujoco", "--seconds", "0.2", "--no-stand-up",
                         "--no-sit-down"]) == 0
    assert "mujoco" in capsys.readouterr().out
    rec = identify.simulate(0.01, protocol=P.IdentificationProtocol(hold_s=0.5),
                            backend="mujoco")
    assert rec.control_period_s == 0.01 and len(rec.t_s) > 0
    with pytest.raises(ValueError, match="backend must be one of"):
        identify.simulate(0.01, backend="real")
