"""The env's gait= keyword and the walking experiments' gait / distribution options (issue 18)."""

import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.gait import PhaseGait
from hexapod_gym.control.params import PostureParams
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.envs.vector import PhantomXVectorEnv
from hexapod_gym.episode.experiments import get_experiment, plan

FAST = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.3}


def test_bad_gait_is_a_clear_value_error(backend):
    with pytest.raises(ValueError, match="gait must be one of"):
        PhantomXPostureEnv(backend=backend, gait="gallop")
    with pytest.raises(ValueError, match="gait"):
        plan("walk_table_e1", gait="gallop")
    with pytest.raises(ValueError, match="distribution"):
        plan("walk_flat", distribution="optimal")


def test_default_gait_is_the_tripod_and_the_plan_unchanged(backend):
    env = PhantomXPostureEnv(backend=backend, **FAST)
    assert env.controller_params.gait.gait == "tripod"
    assert not env.controller.batch.phase_gait
    env.close()
    for name in ("walk_flat", "walk_table_e1", "walk_random_blocks"):
        _, opts, rp = plan(name)
        assert rp.params == "walking" and opts["gait"] == "tripod"
        assert get_experiment(name).label(opts, 0) == get_experiment(name).label(
            {**opts}, 0)
    assert get_experiment("walk_flat").label(plan("walk_flat")[1], 0) == ""


def test_gait_option_of_the_experiments():
    _, opts, rp = plan("walk_table_e1", gait="ripple", distribution="general")
    assert isinstance(rp.params, PostureParams)
    assert rp.params.gait.gait == "ripple" and rp.params.distribution.method == "general"
    assert get_experiment("walk_table_e1").label(opts, 0).endswith("_ripple_general")
    _, opts, rp = plan("walk_random_blocks", 20001, gait="wave")
    assert rp.params.gait.gait == "wave" and rp.params.distribution.method == "dissertation"
    assert get_experiment("walk_random_blocks").label(opts, 20001) == "field20001_wave"


@pytest.mark.parametrize("gait", ["ripple", "tetrapod"])
def test_env_walks_with_a_phase_gait_deterministically(gait, backend):
    def run():
        env = PhantomXPostureEnv(backend=backend, gait=gait, task="walk_flat", **FAST)
        assert env.controller.batch.phase_gait
        obs, _ = env.reset(seed=3)
        out = [obs]
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(np.zeros(6))
            out.append(obs)
            done = term or trunc
        env.close()
        return np.array(out), info
    a, info = run()
    b, _ = run()
    np.testing.assert_array_equal(a, b)
    assert not info["fell"]


def test_servo_mode_reference_gait_and_vector_env_follow_the_gait(backend):
    env = PhantomXPostureEnv(backend=backend, gait="wave", control_mode="servo", **FAST)
    assert isinstance(env._task.ref_gait, PhaseGait)
    env.close()
    venv = PhantomXVectorEnv(2, backend=backend, gait="wave", **FAST)
    assert venv.batch_controller.params.gait.gait == "wave"
    assert venv.batch_controller.phase_gait  # the batch runs the PhaseGait kernel
    venv.close()


def test_gaits_benchmark_suite():
    from hexapod_gym.benchmark.suites import SUITES, expand

    assert "gaits" in SUITES
    runs = expand("gaits")
    assert {v.env_kwargs["gait"] for v in runs} == {"tripod", "ripple", "wave", "tetrapod"}
    for v in runs:
        assert v.scenario.endswith(v.env_kwargs["gait"])
        if v.env_kwargs["gait"] == "tripod":
            assert "controller_params" not in v.env_kwargs
        else:
            assert v.env_kwargs["controller_params"].distribution.method == "general"
        if "terrain_seed" in v.env_kwargs:
            assert 20000 <= v.env_kwargs["terrain_seed"] < 21000  # TEST pool
    back = [v for v in runs if v.env_kwargs["command"][0] < 0]
    assert len(back) == 4 and all(v.env_kwargs["finish_x_m"] is None for v in back)
