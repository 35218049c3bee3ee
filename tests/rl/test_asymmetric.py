"""The asymmetric actor-critic: the critic sees the privileged slices, the actor never does, so
the robot's rollout (zeros there) decides exactly as the env (the true values there)."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

import hexapod_gym
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.policies.robot import PolicyLoadError, load_rollout_policy
from hexapod_gym.policies.trained import load_trained_policy
from hexapod_gym.rl.asymmetric import (
    AsymmetricResidualPPOPolicy,
    MaskedFlatten,
    critic_only_ranges,
    is_asymmetric,
)

ENV_ID = hexapod_gym.ENV_ID
KW = {"task": "walk_table_e1", "privileged_observations": True, "privileged_plant": True,
      "observation_history": 2}


def test_the_mask_zeroes_the_critic_only_entries():
    space = gym.spaces.Box(-1.0, 1.0, (6,))
    m = MaskedFlatten(space, [[1, 3], [5, 6]])
    out = m(torch.arange(1.0, 7.0)[None])
    assert out.tolist() == [[1.0, 0.0, 0.0, 4.0, 5.0, 0.0]]
    with pytest.raises(ValueError, match="outside"):
        MaskedFlatten(space, [[4, 7]])


def _model(env_kwargs, policy, seed=3, **policy_kwargs):
    venv = DummyVecEnv([lambda: gym.make(ENV_ID, **env_kwargs)])
    if policy is AsymmetricResidualPPOPolicy:
        policy_kwargs["critic_only"] = critic_only_ranges(
            venv.get_attr("observation_slices")[0])
    model = PPO(policy, venv, seed=seed, device="cpu", n_steps=64, batch_size=64,
                policy_kwargs={"net_arch": [16, 16], **policy_kwargs})
    torch.manual_seed(seed)
    with torch.no_grad():  # a policy that uses every input it is given
        for p in model.policy.parameters():
            p.normal_(0.0, 0.3)
    return model, venv


def test_the_actor_ignores_the_privileged_entries_and_the_critic_reads_them():
    model, venv = _model(KW, AsymmetricResidualPPOPolicy)
    try:
        slices = venv.get_attr("observation_slices")[0]
        ranges = critic_only_ranges(slices)
        names = [n for n, sl in slices.items() if [sl.start, sl.stop] in ranges]
        assert names == ["base_position", "base_linear_velocity", "base_angular_velocity",
                         "true_roll_pitch", "plant_parameters"]
        assert is_asymmetric(model.policy) and not model.policy.share_features_extractor
        obs = venv.reset()
        other = obs.copy()
        for a, b in ranges:
            other[:, a:b] += 3.0
        t, t2 = (torch.as_tensor(o) for o in (obs, other))
        with torch.no_grad():
            mean = model.policy.get_distribution(t).distribution.mean
            mean2 = model.policy.get_distribution(t2).distribution.mean
            v, v2 = model.policy.predict_values(t), model.policy.predict_values(t2)
        assert torch.equal(mean, mean2) and mean.abs().max() > 0.01
        assert not torch.equal(v, v2)
        with pytest.raises(ValueError, match="critic_only"):
            PPO(AsymmetricResidualPPOPolicy, venv, device="cpu")
        fresh = PPO(AsymmetricResidualPPOPolicy, venv, device="cpu",
                    policy_kwargs={"critic_only": ranges})
        assert not fresh.policy.action_net.weight.any()  # starts at the classical controller
        assert not fresh.policy.action_net.bias.any()
    finally:
        venv.close()


def _save(folder, model, env_kwargs):
    folder.mkdir(parents=True, exist_ok=True)
    model.save(str(folder / "model.zip"))
    (folder / "provenance.json").write_text(json.dumps({"config": {
        "action_repeat": 5, "normalize": False, "env_kwargs": env_kwargs}}))
    return folder


def test_the_rollout_runs_an_asymmetric_model_as_the_env_and_refuses_a_seeing_actor(tmp_path):
    model, venv = _model(KW, AsymmetricResidualPPOPolicy)
    venv.close()
    folder = _save(tmp_path / "asym", model, KW)
    # saved and loaded, the actor is still blind to the same ranges
    loaded = load_trained_policy(folder)
    assert loaded.model.policy.critic_only == model.policy.critic_only
    env = gym.make(ENV_ID, sim_config=SimConfig(), **KW)
    u = env.unwrapped
    obs, _ = env.reset(seed=5)
    steps, goals_env = 25, []
    for k in range(steps):
        if k % 5 == 0:
            a = loaded(obs)
        obs, *_ = env.step(a)
        goals_env.append(u.controller.diagnostics.goal_ticks)
    policy = load_rollout_policy(str(folder), "walking", 0.01)
    backend = SimBackend(u.sim_config, terrain=u.terrain, seed=5)
    policy.reset()
    cmd = (u.command.vx_m_s, u.command.vy_m_s, u.command.yaw_rate_rad_s)
    actions = []
    for k in range(steps):
        goal = policy.act(backend.read_present_ticks(), backend.read_imu(),
                          backend.read_foot_forces_n(), cmd)
        backend.write_goal_ticks(goal)
        backend.step()
        np.testing.assert_array_equal(goal, goals_env[k], err_msg=f"tick {k}")
        actions.append(policy.last_action)
        if k == 0:  # the robot's observation: zeros where the env has the truth
            sl = u.observation_slices["plant_parameters"]
            assert not policy.last_observation[sl].any()
    backend.close()
    env.close()
    assert np.abs(np.array(actions)).max() > 0.05  # the model does correct the feet

    seeing, venv = _model(KW, "MlpPolicy")
    venv.close()
    with pytest.raises(PolicyLoadError, match="its actor reads them"):
        load_rollout_policy(str(_save(tmp_path / "seeing", seeing, KW)), "walking", 0.01)


def test_training_fills_in_the_critic_only_ranges_from_the_env(tmp_path):
    from hexapod_gym.rl.hyperparams import ExperimentConfig
    from hexapod_gym.rl.training import train

    kw = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.3,
          "privileged_plant": True, "domain_randomization": {"command_latency_steps": [0, 5]}}
    cfg = ExperimentConfig(algo="ppo", env_id=ENV_ID, n_envs=2, robots_per_process=2,
                           n_timesteps=64, env_kwargs=kw, eval_freq=64, n_eval_episodes=1,
                           checkpoint_freq=64,
                           policy="hexapod_gym.rl.asymmetric.AsymmetricResidualPPOPolicy",
                           algo_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 1,
                                        "policy_kwargs": {"net_arch": [8]}})
    model = train(cfg, tmp_path / "run", seed=1, progress_bar=False, subprocess=False)
    n = model.observation_space.shape[0]
    assert model.policy.critic_only == [[n - 11, n]]  # the plant slice, last
    assert load_trained_policy(tmp_path / "run").model.policy.critic_only == [[n - 11, n]]
