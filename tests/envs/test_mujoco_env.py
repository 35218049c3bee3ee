"""backend="mujoco" everywhere the env goes: vector env, randomisation, rendering errors."""

import os

import numpy as np
import pytest

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco imports

pytest.importorskip("mujoco", reason="the optional MuJoCo engine (pip install "
                    "'hexapod_gym[mujoco]') is not installed")

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.envs.vector import PhantomXVectorEnv

FAST = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.2}


def test_vector_env_runs_mujoco_robots_like_the_single_env():
    vec = PhantomXVectorEnv(2, task="stand", backend="mujoco", **FAST)
    single = PhantomXPostureEnv(task="stand", backend="mujoco", **FAST)
    obs, _ = vec.reset(seed=5)
    o1, info1 = single.reset(seed=6)
    assert info1["backend"] == "mujoco" and type(vec.envs[0].backend).__name__ == "MujocoBackend"
    np.testing.assert_array_equal(obs[1], o1)
    for _ in range(5):
        obs, *_ = vec.step(np.zeros((2, 6), np.float32))
        o1, *_ = single.step(np.zeros(6, np.float32))
    # the batch controller is bit-identical to the scalar one for each robot
    np.testing.assert_array_equal(obs[1], o1)
    vec.close()
    single.close()


def test_domain_randomisation_and_terrain_pools_run_on_mujoco():
    env = PhantomXPostureEnv(task="walk_random_blocks", backend="mujoco",
                             domain_randomization=True, terrain_seeds=[1, 2], **FAST)
    for seed in (0, 1):
        env.reset(seed=seed)
        for _ in range(3):
            step_info = env.step(np.zeros(6, np.float32))[4]
        assert step_info["ground_truth"] and np.isfinite(step_info["roll_rad"])
    env.close()


def test_human_render_is_pybullets_only(monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")  # past the no-display check
    with pytest.raises(ValueError, match="rgb_array"):
        PhantomXPostureEnv(backend="mujoco", render_mode="human")


def test_rgb_array_render_with_mujoco():
    env = PhantomXPostureEnv(task="stand", backend="mujoco", render_mode="rgb_array",
                             render_width=64, render_height=48, **FAST)
    env.reset(seed=0)
    try:
        img = env.render()
    except RuntimeError as exc:
        if "OpenGL" in str(exc):
            pytest.skip(f"no OpenGL context for MuJoCo's renderer here: {exc}")
        raise
    finally:
        env.close()
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 1.0
