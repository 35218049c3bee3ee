"""force_source of the env / Episode: 'sensor' is today's episode bit for bit, 'sensor_z' gives
the same goals (the controller reads only z), the estimated sources run without the foot
sensors, and bad values are named."""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control import PostureController
from hexapod_gym.control.params import params_for
from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.force_source import ForceSource, make_force_source

KW = {"task": "roll_step", "episode_seconds": 0.6}


def _run(**kw):
    env = PhantomXPostureEnv(**{**KW, **kw})
    try:
        obs, _ = env.reset(seed=3)
        out = [obs]
        zero = np.zeros(env.action_space.shape)
        for _ in range(40):
            obs, *_ = env.step(zero)
            out.append(obs)
        return np.array(out), env.last_diagnostics.goal_ticks.copy(), env
    finally:
        env.close()


def test_sensor_is_bit_identical_and_sensor_z_gives_the_same_goals(backend):
    base, goal0, _ = _run(backend=backend)
    same, _, env1 = _run(backend=backend, force_source="sensor")
    assert env1.force_source == "sensor" and env1._episode.force_source is None
    np.testing.assert_array_equal(base, same)
    _, goal2, _ = _run(backend=backend, force_source="sensor_z")
    np.testing.assert_array_equal(goal0, goal2)


def test_bad_force_source_is_named(backend):
    with pytest.raises(ValueError, match="force_source must be one of"):
        PhantomXPostureEnv(backend=backend, **KW, force_source="optoforce")
    with pytest.raises(ValueError, match="force_source_options"):
        PhantomXPostureEnv(backend=backend, **KW, force_source="sensor", force_source_options={"filter_hz": 5})
    with pytest.raises(ValueError, match="force_source_options"):
        PhantomXPostureEnv(backend=backend, **KW, force_source="estimated_load", force_source_options={"gain": 2})
    env = PhantomXPostureEnv(backend=backend, **KW, force_source="estimated_position",
                             force_source_options={"back_emf": False, "weight_calibration": True})
    env.close()


@pytest.mark.parametrize("source", ["estimated_load", "estimated_position"])
def test_estimated_source_runs_an_episode_on_its_estimate(source, backend):
    env = PhantomXPostureEnv(**KW, backend=backend, force_source=source,
                             force_source_options={"filter_hz": 15.0})
    try:
        env.reset(seed=0)
        done, n = False, 0
        while not done:
            seen = env.last_sensor_reading[2]  # what the controller steps on
            _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape))
            done, n = term or trunc, n + 1
        np.testing.assert_array_equal(env.last_diagnostics.posture.foot_force_z_n, seen[:, 2])
        assert n == 60 and not info["fell"]
        _, _, forces = env.last_sensor_reading
        est = env._episode.force_source.last_estimate
        assert est is not None and not est.singular.any()
        # the controller saw the estimate, not the sensors; standing on six feet it carries
        # roughly the robot's weight (20.9 N)
        sensors = env.backend.read_foot_forces_n()
        assert not np.array_equal(forces, sensors)
        assert 12.0 < forces[:, 2].sum() < 30.0
    finally:
        env.close()


def test_episode_hook_and_backend_check(make_backend):
    b = make_backend(SimConfig().noiseless(), seed=0)
    try:
        ctrl = PostureController(params_for("standing"), "compensated", b.control_period_s)
        src = make_force_source("estimated_load", b, weight_calibration=True)
        ep = Episode(b, ctrl, force_source=src)
        first = ep.begin()
        assert first.foot_forces_n[:, 2].sum() == pytest.approx(20.9 * np.cos(0.0), rel=0.02)
        assert src.gain > 1.0  # the uncalibrated estimate is low (gear friction, dead band)
        ep.step()
        assert make_force_source("sensor", b) is None
    finally:
        b.close()

    class NoLoad(type(b)):  # the same engine, without the register
        has_present_load = False

    b2 = NoLoad(SimConfig(settle_s=0.02), seed=0)
    try:
        with pytest.raises(ValueError, match="present load"):
            Episode(b2, None, force_source=ForceSource("estimated_load"))
        from hexapod_gym.backends.base import ServoBackend

        with pytest.raises(NotImplementedError):  # the protocol's default for other backends
            ServoBackend.read_present_load(b2)
    finally:
        b2.close()
