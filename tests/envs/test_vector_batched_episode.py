"""The vector env's batched episode layer (``batched_episode=True``, MuJoCo's batched physics)
gives the same observations, rewards, terminations, truncations and infos as each robot's own
episode layer (``batched_episode=False``), bit for bit and type for type, over episodes with
autoresets, random actions, several tasks, privileged observations, domain randomisation and
both control modes."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs.vector import PhantomXVectorEnv

pytest.importorskip("mujoco")

BASE = {"backend": "mujoco", "sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.08}
WALL_CLOCK = ("sim_s_per_wall_s", "_sim_s_per_wall_s")


def assert_same(a, b, path="info"):
    """Equal keys (in order), types and bits, recursively (wall-clock entries left out)."""
    assert type(a) is type(b), (path, type(a), type(b))
    if isinstance(a, dict):
        ka = [k for k in a if k not in WALL_CLOCK]
        kb = [k for k in b if k not in WALL_CLOCK]
        assert ka == kb, (path, ka, kb)
        for k in ka:
            assert_same(a[k], b[k], f"{path}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for j, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{path}[{j}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, (path, a.dtype, b.dtype)
        if a.dtype == object:
            for j, (x, y) in enumerate(zip(a, b)):
                assert_same(x, y, f"{path}[{j}]")
        else:
            assert a.tobytes() == b.tobytes(), (path, a, b)
    elif isinstance(a, float):
        assert (math.isnan(a) and math.isnan(b)) or np.float64(a).tobytes() == \
            np.float64(b).tobytes(), (path, a, b)
    else:
        assert a == b, (path, a, b)


CASES = {
    "walk_random_actions": ({"task": "walk_table_e1"}, "NextStep"),
    "walk_scalar_controller": ({"task": "walk_table_e1", "controller": "scalar"}, "NextStep"),
    "blocks_priv_dr": ({"task": "walk_random_blocks", "privileged_observations": True,
                        "domain_randomization": True, "terrain_seeds": list(range(20)),
                        "reward_weights": {"alive": 0.5, "tilt": 0.2, "tilt_rate": 0.1,
                                           "progress_deficit": 0.3}}, "SameStep"),
    "board_no_trace": ({"task": "balance_board", "keep_trace": False}, "NextStep"),
    "rocks_servo": ({"task": "rocks", "control_mode": "servo"}, "SameStep"),
    "blocks_crossing": ({"task": "walk_random_blocks", "finish_x_m": -1.0,
                         "episode_seconds": 0.2}, "NextStep"),
    "history_priv": ({"task": "walk_table_e1", "observation_history": 3,
                      "privileged_observations": True}, "NextStep"),
    "servo_history": ({"task": "rocks", "control_mode": "servo", "observation_history": 2},
                      "SameStep"),
    "plant_history_dr": ({"task": "walk_random_blocks", "privileged_plant": True,
                          "observation_history": 2, "terrain_seeds": list(range(20)),
                          "domain_randomization": {"command_latency_steps": [0, 5],
                                                   "compliance_slope_ticks": [32, 128]}},
                         "SameStep"),
}


@pytest.mark.parametrize("case", list(CASES))
def test_batched_episode_layer_equals_per_robot(case):
    kw, mode = CASES[case]
    kw = {**BASE, **kw}
    n, steps = 3, 22
    on = PhantomXVectorEnv(n, autoreset_mode=mode, **kw)
    off = PhantomXVectorEnv(n, autoreset_mode=mode, batched_episode=False, **kw)
    assert on.batched_episodes is not None and off.batched_episodes is None
    try:
        out_on, out_off = on.reset(seed=21), off.reset(seed=21)
        assert_same(out_on, out_off, "reset")
        assert on.batched_episodes.batched.all()
        on.batched_episodes.trace_buf = np.zeros((n, 2, 11))  # grown as the samples come
        rng = np.random.default_rng(2)
        size = on.single_action_space.shape[0]
        done = 0
        for k in range(steps):
            if on.control_mode == "servo":
                ticks = np.stack([e.last_sensor_reading[0] for e in on.envs])
                a = on.envs[0].ticks_to_action(ticks) + rng.normal(0.0, 0.05, (n, size))
                if k == 5:
                    a[1] = rng.uniform(-1, 1, size)  # a violent step: falls
            else:
                a = rng.uniform(-1.3, 1.3, (n, size))
                a[k % n] = 0.0
            r_on, r_off = on.step(a), off.step(a)
            assert_same(r_on, r_off, f"step {k}")
            assert_same(on.robot_infos, off.robot_infos, f"robot_infos {k}")
            if k % 7 == 3:  # the trace read mid-episode (its samples flushed), then on
                for e_on, e_off in zip(on.envs, off.envs, strict=True):
                    assert_same(e_on._task.trace.arrays(), e_off._task.trace.arrays())
            done += int(np.sum(r_on[2] | r_on[3]))
        assert done >= n
    finally:
        on.close()
        off.close()


def test_sb3_layout_infos_and_action_repeat():
    kw = {**BASE, "task": "walk_table_e1"}
    on = PhantomXVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP, action_repeat=3, **kw)
    off = PhantomXVectorEnv(2, autoreset_mode=AutoresetMode.SAME_STEP, action_repeat=3,
                            batched_episode=False, **kw)
    on.batch_infos = off.batch_infos = False
    try:
        assert_same(on.reset(seed=3), off.reset(seed=3))
        rng = np.random.default_rng(0)
        for _ in range(8):
            a = rng.uniform(-1, 1, (2, 6))
            assert_same(on.step(a), off.step(a))
            assert_same(on.robot_infos, off.robot_infos)
            assert_same(on.robot_finals, off.robot_finals)
    finally:
        on.close()
        off.close()


def test_a_setpoint_schedule_keeps_the_per_robot_path():
    kw = {**BASE, "task": "walk_table_e1", "setpoint_schedule": [[0.0, 0.1, 0.0, 0.0],
                                                                  [0.03, 0.11, 0.0, 0.0]]}
    on = PhantomXVectorEnv(2, **kw)
    off = PhantomXVectorEnv(2, batched_episode=False, **kw)
    try:
        assert_same(on.reset(seed=1), off.reset(seed=1))
        assert not on.batched_episodes.batched.any()
        for _ in range(10):
            a = np.zeros((2, 6))
            assert_same(on.step(a), off.step(a))
    finally:
        on.close()
        off.close()


def test_a_robot_reset_outside_the_vector_env_is_taken_in():
    on = PhantomXVectorEnv(2, **BASE)
    off = PhantomXVectorEnv(2, batched_episode=False, **BASE)
    try:
        assert_same(on.reset(seed=4), off.reset(seed=4))
        for k in range(6):
            if k == 3:
                assert_same(on.envs[1].reset(seed=9), off.envs[1].reset(seed=9))
            a = np.full((2, 6), 0.3)
            assert_same(on.step(a), off.step(a))
            assert_same(on.robot_infos, off.robot_infos)
    finally:
        on.close()
        off.close()


def test_falls_terminate_alike():
    """Robot 0 folds its legs (servo goals at tick 0: the body lands on the ground, a fall by
    body contact) and is autoreset; robot 1 holds its pose."""
    kw = {**BASE, "task": "walk_table_e1", "control_mode": "servo", "episode_seconds": 0.4,
          "reward_weights": {"alive": 0.5}}
    on = PhantomXVectorEnv(2, **kw)
    off = PhantomXVectorEnv(2, batched_episode=False, **kw)
    try:
        assert_same(on.reset(seed=6), off.reset(seed=6))
        falls = 0
        for _ in range(45):
            ticks = np.stack([e.last_sensor_reading[0] for e in on.envs])
            a = on.envs[0].ticks_to_action(ticks)
            a[0] = -1.0
            r_on, r_off = on.step(a), off.step(a)
            assert_same(r_on, r_off)
            assert_same(on.robot_infos, off.robot_infos)
            falls += int(r_on[2].sum())
        assert falls >= 1
    finally:
        on.close()
        off.close()
