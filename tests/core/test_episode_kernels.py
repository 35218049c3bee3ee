"""The episode kernels (hexapod_gym.core.episode) give, bit for bit, what the per-robot episode
layer gave when it was recorded (``scripts/record_episode_fixtures.py``, run at 8b891cc:
read_sensors, update_gait, observe, the reward terms, velocity / fall / crossing, the running
summary over four cases), and what the Python implementation gives on inputs the recording
does not reach (falls, every reward term, NaN, ties)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from recorder_scripts import load_recorder

from hexapod_gym.core import episode as K
from hexapod_gym.episode.rewards import REWARD_TERMS, RewardFunction, RewardWeights, StepState
from hexapod_gym.metrics import RunningPostureSummary

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "core" / "episode_layer.npz"


REC = load_recorder("record_episode_fixtures")


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(FIXTURES) as f:
        return {k: f[k] for k in f.files}


def _env(name):
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.envs import PhantomXPostureEnv

    return PhantomXPostureEnv(backend="mujoco", sim_config=SimConfig(settle_s=0.1),
                              episode_seconds=0.2, **REC.CASES[name])


def _bits_equal(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, (a.shape, b.shape, a.dtype, b.dtype)
    assert a.tobytes() == b.tobytes(), np.flatnonzero(a.reshape(-1) != b.reshape(-1))[:10]


def _rows(n):
    return np.arange(n, dtype=np.int64)


@pytest.mark.parametrize("name", list(REC.CASES))
def test_proprioceptive_height_equals_recorded(name, recorded):
    f = {k.split("/")[1]: v for k, v in recorded.items() if k.startswith(name + "/")}
    env = _env(name)
    post = env.controller_params.posture
    n = f["rs_h"].shape[0]
    last = np.nan_to_num(f["rs_last"])
    has = ~np.isnan(f["rs_last"])
    h, feet = np.zeros(n), np.zeros(n, dtype=np.int64)
    K.proprioceptive_height(_rows(n), f["rs_ticks"], f["rs_forces"], K.INV_SIGN_TPR,
                            K.OFFSET_FEMUR_RAD, K.OFFSET_TIBIA_RAD,
                            np.full(n, post.contact_threshold_n),
                            np.full(n, post.height_from_contact_feet), last, has, h, feet)
    _bits_equal(h, f["rs_h"])
    _bits_equal(feet.astype(float), f["rs_n"])
    env.close()


@pytest.mark.parametrize("name", list(REC.CASES))
def test_gait_observation_equals_recorded(name, recorded):
    f = {k.split("/")[1]: v for k, v in recorded.items() if k.startswith(name + "/")}
    g_in, g_out = f["g_in"], f["g_out"]
    n = g_in.shape[0]
    parity = g_in[:, 2].astype(np.int64)
    prev = g_in[:, 3].copy()
    out = np.zeros((n, 3))
    K.gait_observation(_rows(n), g_in[:, 0].copy(), g_in[:, 1] != 0, parity, prev, out)
    _bits_equal(out, g_out[:, :3])
    _bits_equal(parity.astype(float), g_out[:, 3])
    _bits_equal(prev, g_out[:, 4])


def observation_index(slices) -> np.ndarray:
    names = ("present_ticks", "imu_quaternion", "imu_roll_pitch", "imu_angular_rate",
             "foot_forces", "command", "setpoints", "height_estimate", "gait_phase",
             "gait_swing", "vmc_output", "base_position")
    return np.array([slices[k].start if k in slices else -1 for k in names], dtype=np.int64)


@pytest.mark.parametrize("name", list(REC.CASES))
def test_observations_equal_recorded(name, recorded):
    f = {k.split("/")[1]: v for k, v in recorded.items() if k.startswith(name + "/")}
    env = _env(name)
    ob = env._obs
    n = f["o_h"].shape[0]
    out = np.zeros((n, ob.size), dtype=np.float32)
    K.build_observations(_rows(n), observation_index(ob.slices), f["o_ticks"], f["o_quat"],
                         f["o_rate"], f["o_forces"], f["o_cmd"], f["o_sp"], f["o_h"],
                         f["o_gait"], f["o_swing"], ob.control_mode == "residual",
                         f["o_diag_on"] != 0, f["o_diag"], ob.privileged, f["o_priv"], ob.low,
                         ob.high, out)
    _bits_equal(out, f["o_out"])
    env.close()


def _weights_arrays(weights: RewardWeights):
    w = np.array([float(getattr(weights, t)) for t in K.TERM_NAMES])
    widths = np.array([weights.posture_sigma_rad, weights.height_sigma_m,
                       weights.tilt_scale_rad, weights.tilt_rate_scale_rad_s,
                       weights.progress_target], dtype=float)
    return w, widths


def _run_rewards(weights, r_in, actions):
    n = r_in.shape[0]
    w, widths = _weights_arrays(weights)
    total, terms = np.zeros(n), np.zeros((n, 10))
    a_sq = np.array([float(np.dot(a, a)) for a in actions])
    K.reward_terms(_rows(n), r_in[:, 0:3].copy(), r_in[:, 3].copy(), r_in[:, 4].copy(),
                   actions, a_sq, np.nan_to_num(r_in[:, 5]), ~np.isnan(r_in[:, 5]),
                   float(r_in[0, 6]), r_in[:, 7] != 0, r_in[:, 8:10].copy(), w, widths, 2.0,
                   total, terms)
    return total, terms


@pytest.mark.parametrize("name", list(REC.CASES))
def test_rewards_equal_recorded(name, recorded):
    f = {k.split("/")[1]: v for k, v in recorded.items() if k.startswith(name + "/")}
    env = _env(name)
    total, terms = _run_rewards(env.reward_weights, f["r_in"], f["r_action"])
    _bits_equal(total, f["r_total"])
    active = ~np.isnan(f["r_terms"][0])
    assert list(np.array(K.TERM_NAMES)[active]) == env._task.reward_function.names
    _bits_equal(terms[:, active], f["r_terms"][:, active])
    env.close()


def test_every_reward_term_equals_the_python_terms_with_falls():
    assert tuple(REWARD_TERMS) == K.TERM_NAMES
    rng = np.random.default_rng(1)
    n = 4000
    weights = RewardWeights(alive=0.3, tilt=0.2, tilt_rate=0.1, progress_deficit=0.4)
    fn = RewardFunction(weights)
    r_in = np.column_stack([
        rng.normal(0, 0.05, n), rng.normal(0, 0.05, n), rng.normal(0, 0.02, n),
        rng.normal(0, 0.2, n), rng.choice([0.0, 0.1, 0.25], n), rng.normal(0, 0.01, n),
        np.full(n, 0.01), rng.uniform(size=n) < 0.3, rng.normal(0, 1.0, n),
        rng.normal(0, 1.0, n)])
    r_in[::7, 5] = np.nan  # energy unknown
    for size in (6, 18):
        actions = rng.uniform(-1, 1, (n, size))
        total, terms = _run_rewards(weights, r_in, actions)
        for i in range(0, n, 3):
            e = r_in[i]
            ref, info = fn(StepState(e[0], e[1], e[2], e[3], e[4], actions[i],
                                     None if math.isnan(e[5]) else e[5], e[6], bool(e[7]),
                                     e[8], e[9]))
            assert total[i] == ref
            for t, name in enumerate(K.TERM_NAMES):
                assert terms[i, t] == info[f"reward_{name}"], (i, name)


def test_step_terms_equal_recorded_and_the_fall_test(recorded):
    for name in REC.CASES:
        a_in, a_out = recorded[f"{name}/a_in"], recorded[f"{name}/a_out"]
        n = a_in.shape[0]
        rows = _rows(n)
        v, rates, de = np.zeros(n), np.zeros((n, 2)), np.zeros(n)
        fell, crossed = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
        K.step_terms(rows, a_in[:, 0].copy(), a_in[:, 1].copy(), a_in[:, 2].copy(),
                     np.zeros((n, 2)), a_in[:, 4:7].copy(), a_in[:, 7].copy(),
                     float(a_in[0, 3]), a_in[:, 8].copy(), a_in[:, 9].copy(), np.zeros((n, 2)),
                     a_in[:, 10].astype(np.int64), np.zeros(n), np.zeros(n), a_in[:, 12].copy(),
                     v, rates, de, fell, crossed)
        _bits_equal(v, a_out[:, 0])
        _bits_equal(fell.astype(float), a_out[:, 1])
        K.step_terms(rows, a_in[:, 11].copy(), a_in[:, 1].copy(), a_in[:, 2].copy(),
                     np.zeros((n, 2)), a_in[:, 4:7].copy(), a_in[:, 7].copy(),
                     float(a_in[0, 3]), a_in[:, 8].copy(), a_in[:, 9].copy(), np.zeros((n, 2)),
                     a_in[:, 10].astype(np.int64), np.zeros(n), np.zeros(n), a_in[:, 12].copy(),
                     v, rates, de, fell, crossed)
        _bits_equal(crossed.astype(float), a_out[:, 2])
    # falls: tilt beyond 30 deg either way, or a body contact; crossing at the line
    roll = np.array([0.0, 0.6, -0.6, 0.0, 0.0, K.FALL_TILT_RAD])
    pitch = np.array([0.0, 0.0, 0.0, -0.6, 0.0, 0.0])
    bc = np.array([0, 0, 0, 0, 2, 0])
    x = np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.0])
    n = 6
    fell, crossed = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    K.step_terms(_rows(n), x, np.zeros(n), np.zeros(n), np.zeros((n, 2)), np.zeros((n, 3)),
                 np.zeros(n), 0.01, roll, pitch, np.zeros((n, 2)), bc, np.zeros(n), np.zeros(n),
                 np.array([1.0, 2.5, np.nan, 0.0, 0.0, 0.0]), np.zeros(n), np.zeros((n, 2)),
                 np.zeros(n), fell, crossed)
    assert fell.tolist() == [False, True, True, True, True, False]
    assert crossed.tolist() == [True, False, False, True, True, True]


@pytest.mark.parametrize("name", list(REC.CASES))
def test_running_summary_equals_recorded(name, recorded):
    m_in, m_out = recorded[f"{name}/m_in"], recorded[f"{name}/m_out"]
    sf = np.zeros((1, len(K.SUMMARY_FLOATS)))
    si = np.zeros((1, len(K.SUMMARY_INTS)), dtype=np.int64)
    out = np.zeros((1, len(K.METRIC_KEYS)))
    row = _rows(1)
    got = []
    for s in m_in:
        if s[8]:  # a new summary
            sf[:] = 0.0
            sf[0, 6] = math.inf
            si[:] = 0
        K.running_summary_add(row, s[0:1], s[1:2], s[2:3], s[3:4], s[4:5].astype(np.int64),
                              s[5:6], s[6:7], s[7:8] != 0, sf, si)
        K.running_summary_metrics(row, sf, si, out)
        got.append(out[0].copy())
    _bits_equal(np.array(got), m_out)


def test_running_summary_equals_python_on_falls_and_nan_heights():
    rng = np.random.default_rng(3)
    ref = RunningPostureSummary()
    sf = np.zeros((1, len(K.SUMMARY_FLOATS)))
    sf[0, 6] = math.inf
    si = np.zeros((1, len(K.SUMMARY_INTS)), dtype=np.int64)
    out = np.zeros((1, len(K.METRIC_KEYS)))
    for k in range(500):
        t, er, ep = k * 0.01, rng.normal(0, 0.05), rng.normal(0, 0.05)
        eh = math.nan if k % 5 == 0 else rng.normal(0, 0.01)
        feet, x, y = int(rng.integers(0, 7)), rng.normal(0, 1e-3), rng.normal(0, 1e-3)
        fell = k == 300
        ref.add(t, er, ep, eh, feet, x, y, fell)
        K.running_summary_add(_rows(1), np.array([t]), np.array([er]), np.array([ep]),
                              np.array([eh]), np.array([feet]), np.array([x]), np.array([y]),
                              np.array([fell]), sf, si)
    K.running_summary_metrics(_rows(1), sf, si, out)
    m = ref.metrics()
    assert list(m) == list(K.METRIC_KEYS)
    _bits_equal(out[0], np.array([m[k] for k in K.METRIC_KEYS], dtype=float))


def test_cpython_hypot_equals_math_hypot():
    rng = np.random.default_rng(4)
    for scale in (1e-4, 1.0, 1e-300, 1e-310, 1e300):
        a, b = rng.normal(0, scale, 20000), rng.normal(0, scale, 20000)
        a[:5] = 0.0
        b[3:8] = 0.0
        for x, y in zip(a.tolist(), b.tolist()):
            assert K.cpython_hypot(x, y) == math.hypot(x, y), (x, y)
    assert K.cpython_hypot(math.inf, math.nan) == math.inf
    assert math.isnan(K.cpython_hypot(1.0, math.nan))
