"""The PyBullet backend behind the servo interface: standing, sensors, determinism, errors."""

import dataclasses

import numpy as np
import pytest

from hexapod_gym.backends.base import GroundTruth, ServoBackend
from hexapod_gym.backends.config import GRAVITY_M_S2, SimConfig
from hexapod_gym.backends.sensors import FootForceDAQ, FootForceParams
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.robot import geometry
from hexapod_gym.robot import kinematics as k
from hexapod_gym.robot import servo_map as s
from hexapod_gym.robot.ax12 import AX12AParams
from hexapod_gym.robot.rotations import roll_pitch_from_quaternion
from hexapod_gym.robot.urdf import TOTAL_MASS_KG
from hexapod_gym.tools.scripted import shuffle_goal_ticks


@pytest.fixture(scope="module")
def standing():
    """A robot standing for 1 s on its initial goal (noise on, seed 0)."""
    b = SimBackend(SimConfig(), seed=0)
    for _ in range(100):
        b.write_goal_ticks(b.initial_goal_ticks)
        b.step()
    yield b
    b.close()


def test_is_a_servo_backend(standing):
    assert isinstance(standing, ServoBackend)
    assert standing.time_s == pytest.approx(1.0)


def test_ground_truth_body_state_agrees_with_the_base_pose(standing):
    """true_body_state (scalar arithmetic, the reward's source) = true_base_pose (numpy)."""
    assert isinstance(standing, GroundTruth)
    pos, roll, pitch, yaw = standing.true_body_state()
    pos_ref, quat = standing.true_base_pose()
    np.testing.assert_allclose(pos, pos_ref, atol=1e-12)
    assert (roll, pitch) == pytest.approx(roll_pitch_from_quaternion(quat), abs=1e-12)
    w, x, y, z = quat
    assert yaw == pytest.approx(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)), abs=1e-12)
    assert all(type(v) is float for v in (roll, pitch, yaw))


def test_leg_contact_loads_standing_are_all_on_the_feet(standing):
    feet, legs, body = standing.leg_contact_loads_n()
    assert feet == pytest.approx(TOTAL_MASS_KG * GRAVITY_M_S2, rel=0.05)
    assert legs == 0.0 and body == 0.0
    assert standing.body_contacts() == 0
    assert feet == pytest.approx(standing.true_foot_forces_world_n()[:, 2].sum(), rel=0.02)


def test_camera_renders_the_robot(standing):
    pos, _ = standing.true_base_pose()
    img = standing.camera_rgb(pos.tolist(), 0.6, 35.0, -25.0, 64, 48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    away = standing.camera_rgb([pos[0], pos[1], pos[2] + 3.0], 0.6, 35.0, 90.0, 64, 48)
    assert img.std() > 5.0 and not np.array_equal(img, away)
    standing.follow_camera(pos.tolist(), 0.6, 35.0, -25.0)  # DIRECT: accepted, no window


def test_standing_foot_forces_sum_to_weight(standing):
    f = standing.read_foot_forces_n()
    assert f.shape == (6, 3)
    weight = TOTAL_MASS_KG * GRAVITY_M_S2
    assert f[:, 2].sum() == pytest.approx(weight, rel=0.05)
    assert np.all(f[:, 2] > 0.5)  # every foot in contact (the controller's threshold)
    # The load is shared: no foot carries twice its share.
    assert f[:, 2].max() < 2 * weight / 6


def test_standing_height_matches_kinematics(standing):
    pos, quat = standing.true_base_pose()
    q = s.ticks_to_radians(standing.read_present_ticks()).reshape(6, 3)
    fk_height = -k.forward_kinematics(q)[:, 2].mean()  # eq 5.19 from measured positions
    assert pos[2] == pytest.approx(fk_height, abs=0.003)
    # The compliant servos sag a few ticks under the weight, but less than the slope.
    sag = np.abs(standing.read_present_ticks() - standing.initial_goal_ticks)
    assert sag.max() <= 8
    assert pos[2] == pytest.approx(0.123, abs=0.005)
    assert abs(quat[1]) < 2e-3 and abs(quat[2]) < 2e-3  # level


def test_sensor_axes_are_vertical_at_the_standing_pose(standing):
    """The sensor frames are mounted so that their z axes stand vertical at the Appendix C pose
    (robot.urdf.sensor_tilt_rad); they are unit vectors in the world frame."""
    axes = standing.true_sensor_axes_world()
    assert axes.shape == (6, 3)
    np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0, atol=1e-9)
    tilt_deg = np.degrees(np.arccos(axes[:, 2]))
    assert tilt_deg.max() < 3.0  # only the few ticks of sag tilt them
    # and the reading the controller gets is the world force projected on that axis
    f_world = standing.true_foot_forces_world_n()
    assert np.einsum("ij,ij->i", f_world, axes).sum() == pytest.approx(f_world[:, 2].sum(), rel=0.01)


def test_load_dependent_gear_friction_slows_a_driven_joint():
    """AX12AParams.load_friction_ratio: friction proportional to the motor torque eats most of
    a large ratio's drive, so a lifted leg's femur moves less in the same time."""
    moved = []
    for ratio in (0.0, 0.9):
        cfg = dataclasses.replace(SimConfig(), actuator=AX12AParams(load_friction_ratio=ratio))
        b = SimBackend(cfg, seed=0)
        goal = b.initial_goal_ticks.copy()
        goal[4] += 40  # RM femur, +40 ticks: lifts the middle-right foot off the ground
        q0 = b.true_joint_angles_rad()[4]
        for _ in range(3):
            b.write_goal_ticks(goal)
            b.step()
        moved.append(abs(b.true_joint_angles_rad()[4] - q0))
        b.close()
    assert moved[0] > 0.05  # rad in 30 ms without the load-dependent friction
    assert moved[1] < 0.5 * moved[0]


def test_reading_types_and_shapes(standing):
    t = standing.read_present_ticks()
    assert t.shape == (18,) and t.dtype == np.int64 and t.min() >= 0 and t.max() <= 1023
    imu = standing.read_imu()
    assert imu.quaternion_wxyz.shape == (4,)
    assert np.linalg.norm(imu.quaternion_wxyz) == pytest.approx(1.0)
    assert imu.angular_rate_rad_s.shape == (3,)
    assert imu.stamp_s <= standing.time_s


def run_shuffle(seed, seconds=0.6, config=None):
    b = SimBackend(config or SimConfig(), seed=seed)
    log = []
    for _ in range(int(seconds / b.control_period_s)):
        b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
        b.step()
        imu = b.read_imu()
        log.append(np.concatenate([b.read_present_ticks(), imu.quaternion_wxyz,
                                   imu.angular_rate_rad_s, b.read_foot_forces_n().ravel()]))
    b.close()
    return np.array(log)


def test_same_seed_same_trajectory():
    a, b = run_shuffle(3), run_shuffle(3)
    np.testing.assert_array_equal(a, b)
    c = run_shuffle(4)
    assert not np.array_equal(a, c)  # sensor noise depends on the seed


def test_reset_with_seed_repeats_the_run():
    b = SimBackend(SimConfig(), seed=7)
    runs = []
    for _ in range(2):
        b.reset(seed=7)
        log = []
        for _ in range(30):
            b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
            b.step()
            log.append(b.read_foot_forces_n().copy())
        runs.append(np.array(log))
    b.close()
    np.testing.assert_array_equal(runs[0], runs[1])


def test_lifted_tripod_unloads_its_feet():
    b = SimBackend(SimConfig().noiseless(), seed=0)
    feet = geometry.initial_foot_positions_body()
    feet[list(geometry.TRIPOD_A), 2] += 0.03
    goal = k.goal_ticks_for_feet(feet)
    for _ in range(60):
        b.write_goal_ticks(goal)
        b.step()
    f = b.read_foot_forces_n()[:, 2]
    assert np.all(np.abs(f[list(geometry.TRIPOD_A)]) < 0.2)
    assert f[list(geometry.TRIPOD_B)].sum() == pytest.approx(TOTAL_MASS_KG * GRAVITY_M_S2, rel=0.05)
    # A lifted leg's servos hold their goal within a few ticks (compliance margin + slope).
    lifted = np.concatenate([np.arange(3 * leg, 3 * leg + 3) for leg in geometry.TRIPOD_A])
    assert np.abs(b.read_present_ticks()[lifted] - goal[lifted]).max() <= 3
    b.close()


def test_servo_speed_is_bounded_by_the_torque_speed_line():
    b = SimBackend(SimConfig().noiseless(), seed=0)
    feet = geometry.initial_foot_positions_body()
    feet[list(geometry.TRIPOD_A), 2] += 0.03
    goal = k.goal_ticks_for_feet(feet)
    for _ in range(50):
        b.write_goal_ticks(goal)
        b.step()
    coxa = 3 * geometry.TRIPOD_A[0]
    goal2 = goal.copy()
    goal2[coxa] += 200  # a 59 deg step of a lifted coxa
    speeds = []
    for _ in range(40):
        b.write_goal_ticks(goal2)
        b.step()
        speeds.append(abs(b._qd[coxa]))
    w0 = AX12AParams().no_load_speed_rad_s
    assert max(speeds) <= w0 * 1.01
    assert max(speeds) > 0.5 * w0  # it does move at a good fraction of it
    b.close()


def test_present_positions_are_sampled_at_100_hz():
    cfg = SimConfig(control_period_s=0.002, physics_hz=500.0).noiseless()
    b = SimBackend(cfg, seed=0)
    goal = b.initial_goal_ticks.copy()
    goal[0] += 150
    readings = []
    for _ in range(50):
        b.write_goal_ticks(goal)
        b.step()
        readings.append(b.read_present_ticks()[0])
    changes = np.flatnonzero(np.diff(readings))
    # readings[j] is read after step j + 1; a change from readings[j] to readings[j + 1] means a
    # sample at step j + 2 (time 2 ms * (j + 2)), which must fall on the 10 ms grid.
    assert len(changes) >= 3
    assert np.all((changes + 2) % 5 == 0)
    b.close()


def test_command_latency_delays_goals():
    base = SimConfig().noiseless()
    moved = {}
    for latency in (0, 2):
        b = SimBackend(dataclasses.replace(base, command_latency_steps=latency), seed=0)
        goal = b.initial_goal_ticks.copy()
        goal[0] += 100
        history = []
        for _ in range(6):
            b.write_goal_ticks(goal)
            b.step()
            history.append(abs(b._qd[0]))
        moved[latency] = int(np.argmax(np.array(history) > 1e-3))
        b.close()
    assert moved[2] == moved[0] + 2


def test_noiseless_imu_reads_true_orientation():
    b = SimBackend(SimConfig().noiseless(), seed=0)
    for _ in range(10):
        b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
        b.step()
    _, quat = b.true_base_pose()
    imu = b.read_imu()
    np.testing.assert_allclose(np.abs(imu.quaternion_wxyz @ quat), 1.0, atol=1e-9)
    b.close()


def test_daq_filter_step_response_is_15_hz_first_order():
    dt = 0.001
    daq = FootForceDAQ(FootForceParams(noise_std_n=0.0), dt)
    daq.reset(np.random.default_rng(0))
    out = []
    for _ in range(200):
        daq.sample(np.ones((6, 3)))
        out.append(daq.read()[0, 2])
    t = dt * np.arange(1, 201)
    np.testing.assert_allclose(out, 1 - np.exp(-2 * np.pi * 15.0 * t), atol=1e-9)


def test_daq_saturates_at_range():
    daq = FootForceDAQ(FootForceParams(noise_std_n=0.0, cutoff_hz=1e6), 0.001)
    daq.reset(np.random.default_rng(0))
    daq.sample(np.full((6, 3), 100.0))
    assert daq.read().max() == pytest.approx(40.0)


@pytest.mark.parametrize(
    "goal, message",
    [
        (np.full(17, 512), "shape"),
        (np.array([512.0] * 17 + [np.nan]), "NaN"),
        (np.array([512] * 17 + [1024]), "outside 0..1023"),
    ],
)
def test_bad_goal_ticks_raise(standing, goal, message):
    with pytest.raises(ValueError, match=message):
        standing.write_goal_ticks(goal)


def test_bad_config_raises():
    with pytest.raises(ValueError, match="whole number of physics steps"):
        SimConfig(physics_hz=500.0, control_period_s=0.003)


def test_close_twice_is_safe_and_step_after_close_raises():
    b = SimBackend(SimConfig(settle_s=0.0), seed=0)
    b.close()
    b.close()
    with pytest.raises(RuntimeError, match="closed"):
        b.step()


def test_backends_are_independent():
    a = SimBackend(SimConfig().noiseless(), seed=0)
    b = SimBackend(SimConfig().noiseless(), seed=0)
    assert a.client_id != b.client_id
    goal = a.initial_goal_ticks.copy()
    goal[0] += 100
    for _ in range(20):
        a.write_goal_ticks(goal)
        a.step()
        b.write_goal_ticks(b.initial_goal_ticks)
        b.step()
    assert a.read_present_ticks()[0] != b.read_present_ticks()[0]
    a.close()
    b.close()


def _terrain_case(name: str):
    from hexapod_gym.terrain.balance_board import BalanceBoard
    from hexapod_gym.terrain.blocks import BlockField
    from hexapod_gym.terrain.rocks import RockTerrain

    cfg = SimConfig().noiseless()
    if name == "flat":
        return None, cfg
    if name == "rocks":
        return RockTerrain.random(0), cfg
    if name == "board":
        return BalanceBoard(), cfg
    field = BlockField.table_e1()
    lo, hi = field.x_range_m
    return field, dataclasses.replace(cfg, initial_xy_m=((lo + hi) / 2, field.center_xy_m[1]),
                                      initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M)


@pytest.mark.parametrize("terrain", ["flat", "rocks", "board", "blocks"])
def test_foot_contact_force_equals_the_foot_joint_reaction(terrain):
    """The summed contact force on each foot equals what the foot link passes to the tibia (the
    fixed foot joint's reaction force, PyBullet's own F/T sensor) less the foot's weight, in all
    three axes, on every terrain: PyBullet's friction directions flip with its internal pair
    order (flat ground one way, the other terrains the other), which the backend must undo."""
    import pybullet as pb

    from hexapod_gym.identification.protocol import IdentificationProtocol

    terr, cfg = _terrain_case(terrain)
    b = SimBackend(cfg, terrain=terr, seed=0) if terr is not None else SimBackend(cfg, seed=0)
    try:
        rid, c = b.robot_id, b.client_id
        for f in b._foot_ids:
            pb.enableJointForceTorqueSensor(rid, f, 1, physicsClientId=c)
        goal = IdentificationProtocol().goal_ticks(0.001) if terrain != "blocks" else b.initial_goal_ticks
        for _ in range(100):
            b.write_goal_ticks(goal)
            b.step()
        contact = b.true_foot_forces_world_n()
        assert np.abs(contact[:, :2]).max() > 0.3  # real horizontal forces to check
        for leg, fid in enumerate(b._foot_ids):
            reaction = np.array(pb.getJointState(rid, fid, physicsClientId=c)[2][:3])
            st = pb.getLinkState(rid, fid, physicsClientId=c)
            rot = np.array(pb.getMatrixFromQuaternion(st[5])).reshape(3, 3)
            mass = pb.getDynamicsInfo(rid, fid, physicsClientId=c)[0]
            expected = -(rot @ reaction) + np.array([0.0, 0.0, mass * 9.81])
            np.testing.assert_allclose(contact[leg], expected, atol=0.02)
    finally:
        b.close()


def test_bullet_matrix_from_quaternion_is_pybullets_to_the_bit():
    """The foot sensor rotation written out in Python equals getMatrixFromQuaternion exactly."""
    import pybullet as pb

    from hexapod_gym.backends.sim import bullet_matrix_from_quaternion

    rng = np.random.default_rng(1)
    for q in rng.normal(size=(2000, 4)):
        q = tuple((q / np.linalg.norm(q) * rng.uniform(0.9, 1.1)).tolist())  # not quite unit too
        assert bullet_matrix_from_quaternion(q) == tuple(pb.getMatrixFromQuaternion(q))


def test_daq_noise_drawn_per_period_equals_per_sample_draws():
    """FootForceDAQ.draw_noise(n) then n samples gives the filter state of n per-sample draws."""
    params = FootForceParams(noise_std_n=0.5)
    a, b = FootForceDAQ(params, 0.002), FootForceDAQ(params, 0.002)
    a.reset(np.random.default_rng(3))
    b.reset(np.random.default_rng(3))
    raw = np.random.default_rng(4).normal(0.0, 5.0, (12, 6, 3))
    b.draw_noise(5)
    for x in raw[:5]:
        a.sample(x)
        b.sample(x.tolist())
    for x in raw[5:]:  # after the batch: back to per-sample draws
        a.sample(x)
        b.sample(x)
    assert np.array_equal(a.filtered_n, b.filtered_n)


def test_explicit_gear_friction_option_stands_and_differs_from_the_constraint():
    """SimConfig.gear_friction='explicit' switches the friction motors off for a torque term:
    the robot still stands on its initial goal (height within 2 mm of the default model's),
    and the trajectory is not the default one."""
    with pytest.raises(ValueError):
        SimConfig(gear_friction="viscous")
    heights = {}
    for mode in ("constraint", "explicit"):
        with SimBackend(SimConfig(gear_friction=mode).noiseless(), seed=0) as b:
            for _ in range(50):
                b.write_goal_ticks(b.initial_goal_ticks)
                b.step()
            heights[mode] = b.true_base_pose()[0][2]
            q = b.true_joint_angles_rad()
            heights[mode + "_q"] = q
    assert abs(heights["explicit"] - heights["constraint"]) < 2e-3
    assert not np.array_equal(heights["explicit_q"], heights["constraint_q"])


def test_body_contacts_from_the_physics_steps_contact_pass_equal_the_direct_query():
    """body_contacts() reuses the count of the physics step's contact pass: it equals PyBullet's
    own base-link query, with the body resting on the ground (servos limp) and not."""
    import pybullet as pb

    limp = SimConfig(actuator=AX12AParams(torque_limit=0.0, coulomb_friction_nm=0.0),
                     settle_s=0.1).noiseless()
    counts = []
    for cfg in (limp, SimConfig(settle_s=0.1).noiseless()):
        with SimBackend(cfg, seed=0) as b:
            for _ in range(150):
                b.write_goal_ticks(b.initial_goal_ticks)
                b.step()
                direct = len(pb.getContactPoints(bodyA=b.robot_id, linkIndexA=-1,
                                                 physicsClientId=b.client_id))
                assert b.body_contacts() == direct
                counts.append(direct)
    assert max(counts) > 0 and min(counts) == 0


def test_pybullet_friction_is_the_isotropic_cone_that_mujoco_elliptic_cones_model():
    """A box (a multibody, as the robot) pushed with 0.6 x its weight on mu = 0.5 slides when
    pushed along a friction axis and when pushed at 45 deg: Bullet's implicit cone friction
    (PyBullet's default) clamps the two friction directions' sum to the cone. With
    enableConeFriction=0 the two directions are independent (a box of side 2 mu) and the 45 deg
    push, 0.42 per axis, holds: the model MuJoCo's pyramidal cones would stand for."""
    import pybullet as pb

    def slide_m(angle_deg: float, cone: int | None) -> float:
        c = pb.connect(pb.DIRECT)
        try:
            if cone is not None:
                pb.setPhysicsEngineParameter(enableConeFriction=cone, physicsClientId=c)
            pb.setGravity(0, 0, -10, physicsClientId=c)
            plane = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE,
                                                                  physicsClientId=c),
                                       physicsClientId=c)
            pb.changeDynamics(plane, -1, lateralFriction=0.5, physicsClientId=c)
            shape = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.05] * 3,
                                            physicsClientId=c)
            box = pb.createMultiBody(1.0, shape, basePosition=[0, 0, 0.05], physicsClientId=c)
            pb.changeDynamics(box, -1, lateralFriction=1.0, physicsClientId=c)
            for _ in range(50):
                pb.stepSimulation(physicsClientId=c)
            start = np.array(pb.getBasePositionAndOrientation(box, physicsClientId=c)[0])
            a = np.radians(angle_deg)
            force = [6.0 * np.cos(a), 6.0 * np.sin(a), 0.0]
            for _ in range(100):
                pos = pb.getBasePositionAndOrientation(box, physicsClientId=c)[0]
                pb.applyExternalForce(box, -1, force, pos, pb.WORLD_FRAME, physicsClientId=c)
                pb.stepSimulation(physicsClientId=c)
            end = np.array(pb.getBasePositionAndOrientation(box, physicsClientId=c)[0])
            return float(np.linalg.norm((end - start)[:2]))
        finally:
            pb.disconnect(c)

    assert slide_m(0.0, None) > 0.05 and slide_m(45.0, None) > 0.05  # the cone: both slide
    assert slide_m(0.0, 0) > 0.05 and slide_m(45.0, 0) < 1e-3  # the box: the diagonal holds
