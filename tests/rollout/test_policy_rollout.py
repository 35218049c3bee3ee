"""Trained residual models in ``hexapod-gym rollout``: a zero model is the classical rollout bit
for bit, a non-zero model gets exactly the env's observations and decisions, the emulated robot
runs one, and bad model paths are errors before anything moves."""

from __future__ import annotations

import json
import warnings

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import gymnasium as gym
import mcap  # noqa: F401
import numpy as np
import pytest
import serial  # noqa: F401

import hexapod_gym
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.policies.robot import PolicyLoadError, ResidualModelPolicy, load_rollout_policy
from hexapod_gym.policies.trained import load_trained_policy
from hexapod_gym.rl.residual_init import zero_action_layer
from hexapod_gym.rollout.log import TICK_TOPIC, read_log
from hexapod_gym.rollout.run import main as rollout_main

ENV_ID = hexapod_gym.ENV_ID


def save_model(folder, *, env_kwargs=None, repeat=5, bias=0.0, weight_std=0.0,
               normalize=True, provenance=True, seed=0):
    """A PPO model of the residual env saved the way training saves it (untrained: its action
    layer zeroed, then optionally set to ``bias`` + N(0, weight_std) weights)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    env_kwargs = {"task": "walk_table_e1"} if env_kwargs is None else env_kwargs
    folder.mkdir(parents=True, exist_ok=True)
    venv = DummyVecEnv([lambda: gym.make(ENV_ID, **env_kwargs)])
    model = PPO("MlpPolicy", venv, seed=seed, device="cpu", n_steps=64, batch_size=64,
                policy_kwargs={"net_arch": [16, 16]})
    zero_action_layer(model)
    if bias or weight_std:
        torch.manual_seed(seed)
        with torch.no_grad():
            layer = model.policy.action_net
            layer.bias.fill_(bias)
            layer.weight.normal_(0.0, weight_std)
    model.save(str(folder / "model.zip"))
    if normalize:
        vn = VecNormalize(venv, norm_obs=True, norm_reward=True)
        rng = np.random.default_rng(seed)
        n = venv.observation_space.shape[0]
        vn.obs_rms.mean = rng.normal(0.0, 0.1, n)
        vn.obs_rms.var = rng.uniform(0.5, 2.0, n)
        vn.save(str(folder / "vecnormalize.pkl"))
    if provenance:
        (folder / "provenance.json").write_text(json.dumps({"config": {
            "action_repeat": repeat, "normalize": normalize, "env_kwargs": env_kwargs}}))
    venv.close()
    return folder


@pytest.fixture(scope="module")
def zero_model(tmp_path_factory):
    return save_model(tmp_path_factory.mktemp("zero") / "run")


def _log_arrays(path):
    ticks = read_log(path)[TICK_TOPIC]
    return {k: np.array([t[k] for t in ticks]) for k in
            ("goal_ticks", "present_ticks", "imu_quaternion_wxyz", "foot_forces_n")}, ticks


def test_zero_model_rollout_is_the_classical_rollout_on_sim(zero_model, tmp_path):
    common = ["--backend", "sim", "--seconds", "1.0", "--command", "0.082", "--seed", "4"]
    runs = {}
    for name, policy in (("classical", "classical"), ("folder", str(zero_model)),
                         ("zip", str(zero_model / "model.zip"))):
        log = tmp_path / f"{name}.mcap"
        assert rollout_main([*common, "--policy", policy, "--log", str(log)]) == 0
        runs[name], ticks = _log_arrays(log)
        assert len(ticks) == 100 and {t["phase"] for t in ticks} == {"control"}
    for name in ("folder", "zip"):
        for key, ref in runs["classical"].items():
            np.testing.assert_array_equal(runs[name][key], ref, err_msg=f"{name}: {key}")
    # It walked: a real trajectory, not a robot standing still.
    assert np.ptp(runs["classical"]["goal_ticks"], axis=0).max() > 20


@pytest.mark.parametrize("history", [0, 3])
def test_residual_policy_sees_the_envs_observations_and_decides_as_in_the_env(tmp_path,
                                                                              history):
    """A non-zero model (obs-dependent actions, non-trivial VecNormalize, action_repeat 5)
    through the rollout's policy equals the same model in the env: same observation at every
    decision, same goal ticks at every tick - with an observation history too (its readings
    taken every tick and its actions held between decisions, as in the env)."""
    kwargs = {"task": "walk_table_e1", "observation_history": history}
    folder = save_model(tmp_path / "model", env_kwargs=kwargs, bias=0.1, weight_std=0.3, seed=2)
    repeat, steps, seed = 5, 60, 7
    env = gym.make(ENV_ID, **kwargs)
    u = env.unwrapped
    model = load_trained_policy(folder)
    obs, _ = env.reset(seed=seed)
    env_goals, env_obs = [], []
    for k in range(steps):
        if k % repeat == 0:
            env_obs.append(obs)
            a = model(obs)
        obs, _, term, trunc, _ = env.step(a)
        env_goals.append(u.controller.diagnostics.goal_ticks)
        assert not (term or trunc)

    policy = load_rollout_policy(str(folder), "walking", 0.01)
    assert isinstance(policy, ResidualModelPolicy) and policy.action_repeat == repeat
    backend = SimBackend(u.sim_config, terrain=u.terrain, seed=seed)
    policy.reset()
    goals, decisions, actions = [], [], []
    command = (u.command.vx_m_s, u.command.vy_m_s, u.command.yaw_rate_rad_s)
    for k in range(steps):
        goal = policy.act(backend.read_present_ticks(), backend.read_imu(),
                          backend.read_foot_forces_n(), command)
        if k % repeat == 0:
            decisions.append(policy.last_observation)
            actions.append(policy.last_action)
        backend.write_goal_ticks(goal)
        backend.step()
        goals.append(goal)
    backend.close()
    env.close()
    if history:  # the history holds the actions of the last periods, newest first
        sl = u.observation_slices["history_actions"]
        last = decisions[-1][sl].reshape(history, 6)
        np.testing.assert_array_equal(last, np.repeat(actions[-2][None], history, 0)
                                      .astype(np.float32))
    assert np.abs(np.array(actions)).max() > 0.05  # the model really corrects the feet
    assert len({a.tobytes() for a in actions}) > 1  # ... and differently per observation
    for k, (a, b) in enumerate(zip(env_obs, decisions)):
        np.testing.assert_array_equal(a, b, err_msg=f"observation of decision {k}")
    for k, (a, b) in enumerate(zip(env_goals, goals)):
        np.testing.assert_array_equal(a, b, err_msg=f"goal of tick {k}")


def test_zero_model_on_the_emulated_robot(zero_model, tmp_path):
    argv = ["--backend", "emulated", "--lockstep", "--seconds", "0.3", "--no-sit-down"]
    logs = {}
    for name, policy in (("model", str(zero_model)), ("classical", "classical")):
        log = tmp_path / f"{name}.mcap"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # trained on walking, run standing: warned
            assert rollout_main([*argv, "--policy", policy, "--log", str(log)]) == 0
        logs[name], ticks = _log_arrays(log)
        assert sum(t["phase"] == "control" for t in ticks) == 30
    np.testing.assert_array_equal(logs["model"]["goal_ticks"], logs["classical"]["goal_ticks"])


def test_parameter_set_other_than_trained_warns(zero_model):
    with pytest.warns(UserWarning, match="trained with the walking parameter set"):
        load_rollout_policy(str(zero_model), "standing")


def test_best_model_layout_loads(tmp_path):
    run = save_model(tmp_path / "run", env_kwargs={"task": "stand"}, repeat=2)
    best = run / "best"
    best.mkdir()
    (run / "model.zip").rename(best / "best_model.zip")
    (run / "vecnormalize.pkl").rename(best / "vecnormalize.pkl")
    policy = load_rollout_policy(str(best / "best_model.zip"), "standing")
    assert policy.action_repeat == 2 and policy.model.obs_rms is not None


def _bad(tmp_path, name, **kwargs):
    return save_model(tmp_path / name, env_kwargs=kwargs.pop("env_kwargs", {"task": "stand"}),
                      **kwargs)


def test_bad_model_paths_are_clear_errors(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(PolicyLoadError, match="holds no model.zip"):
        load_rollout_policy(str(tmp_path / "empty"))
    with pytest.raises(PolicyLoadError, match="no such file"):
        load_rollout_policy(str(tmp_path / "nothing_here"))
    (tmp_path / "model.onnx").write_bytes(b"")
    with pytest.raises(PolicyLoadError, match="unsupported policy file type '.onnx'"):
        load_rollout_policy(str(tmp_path / "model.onnx"))
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "model.zip").write_bytes(b"not a zip")
    (tmp_path / "junk" / "provenance.json").write_text('{"config": {"env_kwargs": {}}}')
    with pytest.raises(PolicyLoadError, match="cannot load the model"):
        load_rollout_policy(str(tmp_path / "junk"), "walking")
    no_prov = _bad(tmp_path, "no_prov", provenance=False)
    with pytest.raises(PolicyLoadError, match="no provenance.json"):
        load_rollout_policy(str(no_prov))
    no_vn = _bad(tmp_path, "no_vn")
    (no_vn / "vecnormalize.pkl").unlink()
    with pytest.raises(PolicyLoadError, match="no vecnormalize.pkl"):
        load_rollout_policy(str(no_vn))
    servo = _bad(tmp_path, "servo", env_kwargs={"task": "stand", "control_mode": "servo"})
    with pytest.raises(PolicyLoadError, match="residual models"):
        load_rollout_policy(str(servo))
    priv = _bad(tmp_path, "priv", env_kwargs={"task": "stand", "privileged_observations": True})
    with pytest.raises(PolicyLoadError, match="privileged"):
        load_rollout_policy(str(priv))
    with pytest.raises(PolicyLoadError, match="control period"):
        load_rollout_policy(str(_bad(tmp_path, "ok")), "standing", 0.02)
    # the training env's options are checked as the env checks them (its EnvConfig); the
    # training arena (terrain, its seed pool) is not the robot's and is left out
    folder = _bad(tmp_path, "edited")
    prov = folder / "provenance.json"
    record = json.loads(prov.read_text())

    def with_env_kwargs(env_kwargs):
        record["config"]["env_kwargs"] = env_kwargs
        prov.write_text(json.dumps(record))
        return str(folder)

    with pytest.raises(PolicyLoadError, match="env_kwargs: residual_limit_m must be <= 0.05"):
        load_rollout_policy(with_env_kwargs({"task": "stand", "residual_limit_m": 0.2}))
    with pytest.raises(PolicyLoadError, match=r"env_kwargs: .*\['controler_mode'\]"):
        load_rollout_policy(with_env_kwargs({"task": "stand", "controler_mode": "compensated"}))
    arena = with_env_kwargs({"task": "stand", "terrain": "flat", "terrain_seeds": "range(0, 9)",
                             "residual_limit_m": 0.02})
    assert load_rollout_policy(arena).residual_limit_m == 0.02


def test_foreign_model_is_rejected(tmp_path):
    from stable_baselines3 import PPO

    folder = tmp_path / "pendulum"
    folder.mkdir()
    PPO("MlpPolicy", gym.make("Pendulum-v1"), device="cpu", n_steps=64,
        batch_size=64).save(str(folder / "model.zip"))
    (folder / "provenance.json").write_text('{"config": {"env_kwargs": {"task": "stand"}}}')
    with pytest.raises(PolicyLoadError, match="not a PhantomXPosture-v0 residual model"):
        load_rollout_policy(str(folder))


def test_cli_bad_model_exits_2_before_opening_a_backend(tmp_path, capsys, monkeypatch):
    from hexapod_gym.real import hil

    def no_rig(*a, **k):
        raise AssertionError("a backend was opened")

    monkeypatch.setattr(hil, "HilRig", no_rig)
    (tmp_path / "empty").mkdir()
    assert rollout_main(["--backend", "emulated", "--policy", str(tmp_path / "empty")]) == 2
    assert "holds no model.zip" in capsys.readouterr().err


def test_zero_model_on_tuned_gains_is_the_tuned_rollout(tmp_path):
    """A model trained on classical_tuned (params.json in its folder) rolls out on those gains:
    zero residual = the classical_tuned rollout, not the classical one."""
    import shutil

    from hexapod_gym import resources

    folder = save_model(tmp_path / "tuned", env_kwargs={"task": "walk_table_e1",
                                                         "controller_params": "classical_tuned"})
    shutil.copyfile(resources.baselines_dir() / "classical_tuned" / "params.json",
                    folder / "params.json")
    common = ["--backend", "sim", "--seconds", "1.0", "--command", "0.082", "--seed", "4"]
    runs = {}
    for name, policy in (("classical", "classical"), ("tuned", "classical_tuned"),
                         ("model", str(folder))):
        log = tmp_path / f"{name}.mcap"
        assert rollout_main([*common, "--policy", policy, "--log", str(log)]) == 0
        runs[name], _ = _log_arrays(log)
    np.testing.assert_array_equal(runs["model"]["goal_ticks"], runs["tuned"]["goal_ticks"])
    assert not np.array_equal(runs["model"]["goal_ticks"], runs["classical"]["goal_ticks"])
