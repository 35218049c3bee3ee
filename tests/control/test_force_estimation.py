"""Foot forces from joint torques (tau = -J^T f - Q_g): the mapping, singular legs, and the
estimate against the simulator's true contact forces on a standing robot."""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control import force_estimation as fe
from hexapod_gym.robot import ax12, geometry, kinematics
from hexapod_gym.robot.rotations import matrices_from_xyzw


def _stance() -> np.ndarray:
    return kinematics.inverse_kinematics(geometry.initial_foot_positions_body()).joint_angles_rad


def test_static_balance_inverts_exactly():
    rng = np.random.default_rng(0)
    q = _stance() + rng.uniform(-0.3, 0.3, (6, 3))
    f = rng.uniform(-2, 2, (6, 3)) + [0.0, 0.0, 4.0]
    g = fe.gravity_body(np.array([0.99, 0.1, -0.05, 0.0]) / np.linalg.norm([0.99, 0.1, -0.05, 0.0]))
    J = kinematics.leg_jacobians(q)
    tau = -np.einsum("lij,li->lj", J, f) - fe.gravity_joint_torques(q, g)
    est = fe.foot_forces_from_joint_torques(q, tau, g)
    np.testing.assert_allclose(est.foot_forces_body_n, f, atol=1e-10)
    assert not est.singular.any()
    # the sensor-frame value is the body value rotated: same length, z along the sensor axis
    np.testing.assert_allclose(np.linalg.norm(est.foot_forces_sensor_n, axis=1),
                               np.linalg.norm(f, axis=1), atol=1e-10)
    axis = fe.sensor_rotations(q)[:, :, 2]
    np.testing.assert_allclose(est.foot_forces_sensor_n[:, 2], np.einsum("li,li->l", axis, f))


def test_gravity_torques_are_the_legs_weight():
    q = _stance()
    # virtual work: Q_g . dq = m g . d(com); a pure vertical lift of the whole body frame does
    # nothing, but the coxa torque about a vertical axis is zero when level
    Q = fe.gravity_joint_torques(q)
    np.testing.assert_allclose(Q[:, 0], 0.0, atol=1e-12)
    # weight pulls the femur down: a positive femur angle lowers the knee (z = -L_f sin q_f)
    assert np.all(Q[:, 1] > 0)
    assert np.allclose(fe.gravity_joint_torques(q, np.zeros(3)), 0.0)


def test_singular_leg_is_flagged_not_inf():
    q = _stance()
    q[4, 2] = -np.pi / 2  # straight knee
    est = fe.foot_forces_from_joint_torques(q, np.full((6, 3), 0.1))
    assert est.singular.tolist() == [False, False, False, False, True, False]
    assert np.all(np.isfinite(est.foot_forces_sensor_n)) and np.all(est.foot_forces_body_n[4] == 0)


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="load_fraction"):
        fe.joint_torques_from_load(np.zeros(17))
    with pytest.raises(ValueError, match="goal_ticks"):
        fe.joint_torques_from_position(np.full(18, np.nan), np.zeros(18))
    with pytest.raises(ValueError, match="joint_torques_nm"):
        fe.foot_forces_from_joint_torques(_stance(), np.full((6, 3), np.inf))


@pytest.fixture(scope="module")
def standing():
    b = SimBackend(SimConfig().noiseless(), seed=0)
    for _ in range(30):
        b.step()
    yield b
    b.close()


def test_estimate_from_sim_torques_matches_true_contact_forces(standing):
    """Tolerance: the joint torques are the motor's; the gear's Coulomb friction (0.03 N m,
    AX12AParams) that also holds the standing joints is not in them, ~0.3 N at the foot, so
    0.5 N per foot on z and 0.4 N on x, y, and the total weight within 10 %."""
    b = standing
    q = b.true_joint_angles_rad()
    _, quat = b.true_base_pose()
    est = fe.foot_forces_from_joint_torques(q, b.true_motor_torques_nm(), fe.gravity_body(quat))
    rot = matrices_from_xyzw(np.array([[quat[1], quat[2], quat[3], quat[0]]]))[0]
    true_body = b.true_foot_forces_world_n() @ rot
    np.testing.assert_allclose(est.foot_forces_body_n[:, 2], true_body[:, 2], atol=0.5)
    np.testing.assert_allclose(est.foot_forces_body_n[:, :2], true_body[:, :2], atol=0.4)
    total = est.foot_forces_body_n[:, 2].sum()
    assert total == pytest.approx(true_body[:, 2].sum(), rel=0.1)
    # the load register path: quantised drive x stall torque, same answer to the quantum
    from_load = fe.estimate_from_load(b.read_present_ticks(), b.read_present_load(),
                                      b.read_imu().quaternion_wxyz, b.config.actuator)
    np.testing.assert_allclose(from_load.foot_forces_sensor_n[:, 2],
                               b.read_foot_forces_n()[:, 2], atol=0.5)
    # without gravity compensation the legs' weight (~0.75 N a foot here) is missing: worse
    raw = fe.foot_forces_from_joint_torques(q, b.true_motor_torques_nm(), compensate_gravity=False)
    assert np.abs(raw.foot_forces_body_n[:, 2] - true_body[:, 2]).mean() > 0.8


def test_sim_present_load_is_the_drive_and_pure(standing):
    b = standing
    load = b.read_present_load()
    assert load.shape == (18,) and np.all(np.abs(load) <= 1)
    np.testing.assert_allclose(load * 1023, np.rint(load * 1023), atol=1e-9)
    # the femur servos hold the body up: non-zero drive, mirror-signed on the two sides
    femur = load[1::3]
    assert np.all(femur != 0)
    assert np.all(np.sign(femur[:3]) == -np.sign(femur[3:]))
    np.testing.assert_array_equal(b.read_present_load(), load)  # reading changes nothing
    tau = fe.joint_torques_from_load(load, b.config.actuator)
    # the drive's torque is the motor torque up to the quantum and the (zero) speed term
    np.testing.assert_allclose(tau, b.true_motor_torques_nm(), atol=0.01)


def test_back_emf_turns_the_drive_into_the_motor_torque():
    p = ax12.AX12AParams()
    full = np.ones(18)
    still = fe.joint_torques_from_load(full, p)
    np.testing.assert_allclose(np.abs(still), p.stall_torque_nm)
    # full drive at the no-load speed: no torque left (the torque-speed line)
    w0 = np.full(18, p.no_load_speed_rad_s * ax12.TICKS_PER_RAD)
    np.testing.assert_allclose(fe.joint_torques_from_load(full, p, w0), 0.0, atol=1e-12)
    # the same as the simulator's motor law on the same drive and speed
    e = np.linspace(-40, 40, 18)
    w = np.linspace(-300, 300, 18)  # [ticks/s]
    tau_model = ax12.servo_torque_nm(e, np.zeros(18), w / ax12.TICKS_PER_RAD, p)
    np.testing.assert_allclose(
        fe.joint_torques_from_position(e, np.zeros(18), p, w),
        geometry.servo_side_sign() * tau_model, atol=1e-12)
    with pytest.raises(ValueError, match="speed_ticks_per_s"):
        fe.joint_torques_from_load(full, p, np.zeros(3))
