"""MujocoRobots' per-period work without per-robot Python: the body contacts from contact
sensors equal the contact loop through walks and falls on four terrains; the batched goal
write equals per-robot writes (latency queue included) and names a bad robot; the IMU kernel
with its pre-drawn noise equals the single backend wherever the IMU falls in the period."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("mujoco")

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.mujoco_backend import MujocoBackend
from hexapod_gym.backends.mujoco_batch import MujocoRobots
from hexapod_gym.backends.sensors import FootForceParams, ImuParams
from hexapod_gym.robot import geometry
from hexapod_gym.terrain.registry import make_terrain

TERRAINS = ("table_e1", "rocks", "balance_board", "table_e1_foam")
#: femur and tibia fold directions (per side sign): two of them drop the body on the ground
FOLDS = ((-1, -1), (1, 1), (-1, 1))


def _goals(g0: np.ndarray, k: int, fold: tuple[int, int]) -> np.ndarray:
    """Period k's goals: a sine walk for 60 periods, then the legs fold to the fold's ends."""
    sign = geometry.servo_side_sign()
    g = g0.astype(float) + 30 * np.sin(2 * np.pi * k / 40 + np.arange(18))
    if k > 60:
        d = min(k - 60, 100) * 3.0
        g[1::3] = g0[1::3] + fold[0] * d * sign[1::3]
        g[2::3] = g0[2::3] + fold[1] * d * sign[2::3]
    return np.clip(np.rint(g), 0, 1023).astype(np.int64)


def test_body_contacts_from_sensors_equal_the_contact_loop_through_falls():
    cases = list(itertools.product(TERRAINS, FOLDS))
    terrains = [make_terrain(t, body_height_gait_m=geometry.STANDING_BODY_HEIGHT_M)
                for t, _ in cases]
    touched = dict.fromkeys(TERRAINS, 0)
    with MujocoRobots(len(cases), SimConfig(settle_s=0.2), terrains, seed=3) as robots:
        assert all(b._body_contact_adr is not None for b in robots.robots)
        g0 = [b.initial_goal_ticks.copy() for b in robots.robots]
        for k in range(200):
            robots.write_goal_ticks(range(len(cases)),
                                    np.stack([_goals(g, k, f) for g, (_, f) in zip(g0, cases)]))
            robots.step()
            for (terrain, _), b in zip(cases, robots.robots):
                want = b._body_contacts_loop()
                assert b.body_contacts() == want, (terrain, k)
                touched[terrain] += want > 0
    assert all(n > 20 for n in touched.values()), touched  # the body lay on each terrain


def _noisy(latency: int = 0, **changes) -> SimConfig:
    return replace(SimConfig(settle_s=0.2, command_latency_steps=latency,
                             imu=ImuParams(orientation_noise_std_rad=0.002,
                                           rate_noise_std_rad_s=0.01),
                             foot_force=FootForceParams(noise_std_n=0.05, bias_std_n=0.1)),
                   **changes)


def _state(b) -> list[np.ndarray]:
    imu = b.read_imu()
    return [b.read_present_ticks(), imu.quaternion_wxyz, imu.angular_rate_rad_s,
            np.array(imu.stamp_s), b.read_foot_forces_n(), np.array(b._v_qpos),
            np.array(b._v_qvel), np.array(b.mechanical_energy_j())]


def test_batched_goal_write_equals_per_robot_writes_with_latency():
    """Robots 0-2 (latency 0, 2, 3) written by one write_goal_ticks call, sometimes twice a
    period and sometimes not at all, against the same robots written one by one."""
    configs = [_noisy(0), _noisy(2), _noisy(3)]
    terrain = make_terrain("table_e1")
    with (MujocoRobots(3, configs, terrain, seed=4) as batched,
          MujocoRobots(3, configs, terrain, seed=4) as single):
        g0 = [b.initial_goal_ticks.copy() for b in batched.robots]
        for k in range(40):
            writes = 0 if k % 7 == 3 else (2 if k % 5 == 1 else 1)
            for w in range(writes):
                goals = np.stack([_goals(g, 2 * k + w, (1, 1)) for g in g0])
                batched.write_goal_ticks([0, 1, 2], goals)
                for b, g in zip(single.robots, goals):
                    b.write_goal_ticks(g)
            batched.step()
            single.step()
            for a, b in zip(batched.robots, single.robots):
                for x, y in zip(_state(a), _state(b)):
                    np.testing.assert_array_equal(x, y)
        # a subset, out of order, and a robot twice in one call
        goals = np.stack([_goals(g0[i], 99 + i, (1, 1)) for i in (2, 0, 2)])
        batched.write_goal_ticks([2, 0, 2], goals)
        for i, g in zip((2, 0, 2), goals):
            single.robots[i].write_goal_ticks(g)
        for _ in range(5):
            batched.step()
            single.step()
        for a, b in zip(batched.robots, single.robots):
            for x, y in zip(_state(a), _state(b)):
                np.testing.assert_array_equal(x, y)


def test_batched_goal_write_names_the_bad_robot():
    with MujocoRobots(3, SimConfig(settle_s=0.05), seed=0) as robots:
        good = np.stack([b.initial_goal_ticks for b in robots.robots])
        with pytest.raises(ValueError, match=r"shape \(3, 18\)"):
            robots.write_goal_ticks([0, 1, 2], good[:2])
        with pytest.raises(ValueError, match="robot indices"):
            robots.write_goal_ticks([0, 1, 3], good)
        bad = good.copy()
        bad[1, 4] = 1024
        with pytest.raises(ValueError, match=r"robot 1: goal_ticks outside 0..1023: "
                                             r"\{'RM_femur': 1024\}"):
            robots.write_goal_ticks([0, 1, 2], bad)
        bad = good.astype(float)
        bad[2, 0] = np.nan
        with pytest.raises(ValueError, match=r"robot 2: goal_ticks contains NaN or inf for "
                                             r"servos \['RR_coxa'\]"):
            robots.write_goal_ticks([0, 1, 2], bad)
        bad = good.astype(float)
        bad[0, 3] += 0.5
        with pytest.raises(ValueError, match="robot 0: goal_ticks must be whole ticks"):
            robots.write_goal_ticks([0, 1, 2], bad)
        with pytest.raises(ValueError, match="must be numeric"):
            robots.write_goal_ticks([0, 1, 2], good.astype(str))
        # nothing of the bad writes was queued or applied
        np.testing.assert_array_equal(robots.rows.goal, good.astype(float))


@pytest.mark.parametrize("changes", [
    {"settle_s": 0.2},                    # the IMU at each period's last step
    {"control_period_s": 0.008},          # 4 steps a period: anywhere in it
    {"imu": ImuParams(rate_hz=250.0, orientation_noise_std_rad=0.002,
                      rate_noise_std_rad_s=0.01)},   # two or three samples a period
    {"imu": ImuParams(orientation_bias_std_rad=0.01, rate_bias_std_rad_s=0.02)},
])
def test_batched_imu_and_noise_equal_the_single_backend(changes):
    cfg = _noisy(1, **changes)
    terrain = make_terrain("table_e1")
    single = MujocoBackend(cfg, terrain, seed=11)
    with MujocoRobots(2, [replace(cfg, imu=ImuParams()), cfg], terrain,
                      seed=[3, 11]) as robots:
        b = robots.robots[1]
        g0 = b.initial_goal_ticks.copy()
        for k in range(30):
            g = _goals(g0, k, (1, 1))
            single.write_goal_ticks(g)
            b.write_goal_ticks(g)
            single.step()
            robots.step()
            for x, y in zip(_state(b), _state(single)):
                np.testing.assert_array_equal(x, y)
    single.close()
