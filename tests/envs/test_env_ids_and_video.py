"""The registered ids and video recording through Gymnasium's RecordVideo."""

import gymnasium as gym
import numpy as np

import hexapod_gym
from hexapod_gym.backends.config import SimConfig

FAST = {"sim_config": SimConfig(settle_s=0.1)}


def test_stand_env_id_is_the_standing_task_family(backend):
    env = gym.make(hexapod_gym.STAND_ENV_ID, backend=backend, **FAST)
    u = env.unwrapped
    assert (u.task, u.terrain_name, u.controller_params.mode) == ("stand", "flat", "standing")
    assert u.command.vx_m_s == 0.0 and u.episode_steps == 1000
    env.close()
    env = gym.make(hexapod_gym.STAND_ENV_ID, backend=backend, task="height_step", **FAST)
    assert env.unwrapped.task == "height_step" and env.unwrapped.setpoint_schedule
    env.close()


def test_record_video_writes_an_mp4(tmp_path, backend):
    from gymnasium.wrappers import RecordVideo

    env = gym.make(hexapod_gym.ENV_ID, render_mode="rgb_array", episode_seconds=0.3,
                   render_width=96, render_height=72, backend=backend, **FAST)
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda i: True, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(6, np.float32))
        done = term or trunc
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
