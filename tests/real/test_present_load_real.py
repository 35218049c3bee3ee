"""RealBackend.read_present_load through the servo-bus emulator: decoding, the config's servo
signs, a silent servo holding its last value, and the HIL rig feeding the sim's drive."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hexapod_gym.real.backend import RealBackend
from hexapod_gym.real.config import load_config
from hexapod_gym.real.emulators import ServoBusEmulator
from hexapod_gym.robot.ax12 import encode_present_load


@pytest.fixture
def servo_only():
    cfg = load_config()
    emu = ServoBusEmulator(cfg.bus.servo_ids).start()
    cfg = cfg.with_ports(bus=emu.path)
    # two servos mounted reversed: their loads change sign
    signs = tuple(-1 if k in (1, 14) else 1 for k in range(18))
    cfg = replace(cfg, imu=None, force=None, bus=replace(cfg.bus, signs=signs))
    yield cfg, emu
    emu.close()


def test_backend_reads_load_with_signs_and_validity(servo_only):
    cfg, emu = servo_only
    ids = cfg.bus.servo_ids
    raw_load = np.linspace(-0.9, 0.9, 18)
    emu.set_present_load(dict(zip(ids, encode_present_load(raw_load).tolist())))
    with RealBackend(cfg, start_sensors=False) as be:
        assert be.has_present_load
        load = be.read_present_load()
        expected = np.asarray(cfg.bus.signs) * np.rint(raw_load * 1023) / 1023
        assert expected[14] < 0 < raw_load[14] and expected[1] > 0 > raw_load[1]
        np.testing.assert_allclose(load, expected, atol=1e-12)
        assert be.load_validity.all()
        emu.silent_ids = {ids[3]}
        emu.set_present_load(dict.fromkeys(ids, 0))
        load2 = be.read_present_load()
        assert load2[3] == load[3] and not be.load_validity[3]
        assert np.all(load2[np.arange(18) != 3] == 0)
        assert be.invalid_load_readings == 1


def test_emulated_env_estimates_from_the_loads_on_the_bus():
    """backend='emulated': the HIL rig writes the simulated servos' drive into register 40, the
    real backend reads it back over the serial stack, the estimate is made from it."""
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv

    env = PhantomXPostureEnv("stand", backend="emulated", episode_seconds=0.2,
                             sim_config=SimConfig(settle_s=0.1), force_source="estimated_load")
    try:
        env.reset(seed=1)
        for _ in range(10):
            env.step(np.zeros(env.action_space.shape))
        rig = env._slot._rig
        np.testing.assert_allclose(env.backend.read_present_load(), rig.sim.read_present_load(),
                                   atol=1e-12)
        forces = env.last_sensor_reading[2]
        est = env._episode.force_source.last_estimate
        np.testing.assert_array_equal(forces, est.foot_forces_sensor_n)  # what the controller saw
        assert np.all(np.isfinite(forces)) and not est.singular.any()
    finally:
        env.close()
