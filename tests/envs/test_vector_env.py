"""PhantomXVectorEnv: N robots in one process against Gymnasium's SyncVectorEnv of single envs
and the single env itself, bit for bit; autoreset; seeds; bad actions. Every test that steps
robots runs on each simulated engine (the ``backend`` fixture of conftest.py)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import hexapod_gym
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control import PostureController
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.envs.vector import PhantomXVectorEnv
from hexapod_gym.rl.wrappers import ActionRepeat

ENV_ID = hexapod_gym.ENV_ID
# 8 control periods per episode: a 20-step run sees two autoresets per robot.
BASE_KW = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.08,
           "terrain": "random_blocks", "terrain_seeds": list(range(50))}


def _actions(rng, n, size, steps):
    """Random actions, some robots' rows zero (the classical controller, no residual)."""
    a = rng.uniform(-1.2, 1.2, (steps, n, size)).astype(np.float32)
    a[::3, 0] = 0.0
    return a


def _assert_infos_equal(a, b, path="infos"):
    assert set(a) == set(b), (path, sorted(set(a) ^ set(b)))
    for k in a:
        if k == "sim_s_per_wall_s" or k == "_sim_s_per_wall_s":  # wall-clock dependent
            continue
        va, vb = a[k], b[k]
        if isinstance(va, dict):
            _assert_infos_equal(va, vb, f"{path}[{k}]")
        elif isinstance(va, np.ndarray) and va.dtype == object:
            assert vb.dtype == object, (path, k)
            for x, y in zip(va, vb, strict=True):
                if isinstance(x, np.ndarray):
                    np.testing.assert_array_equal(x, y, err_msg=f"{path}[{k}]")
                else:
                    assert x == y or (x is None and y is None), (path, k, x, y)
        else:
            assert va.dtype == vb.dtype and va.shape == vb.shape, (path, k, va.dtype, vb.dtype)
            np.testing.assert_array_equal(va, vb, err_msg=f"{path}[{k}]")


def _without_wall_clock(infos):
    """A copy of batched infos without the wall-clock dependent entries."""
    out = {}
    for k, v in infos.items():
        if k in ("sim_s_per_wall_s", "_sim_s_per_wall_s"):
            continue
        out[k] = _without_wall_clock(v) if isinstance(v, dict) else v
    return out


def _sync(n, base, **kw):
    """SyncVectorEnv of n single envs made with ``base`` and ``kw``."""
    return gym.vector.SyncVectorEnv([lambda: gym.make(ENV_ID, **{**base, **kw})] * n,
                                    autoreset_mode=kw.pop("autoreset_mode",
                                                          AutoresetMode.NEXT_STEP))


@pytest.mark.parametrize("controller", ["batch", "scalar"])
def test_matches_sync_vector_env_bit_for_bit_with_autoresets(controller, backend):
    KW = {**BASE_KW, "backend": backend}
    n, steps = 3, 20
    vec = PhantomXVectorEnv(n, controller=controller, **KW)
    ref = _sync(n, KW)
    try:
        assert vec.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
        assert vec.single_observation_space == ref.single_observation_space
        assert vec.observation_space == ref.observation_space
        assert vec.action_space == ref.action_space
        obs, infos = vec.reset(seed=11)
        obs_r, infos_r = ref.reset(seed=11)
        np.testing.assert_array_equal(obs, obs_r)
        _assert_infos_equal(infos, infos_r)
        assert list(infos["backend_seed"]) == [11, 12, 13]
        done_seen = 0
        for a in _actions(np.random.default_rng(0), n, 6, steps):
            out, out_r = vec.step(a), ref.step(a)
            for x, y in zip(out[:4], out_r[:4], strict=True):
                assert x.dtype == y.dtype and x.shape == y.shape
                np.testing.assert_array_equal(x, y)
            _assert_infos_equal(out[4], out_r[4])
            assert data_equivalence(_without_wall_clock(out[4]), _without_wall_clock(out_r[4]),
                                    exact=True)
            done_seen += int(np.sum(out[2] | out[3]))
        assert done_seen == 2 * n
    finally:
        vec.close()
        ref.close()


def test_domain_randomisation_draws_per_robot_match_sync_vector_env(backend):
    KW = {**BASE_KW, "backend": backend}
    kw = {"domain_randomization": True}
    vec = PhantomXVectorEnv(2, **KW, **kw)
    ref = _sync(2, KW, **kw)
    try:
        obs, infos = vec.reset(seed=31)
        obs_r, infos_r = ref.reset(seed=31)
        np.testing.assert_array_equal(obs, obs_r)
        assert data_equivalence(infos, infos_r, exact=True)
        draws = infos["domain_randomization"]
        assert any(not np.array_equal(v[0], v[1]) for k, v in draws.items()
                   if not k.startswith("_"))  # the robots drew differently
        for a in _actions(np.random.default_rng(6), 2, 6, 10):
            out, out_r = vec.step(a), ref.step(a)
            for x, y in zip(out[:4], out_r[:4], strict=True):
                np.testing.assert_array_equal(x, y)
    finally:
        vec.close()
        ref.close()


def test_returned_observations_are_not_reused(backend):
    KW = {**BASE_KW, "backend": backend}
    vec = PhantomXVectorEnv(2, **KW)
    try:
        obs0, _ = vec.reset(seed=0)
        keep = obs0.copy()
        obs1 = vec.step(np.zeros((2, 6)))[0]
        assert obs1 is not obs0 and not np.shares_memory(obs0, obs1)
        np.testing.assert_array_equal(obs0, keep)
    finally:
        vec.close()


def test_same_step_autoreset_matches_sync_vector_env_with_final_obs(backend):
    KW = {**BASE_KW, "backend": backend}
    n = 2
    vec = PhantomXVectorEnv(n, autoreset_mode="SameStep", **KW)
    ref = _sync(n, KW, autoreset_mode=AutoresetMode.SAME_STEP)
    try:
        assert vec.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        vec.reset(seed=3)
        ref.reset(seed=3)
        for t, a in enumerate(_actions(np.random.default_rng(1), n, 6, 10)):
            out, out_r = vec.step(a), ref.step(a)
            for x, y in zip(out[:4], out_r[:4], strict=True):
                np.testing.assert_array_equal(x, y)
            if t == 7:  # the 8-period episodes end here and reset in the same step
                assert out[3].all() and out[4]["_final_obs"].all()
                for i in range(n):
                    np.testing.assert_array_equal(out[4]["final_obs"][i],
                                                  out_r[4]["final_obs"][i])
                assert (out[4]["time_s"] == 0.0).all()  # the new episodes' reset infos
            _assert_infos_equal(out[4], out_r[4])
    finally:
        vec.close()
        ref.close()


@pytest.mark.parametrize("control_mode,controller", [("residual", "batch"),
                                                     ("residual", "scalar"), ("servo", "auto")])
def test_one_robot_equals_the_single_env(control_mode, controller, backend):
    KW = {**BASE_KW, "backend": backend}
    kw = {**KW, "episode_seconds": 0.12, "control_mode": control_mode}
    vec = PhantomXVectorEnv(1, controller=controller, **kw)
    assert vec.controller_kind == (None if control_mode == "servo" else controller)
    env = PhantomXPostureEnv(**kw)
    try:
        obs, info = vec.reset(seed=5)
        obs_s, info_s = env.reset(seed=5)
        np.testing.assert_array_equal(obs[0], obs_s)
        assert info["terrain_seed"][0] == info_s["terrain_seed"]
        size = 6 if control_mode == "residual" else 18
        stand = env.ticks_to_action(
            PostureController(env.controller_params).standing_goal_ticks())
        rng = np.random.default_rng(2)
        for _ in range(12):
            a = rng.uniform(-1, 1, size).astype(np.float32)
            if control_mode == "servo":  # the standing pose, a few ticks of noise
                a = np.clip(stand + 0.01 * a, -1, 1).astype(np.float32)
            obs, rew, term, trunc, info = vec.step(a[None])
            obs_s, rew_s, term_s, trunc_s, info_s = env.step(a)
            np.testing.assert_array_equal(obs[0], obs_s)
            assert rew[0] == rew_s and term[0] == term_s and trunc[0] == trunc_s
            assert info["time_s"][0] == info_s["time_s"]
            np.testing.assert_array_equal(info["base_position_m"][0], info_s["base_position_m"])
        assert trunc[0] and info["_episode_metrics"][0]
        m, m_s = info["episode_metrics"], info_s["episode_metrics"]
        for k, v in m_s.items():
            if k != "sim_s_per_wall_s" and np.isscalar(v):
                assert m[k][0] == v or (np.isnan(v) and np.isnan(m[k][0])), k
        if control_mode == "residual":
            d, d_s = vec.envs[0].last_diagnostics, env.last_diagnostics
            for field in ("goal_ticks", "delta_z_m", "force_setpoints_n", "ik_targets_m",
                          "joint_angles_rad", "vmc_output"):
                np.testing.assert_array_equal(getattr(d, field), getattr(d_s, field))
    finally:
        vec.close()
        env.close()


def test_per_robot_seeds_terrains_and_determinism(backend):
    KW = {**BASE_KW, "backend": backend}
    n = 3
    runs = []
    for _ in range(2):
        vec = PhantomXVectorEnv(n, **KW)
        try:
            obs, infos = vec.reset(seed=20)
            traj = [obs]
            for a in _actions(np.random.default_rng(4), n, 6, 5):
                traj.append(vec.step(a)[0])
            runs.append((np.stack(traj), infos))
        finally:
            vec.close()
    np.testing.assert_array_equal(runs[0][0], runs[1][0])  # same seed, same trajectories
    infos = runs[0][1]
    assert list(infos["backend_seed"]) == [20, 21, 22]
    # robot i drew its terrain from its own generator (seed 20 + i): the single env's draw
    for i in range(n):
        env = PhantomXPostureEnv(**KW)
        try:
            assert env.reset(seed=20 + i)[1]["terrain_seed"] == infos["terrain_seed"][i]
        finally:
            env.close()
    assert not np.array_equal(runs[0][0][:, 0], runs[0][0][:, 1])  # robots differ
    # explicit per-robot seeds and terrains
    vec = PhantomXVectorEnv(2, **KW)
    try:
        _, infos = vec.reset(seed=[7, None], options={"terrain_seed": [3, 4]})
        assert infos["backend_seed"][0] == 7 and list(infos["terrain_seed"]) == [3, 4]
        with pytest.raises(ValueError, match="expected 2 seeds"):
            vec.reset(seed=[1, 2, 3])
    finally:
        vec.close()


def test_next_step_autoreset_resets_only_the_robot_that_ended(backend):
    KW = {**BASE_KW, "backend": backend}
    kw = {**KW, "episode_seconds": 0.05}  # 5 periods
    vec = PhantomXVectorEnv(2, **kw)
    try:
        vec.reset(seed=0)
        zeros = np.zeros((2, 6), np.float32)
        for _ in range(2):
            vec.step(zeros)
        # restart robot 1 only: it is now 2 periods behind robot 0
        _, infos = vec.reset(options={"reset_mask": np.array([False, True])})
        assert list(infos["_backend_seed"]) == [False, True]
        for _ in range(2):
            _, _, term, trunc, infos = vec.step(zeros)
        assert list(trunc) == [False, False]
        _, rew, term, trunc, infos = vec.step(zeros)  # robot 0's 5th period
        assert list(trunc) == [True, False] and not term.any()
        assert list(infos["_episode_metrics"]) == [True, False]
        assert infos["episode_metrics"]["steps"][0] == 5
        before = vec.envs[1].elapsed_steps
        # next step: robot 0 is reset (its action ignored, even a wild one), robot 1 steps
        wild = np.array([[1, -1, 1, -1, 1, -1], [0, 0, 0, 0, 0, 0]], np.float32)
        obs, rew, term, trunc, infos = vec.step(wild)
        assert rew[0] == 0.0 and not term[0] and not trunc[0]
        assert infos["time_s"][0] == 0.0 and infos["_task"][0] and not infos["_task"][1]
        assert vec.envs[0].elapsed_steps == 0 and vec.envs[1].elapsed_steps == before + 1
        assert infos["time_s"][1] == pytest.approx(0.04)
        # the reset observation is that of the robot's env reset (its generator goes on)
        ref = PhantomXPostureEnv(**kw)
        try:
            ref.reset(seed=0)
            for _ in range(5):
                ref.step(np.zeros(6))
            np.testing.assert_array_equal(obs[0], ref.reset()[0])
        finally:
            ref.close()
        obs, rew, term, trunc, infos = vec.step(zeros)  # robot 1's 5th period
        assert list(trunc) == [False, True] and infos["time_s"][0] == pytest.approx(0.01)
    finally:
        vec.close()


def test_disabled_autoreset_needs_masked_reset(backend):
    KW = {**BASE_KW, "backend": backend}
    vec = PhantomXVectorEnv(2, autoreset_mode=AutoresetMode.DISABLED,
                            **{**KW, "episode_seconds": 0.02})
    try:
        with pytest.raises(RuntimeError, match="need reset"):
            vec.step(np.zeros((2, 6)))
        vec.reset(seed=1)
        vec.step(np.zeros((2, 6)))
        _, _, _, trunc, _ = vec.step(np.zeros((2, 6)))
        assert trunc.all()
        with pytest.raises(RuntimeError, match=r"robot\(s\) \[0, 1\] need reset"):
            vec.step(np.zeros((2, 6)))
        with pytest.raises(ValueError, match="reset_mask"):
            vec.reset(options={"reset_mask": np.array([1, 0])})
        vec.reset(options={"reset_mask": np.array([True, True])})
        vec.step(np.zeros((2, 6)))
    finally:
        vec.close()


def test_action_repeat_matches_action_repeat_wrapper(backend):
    KW = {**BASE_KW, "backend": backend}
    n, repeat = 2, 3
    vec = PhantomXVectorEnv(n, action_repeat=repeat, **KW)
    ref = gym.vector.SyncVectorEnv(
        [lambda: ActionRepeat(gym.make(ENV_ID, **KW), repeat)] * n)
    try:
        np.testing.assert_array_equal(vec.reset(seed=9)[0], ref.reset(seed=9)[0])
        assert vec.dt == pytest.approx(0.03)
        for a in _actions(np.random.default_rng(5), n, 6, 8):  # 8-period episodes: 3+3+2
            out, out_r = vec.step(a), ref.step(a)
            for x, y in zip(out[:4], out_r[:4], strict=True):
                np.testing.assert_array_equal(x, y)
            _assert_infos_equal(out[4], out_r[4])
    finally:
        vec.close()
        ref.close()


def test_bad_actions_are_rejected_naming_the_robot(backend):
    KW = {**BASE_KW, "backend": backend}
    vec = PhantomXVectorEnv(3, **KW)
    try:
        _obs0, _ = vec.reset(seed=0)
        with pytest.raises(ValueError, match=r"shape \(3, 6\).*got \(3, 5\).*\(6,\)"):
            vec.step(np.zeros((3, 5)))
        with pytest.raises(ValueError, match=r"shape \(3, 6\).*got \(2, 6\).*num_envs=3"):
            vec.step(np.zeros((2, 6)))
        with pytest.raises(ValueError, match="numeric"):
            vec.step([["a"] * 6] * 3)
        bad = np.zeros((3, 6))
        bad[1, 2] = np.nan
        with pytest.raises(ValueError, match="robot 1 contain NaN"):
            vec.step(bad)
        bad[2, 0] = np.inf
        with pytest.raises(ValueError, match=r"robot \[1, 2\] contain NaN or inf"):
            vec.step(bad)
        # nothing moved: the next valid step is the first step of every robot
        _, _, _, _, infos = vec.step(np.zeros((3, 6)))
        assert list(infos["time_s"]) == [0.01] * 3
    finally:
        vec.close()


def test_bad_constructor_arguments(backend):
    KW = {**BASE_KW, "backend": backend}
    with pytest.raises(ValueError, match="num_envs"):
        PhantomXVectorEnv(0, **KW)
    with pytest.raises(ValueError, match="autoreset_mode"):
        PhantomXVectorEnv(1, autoreset_mode="Sometimes", **KW)
    with pytest.raises(ValueError, match="controller"):
        PhantomXVectorEnv(1, controller="gpu", **KW)
    with pytest.raises(ValueError, match="action_repeat"):
        PhantomXVectorEnv(1, action_repeat=0, **KW)
    with pytest.raises(ValueError, match="backend='real'.*num_envs=1"):
        PhantomXVectorEnv(2, backend="real")
    with pytest.raises(ValueError, match="render_mode='human'"):
        PhantomXVectorEnv(2, backend=backend, render_mode="human")
    with pytest.raises(ValueError, match="task="):  # the single env's own validation
        PhantomXVectorEnv(2, task="fly", **KW)


def test_make_vec_builds_the_vector_env(backend):
    KW = {**BASE_KW, "backend": backend}
    vec = gym.make_vec(ENV_ID, num_envs=2, **KW)
    try:
        assert isinstance(vec.unwrapped, PhantomXVectorEnv) and vec.num_envs == 2
        obs, _ = vec.reset(seed=0)
        assert obs.shape == (2, 82) and obs.dtype == np.float32
        assert vec.observation_space.contains(obs)
        obs, rew, *_ = vec.step(vec.action_space.sample())
        assert vec.observation_space.contains(obs) and rew.shape == (2,)
    finally:
        vec.close()
