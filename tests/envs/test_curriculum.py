"""The terrain ladder's curriculum: the env's ladder_level reset option, the outcome rule, and the
vector env walking each robot on its level, moved by its walks."""

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.envs.curriculum import LadderCurriculum, episode_outcome
from hexapod_gym.envs.vector import PhantomXVectorEnv
from hexapod_gym.terrain import ladder

KW = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.06,
      "task": "walk_random_blocks", "terrain": "ladder_0", "terrain_seeds": "0-99"}


def _heights(env):
    return np.asarray(env.terrain.heights_cm)


def test_ladder_level_picks_the_episodes_level_on_the_same_seed():
    env = PhantomXPostureEnv(**KW)
    try:
        _, info0 = env.reset(seed=1, options={"terrain_seed": 5})
        h0 = _heights(env)
        assert info0["terrain"] == "ladder_0"
        _, info6 = env.reset(seed=1, options={"terrain_seed": 5, "ladder_level": 6})
        assert info6["terrain"] == "ladder_6" and info6["terrain_seed"] == 5
        np.testing.assert_array_equal(_heights(env), ladder.ladder_heights_cm(6, 5))
        assert np.ptp(_heights(env)) > np.ptp(h0)  # common random numbers: a higher level
        _, info = env.reset(seed=1, options={"terrain_seed": 5})  # back to the config's
        assert info["terrain"] == "ladder_0"
        np.testing.assert_array_equal(_heights(env), h0)
        with pytest.raises(ValueError, match="ladder level must be in"):
            env.reset(options={"ladder_level": ladder.N_LEVELS})
        with pytest.raises(TypeError, match="ladder level must be an integer"):
            env.reset(options={"ladder_level": 1.5})
        with pytest.raises(ValueError, match="unknown reset options"):
            env.reset(options={"level": 1})
    finally:
        env.close()
    flat = PhantomXPostureEnv(task="walk_flat", sim_config=KW["sim_config"])
    try:
        with pytest.raises(ValueError, match="only applies to a ladder terrain"):
            flat.reset(options={"ladder_level": 2})
    finally:
        flat.close()


def test_a_crossing_without_a_fall_moves_up_anything_else_down():
    assert episode_outcome({"crossed": True, "fell": False}) == (True, False)
    assert episode_outcome({"crossed": True, "fell": True}) == (False, True)
    assert episode_outcome({"crossed": False, "fell": False}) == (False, True)
    with pytest.raises(ValueError, match="'crossed'"):
        episode_outcome({"fell": False})
    cur = LadderCurriculum(3, max_init_level=0, seed=0)
    assert cur.level.tolist() == [0, 0, 0]
    assert cur.episode_end(1, {"episode_metrics": {"crossed": True, "fell": False}}) == 1
    assert cur.episode_end(1, {"episode_metrics": {"crossed": True, "fell": False}}) == 2
    assert cur.episode_end(1, {"episode_metrics": {"crossed": False, "fell": False}}) == 1
    assert cur.episode_end(0, {"episode_metrics": {"crossed": False, "fell": True}}) == 0
    assert cur.reset_options(1) == {"ladder_level": 1}
    with pytest.raises(ValueError, match="no episode_metrics"):
        cur.episode_end(0, {})


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_the_vector_env_walks_each_robot_on_its_level_and_moves_it(mode):
    # 6-period walks never cross: every episode moves its robot one level down
    vec = PhantomXVectorEnv(2, autoreset_mode=mode, curriculum={"max_init_level": 6, "seed": 3},
                            **KW)
    try:
        start = vec.curriculum.level
        assert start.max() >= 1  # seed 3 starts someone above the bottom
        _, infos = vec.reset(seed=0)
        assert list(infos["terrain"]) == [f"ladder_{k}" for k in start]
        for i, env in enumerate(vec.envs):
            np.testing.assert_array_equal(_heights(env), ladder.ladder_heights_cm(
                start[i], env._episodes.terrain_seed))
        steps = 6 if mode == AutoresetMode.SAME_STEP else 7  # NEXT_STEP resets a step later
        for _ in range(steps):
            *_, infos = vec.step(np.zeros((2, 6), np.float32))
        ended = infos["final_info"] if mode == AutoresetMode.SAME_STEP else None
        if ended is not None:
            assert list(ended["ladder_level"]) == list(start)  # the ended walks' levels
        assert vec.curriculum.level.tolist() == np.maximum(start - 1, 0).tolist()
        assert [r["terrain"] for r in vec.robot_infos] == [
            f"ladder_{k}" for k in vec.curriculum.level]
    finally:
        vec.close()


def test_a_robot_of_the_curriculum_runs_the_single_env_on_that_level():
    vec = PhantomXVectorEnv(1, curriculum={"max_init_level": 4, "seed": 1}, **KW)
    single = PhantomXPostureEnv(**KW)
    try:
        level = int(vec.curriculum.level[0])
        obs, _ = vec.reset(seed=2)
        ref, _ = single.reset(seed=2, options={"ladder_level": level})
        np.testing.assert_array_equal(obs[0], ref)
        a = np.full((1, 6), 0.3, np.float32)
        for _ in range(4):
            obs, r, *_ = vec.step(a)
            ref, r_ref, *_ = single.step(a[0])
            np.testing.assert_array_equal(obs[0], ref)
            assert r[0] == r_ref
    finally:
        vec.close()
        single.close()
    with pytest.raises(ValueError, match="curriculum must be a dict"):
        PhantomXVectorEnv(1, curriculum=3, **KW)


def test_mujocos_batched_robots_change_level_as_the_per_robot_path():
    """Level changes rebuild a robot's field inside the batched MuJoCo layer: the same
    trajectories, bit for bit, as one MujocoBackend per robot without the batched episodes."""
    kw = {**KW, "backend": "mujoco"}
    cur = {"max_init_level": 6, "seed": 3}
    on = PhantomXVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP, curriculum=cur, **kw)
    off = PhantomXVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP, curriculum=cur,
                            batched_episode=False, batched_physics=False, **kw)
    try:
        assert on.mujoco_robots is not None and off.mujoco_robots is None
        np.testing.assert_array_equal(on.reset(seed=0)[0], off.reset(seed=0)[0])
        start = on.curriculum.level
        for k in range(20):
            a = np.random.default_rng(k).uniform(-1, 1, (2, 6)).astype(np.float32)
            r_on, r_off = on.step(a), off.step(a)
            for x, y in zip(r_on[:4], r_off[:4], strict=True):
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
        assert on.curriculum.level.tolist() == off.curriculum.level.tolist()
        assert on.curriculum.level.tolist() != start.tolist()  # the levels did move
    finally:
        on.close()
        off.close()
