"""SimConfig.servo_zero_error_std_ticks: each servo's zero sits a fixed error off the kinematic
model's joint zero, in both engines and in a MuJoCo batch, one robot per seed."""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.robot import geometry

STD = 6.0  # ticks: large against the compliance margin (1 tick) so every joint shows it


def test_the_errors_are_one_fixed_draw_per_seed_and_bad_values_are_named():
    a = SimConfig(servo_zero_error_std_ticks=STD).servo_zero_errors_ticks()
    assert a.shape == (18,) and np.all(np.isfinite(a)) and np.any(a != 0)
    np.testing.assert_array_equal(a, SimConfig(servo_zero_error_std_ticks=STD)
                                  .servo_zero_errors_ticks())
    b = SimConfig(servo_zero_error_std_ticks=STD, servo_zero_error_seed=1)
    assert not np.array_equal(a, b.servo_zero_errors_ticks())
    np.testing.assert_allclose(SimConfig(servo_zero_error_std_ticks=2 * STD)
                               .servo_zero_errors_ticks(), 2 * a)
    np.testing.assert_array_equal(SimConfig().servo_zero_errors_ticks(), np.zeros(18))
    for bad in (-1.0, float("nan"), 17.0):
        with pytest.raises(ValueError, match="servo_zero_error_std_ticks"):
            SimConfig(servo_zero_error_std_ticks=bad)
    for bad in (-1, True, 1.5):
        with pytest.raises(ValueError, match="servo_zero_error_seed"):
            SimConfig(servo_zero_error_seed=bad)


def _settled_q(engine: str, cfg: SimConfig) -> tuple[np.ndarray, np.ndarray]:
    from hexapod_gym.backends.engines import make_sim_backend

    b = make_sim_backend(engine, cfg, None, 0)
    try:
        goal = b.initial_goal_ticks.copy()
        for _ in range(50):
            b.write_goal_ticks(goal)
            b.step()
        return b.true_joint_angles_rad().copy(), b.read_present_ticks().copy()
    finally:
        b.close()


@pytest.mark.parametrize("engine", ["pybullet", "mujoco"])
def test_the_servos_hold_the_joints_their_zero_error_off(engine):
    """Holding the same goals, each joint settles about -error / (sign x ticks per rad) from
    the exact robot's angle (less the compliance margin's tick and the load's change of sag),
    while the servos report about the same present ticks (the potentiometer reads in the
    servo's own frame)."""
    if engine == "mujoco":
        pytest.importorskip("mujoco")
    cfg = SimConfig(servo_zero_error_std_ticks=STD)
    q0, present0 = _settled_q(engine, SimConfig())
    q1, present1 = _settled_q(engine, cfg)
    err = cfg.servo_zero_errors_ticks()
    want = -err / (geometry.servo_side_sign() * geometry.TICKS_PER_RAD)
    moved_ticks = (q1 - q0) * geometry.TICKS_PER_RAD
    assert np.max(np.abs(moved_ticks - want * geometry.TICKS_PER_RAD)) < 2.5, moved_ticks
    assert np.corrcoef(q1 - q0, want)[0, 1] > 0.95
    assert np.max(np.abs(present1 - present0)) <= 2


def test_a_mujoco_batch_gives_each_robot_its_own_errors_as_the_single_backend_does():
    pytest.importorskip("mujoco")
    from hexapod_gym.backends.mujoco_backend import MujocoBackend
    from hexapod_gym.backends.mujoco_batch import MujocoRobots

    configs = [SimConfig(servo_zero_error_std_ticks=STD, servo_zero_error_seed=s, settle_s=0.1)
               for s in (0, 1)]
    singles = [MujocoBackend(c, seed=5) for c in configs]
    with MujocoRobots(2, configs, seed=[5, 5]) as robots:
        for k in range(20):
            for single, b in zip(singles, robots.robots):
                goal = single.initial_goal_ticks + (k % 5)
                single.write_goal_ticks(goal)
                b.write_goal_ticks(goal)
                single.step()
            robots.step()
            for single, b in zip(singles, robots.robots):
                np.testing.assert_array_equal(b.read_present_ticks(), single.read_present_ticks())
                np.testing.assert_array_equal(b.true_joint_angles_rad(),
                                              single.true_joint_angles_rad())
        a, b = (r.true_joint_angles_rad() for r in robots.robots)
        assert not np.array_equal(a, b)
    for single in singles:
        single.close()
