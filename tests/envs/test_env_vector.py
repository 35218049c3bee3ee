"""PhantomXPosture-v0 inside Gymnasium's AsyncVectorEnv and stable-baselines3's SubprocVecEnv."""

import gymnasium as gym
import numpy as np

import hexapod_gym
from hexapod_gym.backends.config import SimConfig

ENV_ID = hexapod_gym.ENV_ID


def make_env(backend="sim", **kwargs):
    def thunk():
        import hexapod_gym  # noqa: F401  (registers the env in the worker)

        return gym.make(ENV_ID, sim_config=SimConfig(settle_s=0.1), episode_seconds=0.05,
                        backend=backend, **kwargs)
    return thunk


def test_async_vector_env(backend):
    envs = gym.vector.AsyncVectorEnv([make_env(backend), make_env(backend, control_mode="residual")])
    try:
        obs, infos = envs.reset(seed=[0, 1])
        assert obs.shape == (2, 82) and obs.dtype == np.float32
        assert list(infos["backend_seed"]) == [0, 1]
        done = np.zeros(2, bool)
        for _ in range(8):  # past the 5-step episodes: autoreset happens
            obs, rew, term, trunc, infos = envs.step(envs.action_space.sample())
            assert obs.shape == (2, 82) and rew.shape == (2,)
            done |= term | trunc
        assert done.all()
    finally:
        envs.close()


def test_sb3_subproc_vec_env(backend):
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = SubprocVecEnv([make_env(backend, control_mode="servo"), make_env(backend, control_mode="servo")])
    try:
        venv.seed(3)
        obs = venv.reset()
        assert obs.shape == (2, 61)
        dones_seen = False
        for _ in range(8):  # past the 5-step episodes: SB3 resets the workers
            actions = np.stack([venv.action_space.sample() for _ in range(2)])
            obs, rew, dones, infos = venv.step(actions)
            assert obs.shape == (2, 61) and rew.shape == (2,)
            for done, info in zip(dones, infos):
                if done:
                    dones_seen = True
                    assert info["terminal_observation"].shape == (61,)
                    assert "episode_metrics" in info
        assert dones_seen
    finally:
        venv.close()
