"""``rollout --force-source``: the classical policy on estimated foot forces completes on the
simulator; an unknown source is refused by the parser."""

from __future__ import annotations

import pytest

from hexapod_gym.rollout.run import main


def test_rollout_with_estimated_forces_completes(capsys):
    assert main(["--backend", "sim", "--seconds", "0.3", "--force-source", "estimated_load"]) == 0
    assert "completed" in capsys.readouterr().out


def test_unknown_force_source_is_refused():
    with pytest.raises(SystemExit) as exc:
        main(["--backend", "sim", "--force-source", "strain_gauge"])
    assert exc.value.code == 2


def test_rollout_gait_option_walks_the_phase_gait(tmp_path):
    """`hexapod-gym rollout --gait ripple`: the classical controller on the ripple gait with the
    general distribution; the log records the gait; a model with another gait is refused."""
    from hexapod_gym.cli import main as cli_main
    from hexapod_gym.policies.robot import PolicyLoadError, load_rollout_policy
    from hexapod_gym.resources import shipped_policy_dir
    from hexapod_gym.rollout.log import META_TOPIC, read_log

    pol = load_rollout_policy("classical", "walking", 0.01, gait="ripple")
    assert pol.controller.batch.phase_gait
    assert pol.controller.params.distribution.method == "general"
    assert load_rollout_policy("classical", "walking").controller.params.distribution.method \
        != "general"
    with pytest.raises(PolicyLoadError, match="gait must be one of"):
        load_rollout_policy("classical", "walking", 0.01, gait="gallop")
    with pytest.raises(PolicyLoadError, match="trained with"):
        load_rollout_policy(str(shipped_policy_dir("ppo_residual")), "walking", 0.01, gait="wave")
    out = tmp_path / "ripple.mcap"
    assert cli_main(["rollout", "--seconds", "0.3", "--command", "0.05", "--gait", "ripple",
                     "--log", str(out)]) == 0
    meta = read_log(out)[META_TOPIC][0]
    assert meta["gait"] == "ripple" and meta["force_source"] == "sensor"
