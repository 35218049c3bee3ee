"""train/ppo.yml is an rl-baselines3-zoo hyperparameter file: rl_zoo3 trains from it as it is."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hexapod_gym.policies.trained import load_trained_policy
from hexapod_gym.rl.hyperparams import load_config
from hexapod_gym.rl.residual_init import ResidualPPOPolicy

REPO = Path(__file__).resolve().parents[2]


def test_training_config_reads_the_zoo_keys():
    cfg = load_config(REPO / "train" / "ppo.yml", "PhantomXPosture-v0")
    assert cfg.action_repeat == 5 and cfg.max_wall_minutes == 55
    assert cfg.policy_class_or_name() is ResidualPPOPolicy
    assert cfg.eval_env_kwargs["terrain_seeds"] == "10000-10099"  # from the pipeline section
    assert "env_wrapper" not in cfg.algo_kwargs and "callback" not in cfg.algo_kwargs


def test_rl_zoo3_trains_from_the_shipped_config(tmp_path):
    pytest.importorskip("rl_zoo3", reason="the zoo extra (pip install 'hexapod_gym[zoo]')")
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "PhantomXPosture-v0",
           "--gym-packages", "hexapod_gym", "-conf", str(REPO / "train" / "ppo.yml"),
           "-n", "128", "-f", str(tmp_path / "logs"), "--seed", "0", "--eval-freq", "-1",
           "--vec-env", "dummy", "--hyperparams", "n_steps:64", "batch_size:64", "n_epochs:1",
           "n_envs:1", "--env-kwargs", "episode_seconds:0.5"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300,
                         check=False)
    assert res.returncode == 0, res.stderr[-3000:]
    models = list((tmp_path / "logs" / "ppo").glob("PhantomXPosture-v0_*/PhantomXPosture-v0.zip"))
    assert len(models) == 1
    policy = load_trained_policy(models[0])  # the zoo's model through the project's one loader
    assert isinstance(policy.model.policy, ResidualPPOPolicy)
    assert policy.action_space.shape == (6,) and policy.observation_space.shape == (82,)
    a = policy(np.zeros(82, np.float32))
    assert a.shape == (6,) and np.all(np.isfinite(a))


def test_a_fresh_residual_policy_is_the_classical_controller():
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    import hexapod_gym  # noqa: F401
    from hexapod_gym.backends.config import SimConfig

    env = make_vec_env("PhantomXPosture-v0", n_envs=1,
                       env_kwargs={"episode_seconds": 0.1, "sim_config": SimConfig(settle_s=0.1)})
    model = PPO(ResidualPPOPolicy, env, n_steps=8, batch_size=8, device="cpu")
    obs = np.random.default_rng(0).uniform(-1, 1, (4, 82)).astype(np.float32)
    action, _ = model.predict(obs, deterministic=True)
    assert np.array_equal(action, np.zeros((4, 6), np.float32))
    env.close()
