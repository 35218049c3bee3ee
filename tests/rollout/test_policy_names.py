"""A policy name means the same policy in the rollout as in the env (issue 27, item 1).

For every shipped name (the built-ins and every folder of ``baselines/``), the env runs the
policy the way the benchmark and evaluate do (:func:`hexapod_gym.policies.resolve`, its env
overrides, :func:`~hexapod_gym.policies.make_policy`); the rollout's policy of the same name
(:func:`~hexapod_gym.policies.robot.load_rollout_policy`) is then fed the env's own sensor
readings, tick by tick, and must send exactly the goal ticks the env's controller sent.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hexapod_gym
from hexapod_gym import resources
from hexapod_gym.policies import BUILTIN, make_policy, resolve
from hexapod_gym.policies.robot import (
    ControllerPolicy,
    PolicyLoadError,
    ResidualModelPolicy,
    load_rollout_policy,
)
from hexapod_gym.rollout.run import main as rollout_main

#: Every shipped policy name: the built-ins and the folders of baselines/ (trained or tuned).
SHIPPED = [*BUILTIN, *sorted(
    d.name for d in resources.baselines_dir().iterdir()
    if (d / "model.zip").is_file() or (d / "params.json").is_file())]
TICKS = 40
SEED = 3


def _env_run(name: str):
    """(readings, goals, command) of TICKS env steps of policy ``name`` on Table E.1."""
    spec = resolve(name)
    kw = {"task": "walk_table_e1"}
    kw.update(spec.env_overrides(kw))
    env = gym.make(hexapod_gym.ENV_ID, **kw)
    u = env.unwrapped
    policy = make_policy(spec, env.action_space.shape)
    obs, _ = env.reset(seed=SEED)
    readings, goals = [], []
    for k in range(TICKS):
        readings.append(u.last_sensor_reading)
        if k % spec.action_repeat == 0:
            action = policy(obs)
        obs, _, term, trunc, _ = env.step(action)
        assert not (term or trunc)
        goals.append(u.last_diagnostics.goal_ticks.copy())
    command = (u.command.vx_m_s, u.command.vy_m_s, u.command.yaw_rate_rad_s)
    env.close()
    return readings, np.array(goals), command


@pytest.fixture(scope="module")
def env_goals():
    return {name: _env_run(name) for name in SHIPPED}


def test_every_shipped_name_is_found():
    assert {"classical_tuned", "ppo_residual", "ppo_residual_posture",
            "ppo_residual_tuned"} <= set(SHIPPED)


@pytest.mark.parametrize("name", SHIPPED)
def test_rollout_policy_sends_the_envs_goals(name, env_goals):
    readings, goals, command = env_goals[name]
    policy = load_rollout_policy(name, "walking", 0.01)
    spec = resolve(name)
    assert isinstance(policy, ResidualModelPolicy if spec.kind == "trained" else ControllerPolicy)
    policy.reset()
    sent = np.array([policy.act(p, i, f, command) for p, i, f in readings])
    np.testing.assert_array_equal(sent, goals, err_msg=f"{name}: rollout goals != env goals")


def test_names_are_different_policies(env_goals):
    """The bug this guards: ``ppo_residual_tuned`` resolved to the tuned gains before its model
    was looked for, so the rollout ran ``classical_tuned`` under the model's name."""
    goals = {n: env_goals[n][1] for n in SHIPPED}
    assert not np.array_equal(goals["classical_tuned"], goals["classical"])
    assert not np.array_equal(goals["ppo_residual_tuned"], goals["classical_tuned"])
    assert not np.array_equal(goals["ppo_residual"], goals["classical"])
    tuned = load_rollout_policy("ppo_residual_tuned", "walking")
    assert tuned.controller.params == resolve("classical_tuned").params("walking")


def test_simulated_rollouts_take_the_simulators_force_loop_calibration():
    """On a simulated robot the rollout's controller gets the gains the env's does
    (``SimConfig.force_loop``, for the classical and the trained policies alike); on the
    robot's stack (no sim_config) the tables' gains."""
    from hexapod_gym.backends.config import ForceLoopCalibration, SimConfig

    cfg = SimConfig(force_loop=ForceLoopCalibration(walking_k_i=2.0, standing_k_p=0.5))
    for name in ("classical", "ppo_residual"):
        base = load_rollout_policy(name, "walking").controller.params
        sim = load_rollout_policy(name, "walking", sim_config=cfg).controller.params
        assert sim.leg.k_i == pytest.approx(2.0 * base.leg.k_i), name
        assert sim.leg.k_p == base.leg.k_p and sim.vmc == base.vmc, name
        env = gym.make(hexapod_gym.ENV_ID, task="walk_table_e1", sim_config=cfg,
                       **resolve(name).env_overrides({"task": "walk_table_e1"}))
        assert env.unwrapped.controller_params.leg == sim.leg, name
        env.close()


def test_rollout_cli_takes_every_shipped_name(tmp_path, capsys):
    for name in ("ppo_residual", "ppo_residual_posture", "ppo_residual_tuned",
                 "classical_tuned"):
        assert rollout_main(["--backend", "sim", "--seconds", "0.05", "--command", "0.05",
                             "--policy", name]) == 0, capsys.readouterr().err


def test_unknown_names_and_bad_files(tmp_path):
    with pytest.raises(PolicyLoadError, match="no such file or folder"):
        load_rollout_policy("ppo_nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(PolicyLoadError, match="holds no model.zip"):
        resolve(tmp_path / "empty")
    with pytest.raises(FileNotFoundError):  # the benchmark's CLI catches it as a usage error
        resolve("ppo_nothing")


def test_corrupt_statistics_are_named_not_the_model(tmp_path):
    import shutil

    folder = tmp_path / "ppo_residual"
    shutil.copytree(resources.baselines_dir() / "ppo_residual", folder)
    (folder / "vecnormalize.pkl").write_bytes(b"not a pickle")
    with pytest.raises(PolicyLoadError, match=r"vecnormalize\.pkl: cannot load the VecNormalize"):
        load_rollout_policy(str(folder), "walking")
