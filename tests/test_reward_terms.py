"""Reward terms for posture (issue 16): a quadratic tilt cost with slope near level, a tilt-rate
cost and progress as a constraint; all off by default, each reported in info when on."""

import math

import gymnasium as gym
import numpy as np
import pytest

import hexapod_gym.envs  # noqa: F401  (registers the env ids)
from hexapod_gym.episode.rewards import RewardFunction, RewardWeights, StepState


def _state(roll_deg=0.0, pitch_deg=0.0, v=0.08, cmd=0.08, roll_rate=0.0, pitch_rate=0.0):
    return StepState(math.radians(roll_deg), math.radians(pitch_deg), 0.0, v, cmd,
                     np.zeros(6), None, 0.01, False, roll_rate, pitch_rate)


def test_tilt_cost_has_slope_where_the_gaussian_kernel_is_flat():
    quad = RewardFunction(RewardWeights(progress=0, posture=0, height=0, action=0, energy=0,
                                        fall=0, tilt=1.0))
    gauss = RewardFunction(RewardWeights(progress=0, posture=1.0, height=0, action=0, energy=0,
                                         fall=0, posture_sigma_rad=0.07))
    # classical's ~0.9 deg RMS tilt vs the goal's ~0.7 deg
    d_quad = quad(_state(0.7))[0] - quad(_state(0.9))[0]
    d_gauss = gauss(_state(0.7))[0] - gauss(_state(0.9))[0]
    assert d_quad == pytest.approx(0.9**2 - 0.7**2)  # 0.32 per step at scale 1 deg
    assert d_gauss < 0.03 and d_quad > 10 * d_gauss  # gauss ~0.02: the figure
    assert quad(_state(1.0, 0.0))[0] == pytest.approx(-1.0)
    assert quad(_state(0.6, 0.8))[0] == pytest.approx(-1.0)


def test_tilt_rate_and_progress_deficit():
    w = RewardWeights(progress=0, posture=0, height=0, action=0, energy=0, fall=0,
                      tilt_rate=2.0, progress_deficit=3.0)
    f = RewardFunction(w)
    assert f.names == ["tilt_rate", "progress_deficit"]
    _, info = f(_state(roll_rate=math.radians(10.0), v=0.08))
    assert info["reward_tilt_rate"] == pytest.approx(-2.0)
    assert info["reward_progress_deficit"] == 0.0  # at the commanded speed: no cost, no bonus
    _, info = f(_state(v=0.04))  # half speed: 0.95 - 0.5 below the target
    assert info["reward_progress_deficit"] == pytest.approx(-3.0 * 0.45)
    _, info = f(_state(v=0.2))  # faster than commanded: still no bonus
    assert info["reward_progress_deficit"] == 0.0
    _, info = f(_state(v=0.0, cmd=0.0))  # standing
    assert info["reward_progress_deficit"] == 0.0


def test_new_terms_are_off_by_default_and_scales_are_checked():
    assert not {"tilt", "tilt_rate", "progress_deficit"} & set(RewardFunction(RewardWeights()).names)
    with pytest.raises(ValueError, match="scales must be > 0"):
        RewardWeights(tilt_scale_rad=0.0)
    with pytest.raises(ValueError, match="tilt_rate must be finite and >= 0"):
        RewardWeights(tilt_rate=-1.0)


def test_env_reports_the_posture_terms_from_its_own_attitude():
    env = gym.make("PhantomXPosture-v0", task="walk_flat", episode_seconds=0.3,
                   reward_weights={"tilt": 1.0, "tilt_rate": 0.1, "progress_deficit": 1.0})
    env.reset(seed=0)
    for _ in range(5):
        _, reward, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        assert info["reward_tilt"] <= 0 and info["reward_tilt_rate"] <= 0
        assert info["reward_progress_deficit"] <= 0
        assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))
    env.close()


def test_posture_recipe_config_loads_and_its_env_runs():
    from hexapod_gym import resources
    from hexapod_gym.rl.hyperparams import load_config

    cfg = load_config(resources.training_config_path("ppo_posture"), "PhantomXPosture-v0", "ppo")
    assert cfg.env_kwargs["reward_weights"]["tilt"] > 0 and cfg.env_kwargs["reward_weights"]["progress"] == 0
    assert cfg.eval_env_kwargs["terrain_seeds"] == "10000-10099"  # selection on validation
    env = gym.make("PhantomXPosture-v0", **{**cfg.env_kwargs, "episode_seconds": 0.2})
    _, info = env.reset(seed=0)
    assert 32 <= info["domain_randomization"]["compliance_slope_ticks"] <= 128
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    assert {"reward_tilt", "reward_tilt_rate", "reward_progress_deficit"} <= set(info)
    assert "reward_progress" not in info and "reward_posture" not in info
    env.close()
