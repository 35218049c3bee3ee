"""The critic-only plant parameters slice (privileged_plant): the episode's plant, scaled, last in
the layout, drawn anew with each randomised episode, refused off the simulator."""

import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.episode.observation import PLANT_PARAMETERS, plant_parameters

KW = {"sim_config": SimConfig(settle_s=0.1), "task": "walk_random_blocks",
      "terrain_seeds": "0-99", "observation_history": 2}


def test_the_plant_slice_is_the_episodes_plant_scaled_and_last():
    plain = PhantomXPostureEnv(**KW)
    env = PhantomXPostureEnv(privileged_plant=True, domain_randomization={
        "command_latency_steps": [0, 5], "compliance_slope_ticks": [32, 128]}, **KW)
    try:
        n = len(PLANT_PARAMETERS)
        sl = env.observation_slices["plant_parameters"]
        assert (sl.start, sl.stop) == (env.observation_space.shape[0] - n,
                                       env.observation_space.shape[0])
        # the layout before it is the layout without it
        assert {k: v for k, v in env.observation_slices.items() if k != "plant_parameters"} \
            == plain.observation_slices
        seen = set()
        for seed in range(4):
            obs, info = env.reset(seed=seed)
            cfg = env.sim_config
            want = plant_parameters(cfg).astype(np.float32)
            np.testing.assert_array_equal(obs[sl], want)
            assert want[0] == np.float32(cfg.command_latency_steps / 5.0)
            assert want[1] == np.float32(cfg.actuator.compliance_slope_ticks / 128.0)
            assert info["domain_randomization"]["command_latency_steps"] == \
                cfg.command_latency_steps
            obs, *_ = env.step(np.zeros(6, np.float32))
            np.testing.assert_array_equal(obs[sl], want)  # constant through the episode
            seen.add(float(want[1]))
        assert len(seen) == 4  # a new compliance slope each episode
        nominal = plant_parameters(SimConfig())
        assert nominal[0] == 0.0 and nominal[1] == 32 / 128 and nominal[4] == 1.0
    finally:
        env.close()
        plain.close()


def test_the_plant_slice_needs_the_simulator():
    with pytest.raises(ValueError, match="privileged_plant.*needs the simulator"):
        PhantomXPostureEnv(privileged_plant=True, backend="emulated")
    with pytest.raises((TypeError, ValueError), match="privileged_plant"):
        PhantomXPostureEnv(privileged_plant="yes")
