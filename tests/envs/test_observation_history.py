"""The observation history (``observation_history=k``): the last k periods' readings and the
actions applied after them, newest first, through the env, the vector env and the policy
resolver."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hexapod_gym
from hexapod_gym.envs.config import EnvConfig
from hexapod_gym.episode.observation import HISTORY_READING_SIZE, MAX_OBSERVATION_HISTORY


def _reading(obs: np.ndarray, sl: dict) -> np.ndarray:
    """The history's reading of an observation's own sensor slices."""
    return np.concatenate([obs[sl["present_ticks"]], obs[sl["imu_roll_pitch"]],
                           obs[sl["imu_angular_rate"]], obs[sl["foot_forces"]][2::3]])


@pytest.mark.parametrize("control_mode", ["residual", "servo"])
def test_history_holds_the_last_readings_and_actions_newest_first(control_mode):
    k = 3
    env = gym.make(hexapod_gym.ENV_ID, task="walk_flat", control_mode=control_mode,
                   observation_history=k, sensor_noise=False)
    plain = gym.make(hexapod_gym.ENV_ID, task="walk_flat", control_mode=control_mode,
                     sensor_noise=False)
    u = env.unwrapped
    sl = u.observation_slices
    n_act = env.action_space.shape[0]
    assert sl["history_readings"].stop - sl["history_readings"].start == k * HISTORY_READING_SIZE
    assert sl["history_actions"].stop - sl["history_actions"].start == k * n_act
    assert env.observation_space.shape[0] == (plain.observation_space.shape[0]
                                              + k * (HISTORY_READING_SIZE + n_act))
    try:
        obs, _ = env.reset(seed=1)
        ref, _ = plain.reset(seed=1)
        size = plain.observation_space.shape[0]
        np.testing.assert_array_equal(obs[:size], ref)  # the rest of the layout is unchanged
        # The first reading fills the history, with zero actions.
        first = _reading(obs, sl)
        np.testing.assert_allclose(obs[sl["history_readings"]].reshape(k, -1),
                                   np.repeat(first[None], k, 0), atol=1e-6)
        assert not obs[sl["history_actions"]].any()
        rng = np.random.default_rng(0)
        readings, actions = [first], []
        stand = u.ticks_to_action(u.last_sensor_reading[0]) if control_mode == "servo" else 0
        for _ in range(5):
            a = (stand + rng.uniform(-0.01, 0.01, n_act) if control_mode == "servo"
                 else rng.uniform(-1.5, 1.5, n_act))  # residual: some clipped
            obs, *_ = env.step(a)
            ref, *_ = plain.step(a)
            np.testing.assert_array_equal(obs[:size], ref)  # history changes nothing else
            actions.append(np.clip(a, -1, 1))
            hist_r = obs[sl["history_readings"]].reshape(k, -1)
            hist_a = obs[sl["history_actions"]].reshape(k, -1)
            for j in range(k):  # newest first: j = 0 is the reading before this one
                idx = len(readings) - 1 - j
                np.testing.assert_allclose(hist_r[j], readings[max(idx, 0)], atol=1e-6)
                want = actions[idx] if idx >= 0 else np.zeros(n_act)
                np.testing.assert_allclose(hist_a[j], want, atol=1e-6)
            readings.append(_reading(obs, sl))
        # A reset starts the history afresh.
        obs, _ = env.reset(seed=2)
        assert not obs[sl["history_actions"]].any()
    finally:
        env.close()
        plain.close()


def test_history_in_the_vector_env_equals_the_single_env():
    """The vector env's batched episode layer (compiled history kernels) gives each robot the
    single env's observations (tests/envs/test_vector_batched_episode.py checks the layer
    against the per-robot path bit for bit, history included)."""
    from hexapod_gym.envs.vector import PhantomXVectorEnv

    kw = {"task": "walk_table_e1", "observation_history": 2, "backend": "mujoco"}
    vec = PhantomXVectorEnv(2, **kw)
    single = gym.make(hexapod_gym.ENV_ID, **kw)
    try:
        obs, _ = vec.reset(seed=[5, 6])
        assert vec.batched_episodes.batched.all()  # the compiled history kernels
        ref, _ = single.reset(seed=5)
        np.testing.assert_array_equal(obs[0], ref)
        rng = np.random.default_rng(1)
        for _ in range(4):
            a = rng.uniform(-1, 1, (2, 6))
            obs, *_ = vec.step(a)
            ref, *_ = single.step(a[0])
            np.testing.assert_array_equal(obs[0], ref)
    finally:
        vec.close()
        single.close()


def test_bad_history_is_named():
    for bad in (-1, MAX_OBSERVATION_HISTORY + 1):
        with pytest.raises(ValueError, match="observation_history"):
            EnvConfig(observation_history=bad)
    for bad in (1.5, True, "3"):
        with pytest.raises(TypeError, match="observation_history"):
            EnvConfig(observation_history=bad)


def test_a_trained_models_history_is_what_evaluation_builds():
    """The benchmark / evaluate env of a trained model gets the observation options it was
    trained with (else its observation would not be the model's)."""
    from hexapod_gym.policies.resolver import PolicySpec

    spec = PolicySpec("m", "trained", training_env_kwargs={
        "observation_history": 4, "residual_limit_m": 0.02, "privileged_observations": True,
        "privileged_plant": True})
    out = spec.env_overrides({"task": "walk_flat"})
    assert out["observation_history"] == 4 and out["residual_limit_m"] == 0.02
    assert out["privileged_observations"] is True and out["privileged_plant"] is True
    assert "observation_history" not in PolicySpec("classical", "classical").env_overrides({})
