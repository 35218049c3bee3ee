"""Composite controller (Figure 7.4) against tiny numpy fake backends.

Two fakes live here (numpy only, no simulator):

* ``KinematicBackend``: perfect servos (present = goal), level IMU, given foot forces.
* ``QuasiStaticBackend``: the body rests quasi-statically on unilateral ground springs under
  the feet (weight at the origin of {B}, small-angle equilibrium of eq 5.1), servos follow
  their goals with a first-order lag. It closes the loop through real sign conventions
  (FK height, IMU quaternion, force distribution, leg controllers), so a sign error anywhere
  makes the posture run away from its setpoint.

About the lag: with P = -K_P e_f and the standing K_P = 5e-3 m/N, a change of the force
setpoints moves the feet at once; if the body followed the feet within one VMC period the
loop gain through this path would be K_z K_P / 6 = 1.25 (height), K_phi K_P / sum(y^2) = 2.0
(roll), K_theta K_P / sum_corners(x^2) = 2.3 (pitch) - above 1. The real AX-12A servos are
slower than that (hexapod_ros interpolates one tick per 1.8 ms); the 0.1 s lag here stands
in for that.
"""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.backends.base import ImuReading, ServoBackend
from hexapod_gym.control import GaitCommand, PostureController, replace_nested, walking_params
from hexapod_gym.episode.core import run_controller
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import forward_kinematics, goal_ticks_for_feet
from hexapod_gym.robot.servo_map import ticks_to_radians

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
DT = 0.01


def quat_roll_pitch(roll: float, pitch: float) -> np.ndarray:
    """q = q_y(pitch) * q_x(roll), i.e. R = Ry(pitch) Rx(roll) (ZYX with zero yaw)."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    return np.array([cp * cr, cp * sr, sp * cr, -sp * sr])


class KinematicBackend(ServoBackend):
    """Perfect servos, fixed IMU and foot forces."""

    def __init__(self, start_ticks, forces_z=None, quat=LEVEL, dt=DT):
        self.control_period_s = dt
        self._start = np.asarray(start_ticks, dtype=np.int64)
        self.forces_z = np.full(6, 20.9 / 6) if forces_z is None else np.asarray(forces_z, float)
        self.quat = np.asarray(quat, float)
        self.written: list[np.ndarray] = []
        self.reset()

    def reset(self, seed=None):
        self._ticks = self._start.copy()
        self._t = 0.0

    def _write_goal_ticks(self, goal_ticks):
        self._ticks = goal_ticks.copy()
        self.written.append(goal_ticks.copy())

    def read_present_ticks(self):
        return self._ticks.copy()

    def read_imu(self):
        return ImuReading(self.quat.copy(), np.zeros(3), self._t)

    def read_foot_forces_n(self):
        f = np.zeros((6, 3))
        f[:, 2] = self.forces_z
        return f

    def step(self):
        self._t += self.control_period_s

    @property
    def time_s(self):
        return self._t


class QuasiStaticBackend(ServoBackend):
    """Body on ground springs under each foot, quasi-static, servos with a first-order lag."""

    def __init__(self, start_ticks, k=3000.0, weight=20.9, terrain=None, servo_tau=0.1, dt=DT):
        self.control_period_s = dt
        self.k, self.weight = k, weight
        self.terrain = np.zeros(6) if terrain is None else np.asarray(terrain, float)
        self.servo_tau = servo_tau
        self._start = np.asarray(start_ticks, float)
        self.reset()

    def reset(self, seed=None):
        self._t = 0.0
        self._present = self._start.copy()
        self._goal = self._start.copy()
        self._solve()

    def _solve(self):
        feet = forward_kinematics(ticks_to_radians(np.rint(self._present)).reshape(6, 3))
        x, y, z = feet.T
        m = np.stack([np.ones(6), y, -x], axis=1)  # world foot z = h + z + y*roll - x*pitch
        gmat = np.stack([np.ones(6), y, x])  # sum f = W, sum f y = 0, sum f x = 0
        c = self.terrain - z
        contact = np.ones(6, bool)
        for _ in range(20):
            a = gmat[:, contact] @ m[contact]
            b = gmat[:, contact] @ c[contact] - np.array([self.weight, 0, 0]) / self.k
            u = np.linalg.lstsq(a, b, rcond=None)[0]
            pen = c - m @ u
            new = pen > 0
            if np.array_equal(new, contact):
                break
            contact = new
        self.pose = u  # (height of {B} above the ground plane, roll, pitch)
        self.forces_z = self.k * np.maximum(pen, 0.0)

    def _write_goal_ticks(self, goal_ticks):
        self._goal = goal_ticks.astype(float)

    def read_present_ticks(self):
        return np.rint(self._present).astype(np.int64)

    def read_imu(self):
        return ImuReading(quat_roll_pitch(self.pose[1], self.pose[2]), np.zeros(3), self._t)

    def read_foot_forces_n(self):
        f = np.zeros((6, 3))
        f[:, 2] = self.forces_z
        return f

    def step(self):
        a = self.control_period_s / (self.servo_tau + self.control_period_s)
        self._present += a * (self._goal - self._present)
        self._solve()
        self._t += self.control_period_s

    @property
    def time_s(self):
        return self._t


# ---------------------------------------------------------------------------- open loop
@pytest.mark.parametrize("params", ["standing", "walking"])
def test_uncompensated_zero_command_gives_standing_goal_ticks_for_feet(params):
    c = PostureController(params, "uncompensated", DT)
    body_height = 0.042 if params == "standing" else 0.072
    expected = goal_ticks_for_feet(geometry.initial_foot_positions_body(body_height))
    np.testing.assert_array_equal(c.standing_goal_ticks(), expected)
    be = KinematicBackend(expected, forces_z=[0, 1, 5, 9, 0.2, 3])  # forces must not matter
    log = run_controller(c, be, 0.5)
    assert len(log) == 50
    for goal in be.written:
        np.testing.assert_array_equal(goal, expected)
    d = log[-1]
    np.testing.assert_array_equal(d.delta_z_m, 0.0)
    assert not d.vmc_updated and d.mode == "uncompensated"


def test_goal_ticks_valid_while_walking():
    c = PostureController("walking", "compensated", DT)
    be = KinematicBackend(c.standing_goal_ticks())
    log = run_controller(c, be, 3.0, command=GaitCommand(vx_m_s=0.082))
    for goal in be.written:
        assert goal.shape == (18,) and goal.dtype == np.int64
        assert goal.min() >= 0 and goal.max() <= 1023
    assert all(d.ik_reachable.all() for d in log)
    assert any(d.gait_swing.any() for d in log)


def test_vmc_runs_at_20_hz_and_phases_are_held_between_updates():
    c = PostureController("walking", "compensated", DT)
    be = KinematicBackend(c.standing_goal_ticks())
    log = run_controller(c, be, 2.0, command=(0.082, 0, 0))
    updates = [d.tick for d in log if d.vmc_updated]
    assert updates[:4] == [0, 5, 10, 15] and len(updates) == 40
    last = None
    for d in log:
        if d.vmc_updated:
            last = d
            # leg controllers get the phases inferred from the gait at the distribution tick
            np.testing.assert_array_equal(d.leg_swing, d.gait_swing)
        np.testing.assert_array_equal(d.leg_swing, last.leg_swing)
        np.testing.assert_array_equal(d.vmc_output, last.vmc_output)
    # a period that does not divide 0.05 s keeps a mean rate of 20 Hz
    c2 = PostureController("walking", "compensated", 0.02)
    be2 = KinematicBackend(c2.standing_goal_ticks(), dt=0.02)
    log2 = run_controller(c2, be2, 2.0)
    assert sum(d.vmc_updated for d in log2) == 40


def test_walking_distribution_uses_stance_tripod_and_zero_for_swing():
    c = PostureController("walking", "compensated", DT)
    be = KinematicBackend(c.standing_goal_ticks())
    log = run_controller(c, be, 3.0, command=(0.082, 0, 0))
    tripods = [d for d in log if d.vmc_updated and d.distribution_case == "tripod"]
    assert len(tripods) > 30
    for d in tripods:
        np.testing.assert_array_equal(d.distribution_legs, ~d.gait_swing)
        np.testing.assert_array_equal(d.force_setpoints_n[d.gait_swing], 0.0)
        assert np.all(d.force_setpoints_n <= 45.0) and np.all(d.force_setpoints_n >= -5.0)


def test_residual_hooks():
    p = walking_params()
    feet0 = geometry.initial_foot_positions_body(0.072)
    ticks0 = goal_ticks_for_feet(feet0)
    forces = np.zeros((6, 3))
    forces[:, 2] = 3.0
    a = PostureController(p, "compensated", DT)
    b = PostureController(p, "compensated", DT)
    for k in range(20):
        ga = a.step(ticks0, ImuReading(LEVEL, np.zeros(3), 0.0), forces)
        gb = b.step(
            ticks0,
            ImuReading(LEVEL, np.zeros(3), 0.0),
            forces,
            delta_z_residual_m=np.zeros(6),
            force_setpoint_residual_n=np.zeros(6),
        )
        np.testing.assert_array_equal(ga, gb)  # zero residual == classical controller
    res_z = np.array([0.01, -0.01, 0.0, 0.005, 0.0, -0.002])
    res_f = np.array([100.0, -100.0, 0, 0, 0, 0])
    a.step(ticks0, ImuReading(LEVEL, np.zeros(3), 0.0), forces)
    b.step(
        ticks0,
        ImuReading(LEVEL, np.zeros(3), 0.0),
        forces,
        delta_z_residual_m=res_z,
        force_setpoint_residual_n=res_f,
    )
    da, db = a.diagnostics, b.diagnostics
    # force residual is added before the Table 7.3 limits
    assert db.force_setpoints_n[0] == 45.0 and db.force_setpoints_n[1] == -5.0
    np.testing.assert_allclose(db.force_setpoints_n[2:], da.force_setpoints_n[2:])
    # the z residual is added to the references after the leg controllers
    np.testing.assert_allclose(
        db.foot_targets_m[:, 2], db.gait_foot_positions_m[:, 2] + db.delta_z_m + res_z
    )
    np.testing.assert_array_equal(db.delta_z_residual_m, res_z)


def test_setpoints_changeable_and_reset_restores():
    c = PostureController("standing", "compensated", DT)
    assert c.setpoints.height_m == 0.123
    c.set_setpoints(height_m=0.133)
    c.set_setpoints(roll_rad=0.03)
    assert (c.setpoints.height_m, c.setpoints.roll_rad, c.setpoints.pitch_rad) == (0.133, 0.03, 0.0)
    be = KinematicBackend(c.standing_goal_ticks())
    d = run_controller(c, be, 0.01)[-1]
    assert d.vmc_updated and d.setpoints.height_m == 0.133
    assert d.vmc_error[0] == pytest.approx(0.133 - d.posture.height_m)
    c.reset()
    assert c.setpoints.height_m == 0.123 and c.time_s == 0.0


def test_deterministic():
    def go():
        c = PostureController("walking", "compensated", DT)
        be = QuasiStaticBackend(c.standing_goal_ticks(), servo_tau=0.05)
        run_controller(c, be, 1.5, command=(0.082, 0, 0.2))
        return c.diagnostics.goal_ticks

    np.testing.assert_array_equal(go(), go())


def test_bad_inputs_raise_value_error():
    c = PostureController("walking", "compensated", DT)
    t = c.standing_goal_ticks()
    imu = ImuReading(LEVEL, np.zeros(3), 0.0)
    f = np.zeros((6, 3))
    cases = [
        ((t[:17], imu, f), "present_ticks must have shape"),
        ((np.where(np.arange(18) == 3, np.nan, t), imu, f), "present_ticks contains NaN"),
        ((np.where(np.arange(18) == 3, 2000, t), imu, f), "outside 0..1023"),
        ((t, ImuReading(np.array([np.nan, 0, 0, 0]), np.zeros(3), 0.0), f), "quaternion"),
        ((t, ImuReading(np.zeros(4), np.zeros(3), 0.0), f), "zero norm"),
        ((t, "imu", f), "ImuReading"),
        ((t, imu, np.zeros((6, 2))), "foot_forces_n must have shape"),
        ((t, imu, np.full((6, 3), np.inf)), "foot_forces_n contains NaN"),
    ]
    for args, msg in cases:
        with pytest.raises(ValueError, match=msg):
            c.step(*args)
    with pytest.raises(ValueError, match="command"):
        c.step(t, imu, f, command=[0.1, 0.0])
    with pytest.raises(ValueError, match="delta_z_residual_m"):
        c.step(t, imu, f, delta_z_residual_m=np.zeros(5))
    with pytest.raises(ValueError, match="force_setpoint_residual_n contains NaN"):
        c.step(t, imu, f, force_setpoint_residual_n=np.full(6, np.nan))
    with pytest.raises(ValueError, match="mode"):
        PostureController("walking", "on")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="control_period_s"):
        run_controller(c, KinematicBackend(t, dt=0.02), 1.0)


# ---------------------------------------------------------------------------- closed loop
def settle(c, be, seconds, command=None):
    log = run_controller(c, be, seconds, command)
    tail = np.array([[d.posture.height_m, d.posture.roll_rad, d.posture.pitch_rad] for d in log])
    return log, tail


def test_closed_loop_height_step():
    c = PostureController("standing", "compensated", DT)
    be = QuasiStaticBackend(c.standing_goal_ticks())
    settle(c, be, 1.0)
    c.set_setpoints(height_m=0.133)
    _, y = settle(c, be, 5.0)
    assert np.mean(y[-100:, 0]) == pytest.approx(0.133, abs=1.5e-3)  # body rose 1 cm
    assert be.pose[0] == pytest.approx(0.133, abs=2e-3)  # ground truth agrees
    assert np.abs(y[:, 1:]).max() < np.radians(0.6)


@pytest.mark.parametrize("axis", [1, 2])
@pytest.mark.parametrize("value", [0.05, -0.05])
def test_closed_loop_roll_and_pitch_steps(axis, value):
    c = PostureController("standing", "compensated", DT)
    be = QuasiStaticBackend(c.standing_goal_ticks())
    settle(c, be, 1.0)
    c.set_setpoints(**{("roll_rad" if axis == 1 else "pitch_rad"): value})
    _, y = settle(c, be, 4.0)
    assert np.mean(y[-100:, axis]) == pytest.approx(value, abs=0.004)
    assert be.pose[axis] == pytest.approx(value, abs=0.006)
    assert np.abs(y[-100:, 3 - axis]).max() < 0.004  # the other angle stays level


def test_closed_loop_foot_on_block_is_levelled():
    terrain = [0.0, 0.0, 0.0, 0.0, 0.0, 0.03]  # LF on a 3 cm block
    out = {}
    for mode in ("uncompensated", "compensated"):
        c = PostureController("standing", mode, DT)
        be = QuasiStaticBackend(c.standing_goal_ticks(), terrain=terrain)
        log, y = settle(c, be, 6.0)
        out[mode] = (np.abs(y[-100:, 1:]).max(), log[-1].posture.contact.all())
    assert out["uncompensated"][0] > np.radians(1.0)
    assert out["compensated"][0] < np.radians(0.3)
    assert out["compensated"][1]  # all six feet in contact


def test_closed_loop_heavier_robot_sags_by_force_error_over_k_z():
    # f_s = 20.9 N but the robot weighs 26 N: steady state e_z = (W - f_s) / K_z (eq 6.14)
    c = PostureController("standing", "compensated", DT)
    be = QuasiStaticBackend(c.standing_goal_ticks(), weight=26.0)
    _, y = settle(c, be, 6.0)
    assert np.mean(y[-100:, 0]) == pytest.approx(0.123 - 5.1 / 1500, abs=1.2e-3)


def test_closed_loop_walking_full_speed_and_stop():
    c = PostureController("walking", "compensated", DT)
    be = QuasiStaticBackend(c.standing_goal_ticks(), servo_tau=0.05)
    settle(c, be, 1.0)
    log, y = settle(c, be, 5.0, command=(0.082, 0.0, 0.0))
    cases = {d.distribution_case for d in log if d.vmc_updated}
    assert cases <= {"tripod", "all_six", "reuse_previous"} and "tripod" in cases
    assert all(d.ik_reachable.all() and d.ticks_in_range.all() for d in log)
    assert np.abs(y[:, 1:]).max() < np.radians(5.0)
    assert np.all(np.abs(y[:, 0] - 0.153) < 0.03)
    log, y = settle(c, be, 4.0)
    assert not log[-1].gait_active and not log[-1].gait_swing.any()
    assert np.abs(y[-50:, 1:]).max() < np.radians(0.5)
    assert np.mean(y[-50:, 0]) == pytest.approx(0.153, abs=2e-3)


def test_uncompensated_walking_keeps_delta_z_zero():
    p = replace_nested(walking_params(), leg__k_c=0.3)
    c = PostureController(p, "uncompensated", DT)
    be = QuasiStaticBackend(c.standing_goal_ticks(), servo_tau=0.05)
    log = run_controller(c, be, 2.0, command=(0.082, 0, 0))
    assert all(np.all(d.delta_z_m == 0) for d in log)
    np.testing.assert_allclose(
        log[-1].foot_targets_m, log[-1].gait_foot_positions_m, atol=0, rtol=0
    )


def test_servo_driver_interpolation_limits_goal_slew():
    c = PostureController("standing", "uncompensated", DT)
    target = c.standing_goal_ticks()
    start = target.copy()
    start[[1, 7, 16]] += [40, -25, 12]
    be = KinematicBackend(start)
    run_controller(c, be, 0.2)
    goals = np.array(be.written)
    steps = np.abs(np.diff(np.vstack([start, goals]), axis=0))
    assert steps.max() <= 6  # 550 ticks/s * 0.01 s = 5.5 ticks per step
    assert steps[:4, 1].min() >= 5  # and it moves at that rate until it arrives
    np.testing.assert_array_equal(goals[-1], target)
    np.testing.assert_array_equal(c.diagnostics.ik_goal_ticks, target)
    # None sends the IK goal at once
    p = replace_nested(c.params, servo__interpolation_ticks_per_s=None)
    c2 = PostureController(p, "uncompensated", DT)
    be2 = KinematicBackend(start)
    run_controller(c2, be2, 0.01)
    np.testing.assert_array_equal(be2.written[0], target)
