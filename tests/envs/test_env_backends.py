"""PhantomXPosture-v0 on its three backends: the simulator (default, unchanged), the real stack
over the simulator-driven emulators, the real robot (here: the errors when it is not there)."""

from __future__ import annotations

import math
import warnings

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import gymnasium as gym
import numpy as np
import pytest
import serial  # noqa: F401

import hexapod_gym
from hexapod_gym.backends.base import ImuReading
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.episode.state import RobotEstimate, SimTruth
from hexapod_gym.real.bus import BusError
from hexapod_gym.real.config import ConfigError, load_config

ENV_ID = hexapod_gym.ENV_ID
FAST = {"sim_config": SimConfig(settle_s=0.1)}


def make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


def run(env, seed, steps, rng=None):
    obs, info = env.reset(seed=seed)
    out, infos, rewards = [obs], [info], []
    for _ in range(steps):
        a = (np.zeros(env.action_space.shape, np.float32) if rng is None
             else rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        infos.append(info)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), infos


def test_sim_is_the_default_and_explicit_sim_is_the_same_trajectory():
    default = make(episode_seconds=0.5, **FAST)
    explicit = make(episode_seconds=0.5, backend="sim", **FAST)
    assert default.unwrapped.backend_name == "sim"
    o1, r1, i1 = run(default, 2, 30, np.random.default_rng(0))
    o2, r2, _ = run(explicit, 2, 30, np.random.default_rng(0))
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert i1[0]["backend"] == "sim" and i1[0]["ground_truth"] is True
    assert all(i["ground_truth"] is True for i in i1[1:])
    assert isinstance(i1[-1]["body_contacts"], int) and math.isfinite(i1[-1]["energy_j"])
    default.close()
    explicit.close()


def test_emulated_episode_through_the_env():
    env = make(task="stand", backend="emulated", episode_seconds=0.3, **FAST)
    u = env.unwrapped
    obs, info = env.reset(seed=3)
    assert info["backend"] == "emulated" and info["ground_truth"] is False
    assert obs.dtype == np.float32 and obs in env.observation_space
    rng = np.random.default_rng(1)
    n = 0
    while True:
        a = 0.2 * rng.uniform(-1, 1, 6).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        n += 1
        assert obs in env.observation_space and math.isfinite(r)
        assert isinstance(term, bool) and isinstance(trunc, bool)
        assert info["ground_truth"] is False
        # Attitude from the IMU (the observation's slice, before its float32 rounding).
        rp = obs[u.observation_slices["imu_roll_pitch"]]
        assert info["roll_rad"] == pytest.approx(float(rp[0]), abs=1e-6)
        assert info["pitch_rad"] == pytest.approx(float(rp[1]), abs=1e-6)
        assert info["body_contacts"] is None and info["energy_j"] is None
        assert info["reward_energy"] == 0.0 and info["reward_progress"] == 0.0
        assert info["base_position_m"][2] == info["height_m"]
        if term or trunc:
            break
    assert n == 30 and trunc and not term  # stands, truncated at the episode length
    m = info["episode_metrics"]
    assert m["steps"] == 30 and m["fell"] == 0.0 and m["max_abs_roll_deg"] < 2.0
    assert m["rms_height_error_mm"] < 5.0
    # The emulated robot really is the simulated one behind the serial stack.
    assert u._slot._rig is not None and u._slot._rig.sim_steps == 30
    # Same seed, same episode (lockstep): the first observations agree.
    o_a, _ = env.reset(seed=5)
    o_b, _ = env.reset(seed=5)
    np.testing.assert_array_equal(o_a, o_b)
    env.close()
    assert u.backend is None and u._slot._rig is None


def test_emulated_passes_the_gymnasium_checker():
    from gymnasium.utils.env_checker import check_env

    env = make(task="stand", backend="emulated", episode_seconds=0.05, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)
        check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_robot_estimate_matches_the_truth_on_a_noiseless_imu(make_backend):
    be = make_backend(SimConfig(settle_s=0.1).noiseless(), seed=0)
    try:
        truth = SimTruth(be)
        est = RobotEstimate((0.0, 0.0))
        imu = be.read_imu()
        pos_t, r_t, p_t, y_t, contacts = truth.read(imu, 0.12)
        assert abs(pos_t[2] - 0.12) < 0.03  # the true {B} height, near the estimate
        pos_e, r_e, p_e, y_e, unknown = est.read(imu, 0.12)
        assert (r_e, p_e, y_e) == pytest.approx((r_t, p_t, y_t), abs=1e-3)
        assert contacts == 0 and unknown is None
        assert list(pos_e) == [0.0, 0.0, 0.12]
        assert truth.ground_truth and not est.ground_truth and est.energy_j() is None
    finally:
        be.close()
    # A 40 deg roll reads as one: the fall test works from the IMU alone.
    h = math.radians(40.0) / 2
    tilted = ImuReading(np.array([math.cos(h), math.sin(h), 0.0, 0.0]), np.zeros(3), 0.0)
    assert math.degrees(est.read(tilted, 0.1)[1]) == pytest.approx(40.0)


def test_real_backend_with_a_missing_config_or_device_is_a_clear_error(tmp_path):
    missing = tmp_path / "no_robot.yaml"
    with pytest.raises(ConfigError, match="configuration file not found.*no_robot.yaml"):
        make(backend="real", backend_config=str(missing))
    with pytest.raises(ConfigError, match="not found"):
        make(backend="emulated", backend_config=missing)
    # A valid config whose USB2AX is not plugged in: construction is fine (nothing opened),
    # the first reset names the port.
    port = tmp_path / "ttyACM-absent"
    cfg = load_config().with_ports(bus=str(port))
    env = make(backend="real", backend_config=cfg)
    with pytest.raises(BusError, match=str(port)):
        env.reset(seed=0)
    env.close()


@pytest.mark.parametrize("backend", ["emulated", "real"])
def test_simulator_only_options_raise_with_another_backend(backend):
    for kwargs, what in (({"render_mode": "rgb_array"}, "rendering"),
                         ({"domain_randomization": True}, "domain randomisation"),
                         ({"domain_randomization": {"friction_scale": (0.5, 1.0)}},
                          "domain randomisation"),
                         ({"privileged_observations": True}, "privileged")):
        with pytest.raises(ValueError, match=f"{what}.*backend='sim'"):
            make(backend=backend, **kwargs)


def test_bad_backend_arguments_raise():
    with pytest.raises(ValueError, match="backend must be one of"):
        make(backend="hardware")
    with pytest.raises(ValueError, match="backend_config"):
        make(backend_config="robot.yaml")
    with pytest.raises(ValueError, match="hil_mode"):
        make(backend="emulated", hil_mode="fast")
    with pytest.raises(ValueError, match="control_period_s"):
        make(backend="emulated", sim_config=SimConfig(control_period_s=0.02))


def test_force_loop_calibration_reaches_the_simulated_controllers_only():
    """``SimConfig.force_loop`` is the simulator's calibration against the robot: the sim and
    MuJoCo envs' controllers get the scaled gains, the robot's stack (emulated, real) the
    tables' own."""
    from dataclasses import replace

    from hexapod_gym.backends.config import ForceLoopCalibration
    from hexapod_gym.control.params import params_for

    cfg = replace(FAST["sim_config"], force_loop=ForceLoopCalibration(standing_k_p=0.25))
    base = params_for("standing").leg.k_p
    for backend, k_p in (("sim", 0.25 * base), ("mujoco", 0.25 * base), ("emulated", base)):
        env = make(task="stand", backend=backend, sim_config=cfg)
        assert env.unwrapped.controller_params.leg.k_p == pytest.approx(k_p), backend
        env.close()
