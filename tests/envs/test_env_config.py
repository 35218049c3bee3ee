"""EnvConfig: the env's options in one frozen, self-validating config (issue 30)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import hexapod_gym
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs.config import EnvConfig
from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv

FAST = SimConfig(settle_s=0.1)


def test_options_are_checked_and_normalised_when_the_config_is_made():
    cfg = EnvConfig(task="walk_random_blocks", terrain_seeds="3-5", start_xy_m=(0, 1),
                    residual_limit_m=np.float32(0.02), reward_weights={"fall": 5.0},
                    domain_randomization=True, force_source_options=None)
    assert cfg.terrain_seeds == (3, 4, 5) and cfg.start_xy_m == (0.0, 1.0)
    assert type(cfg.residual_limit_m) is float and abs(cfg.residual_limit_m - 0.02) < 1e-9
    assert cfg.reward_weights.fall == 5.0 and cfg.domain_randomization is not None
    assert cfg.force_source_options == {}
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.task = "stand"  # type: ignore[misc]
    for kw, err, match in (({"task": "jump"}, ValueError, "task='jump'"),
                           ({"residual_limit_m": 0.2}, ValueError, "residual_limit_m"),
                           ({"render_width": 0}, ValueError, "render_width"),
                           ({"gait": "gallop"}, ValueError, "gait must be one of"),
                           ({"terrain": "moon"}, ValueError, "terrain must be one of"),
                           ({"keep_trace": "yes"}, TypeError, "keep_trace"),
                           ({"backend": "real", "render_mode": "rgb_array"}, ValueError,
                            "needs the simulator")):
        with pytest.raises(err, match=match):
            EnvConfig(**kw)


def test_the_env_takes_a_config_or_its_keywords_not_both():
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) \['sim_cfg'\]"):
        EnvConfig.from_kwargs(sim_cfg=FAST)
    with pytest.raises(TypeError, match="unexpected keyword"):
        gym.make(hexapod_gym.ENV_ID, sim_cfg=FAST)
    cfg = EnvConfig(task="stand", sim_config=FAST, episode_seconds=0.2)
    env = PhantomXPostureEnv(config=cfg)
    try:
        assert env.config is cfg and env.task == "stand" and env.episode_steps == 20
    finally:
        env.close()
    with pytest.raises(TypeError, match="not both"):
        PhantomXPostureEnv(config=cfg, episode_seconds=1.0)
    with pytest.raises(TypeError, match="config must be an EnvConfig"):
        PhantomXPostureEnv(config={"task": "stand"})  # type: ignore[arg-type]
    env = gym.make(hexapod_gym.ENV_ID, task="stand", sim_config=FAST, episode_seconds=0.2)
    try:
        assert env.unwrapped.config == cfg
    finally:
        env.close()


def test_a_plan_resolves_the_config_against_its_experiment():
    from hexapod_gym.envs.plan import BLOCK_FIELD_START_XY_M, plan_env

    walk = plan_env(EnvConfig())
    assert walk.experiment.name == "walk_table_e1" and walk.terrain_name == "table_e1"
    assert walk.start_xy_m == BLOCK_FIELD_START_XY_M and walk.episode_steps == 2000
    assert walk.base_sim_config.initial_xy_m == BLOCK_FIELD_START_XY_M
    assert walk.params.mode == "walking" and walk.command.vx_m_s > 0 and walk.keep_trace
    step = plan_env(EnvConfig(task="height_step", gait="ripple", sensor_noise=False))
    assert step.step_schedule is not None and step.params.gait.gait == "ripple"
    assert step.base_sim_config.foot_force.noise_std_n == 0.0
    assert step.make_terrain(0) is not None and step.real_config is None
    with pytest.raises(ValueError, match="start_xy_m .* is off the terrain 'table_e1'"):
        plan_env(EnvConfig(start_xy_m=(5.0, 0.0)))
    with pytest.raises(ValueError, match="terrain_seed applies to the seeded terrains"):
        plan_env(EnvConfig(terrain="flat", terrain_seed=3))


def test_controller_params_resolve_once_as_the_policy_resolver_reads_them():
    """The env's controller_params and the policy resolver give a tuned policy's name the same
    gains (both through control.params_io.named_params), the gait goes on top, and a value that
    is no parameter set is named."""
    from dataclasses import replace

    from hexapod_gym.control.params import params_for
    from hexapod_gym.envs.plan import controller_params
    from hexapod_gym.policies import resolve

    tuned = controller_params("classical_tuned", "walking")
    assert tuned == resolve("classical_tuned").params("walking")
    assert tuned != params_for("walking")  # the tuned gains, not the dissertation's
    assert controller_params(None, "standing") == params_for("standing")
    wave = controller_params("walking", "walking", gait="wave")
    assert wave.gait.gait == "wave"
    assert wave == replace(params_for("walking"), gait=replace(params_for("walking").gait,
                                                               gait="wave"))
    with pytest.raises(TypeError, match="controller_params must be"):
        controller_params(3.0, "walking")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="no params.json"):
        controller_params("no_such_policy", "walking")
