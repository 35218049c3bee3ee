"""Terrains: the Table E.1 block field, random fields, rocks and the balance board."""

import numpy as np
import pybullet as p
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.backends.sim_terrain import build_terrain
from hexapod_gym.terrain import balance_board as bb
from hexapod_gym.terrain.base import Box, BoxCompound, FlatTerrain, Plane
from hexapod_gym.terrain.blocks import BLOCK_SIZE_M, TABLE_E1_CM, BlockField, random_heights_cm
from hexapod_gym.terrain.rocks import RockTerrain, random_support_heights
from hexapod_gym.tools.converge import roll_pitch_deg


def ray_height(client, x, y):
    return p.rayTest([x, y, 1.0], [x, y, -1.0], physicsClientId=client)[0][3][2]


def test_table_e1_field_geometry_matches_appendix_e():
    field = BlockField.table_e1()
    c = p.connect(p.DIRECT)
    try:
        build_terrain(field, c)
        for i in range(10):
            for j in range(10):
                x = -0.375 + (i + 0.5) * BLOCK_SIZE_M
                y = 0.375 - (j + 0.5) * BLOCK_SIZE_M
                expected = TABLE_E1_CM[i, j] / 100 - 0.016  # block top = height - 1.6 cm
                assert field.height_at(x, y) == pytest.approx(expected)
                assert ray_height(c, x, y) == pytest.approx(expected, abs=1e-6), (i, j)
        for x, y in [(-0.8, 0.0), (0.8, 0.4), (0.0, 0.5)]:  # the flat platform around the field
            assert ray_height(c, x, y) == pytest.approx(0.0, abs=1e-6)
            assert field.height_at(x, y) == 0.0
    finally:
        p.disconnect(c)
    assert field.x_range_m == pytest.approx((-0.375, 0.375))


def test_random_fields_follow_appendix_e_method():
    a, b = random_heights_cm(1), random_heights_cm(1)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, random_heights_cm(2))
    many = np.stack([random_heights_cm(s) for s in range(60)])
    assert set(np.unique(many)) <= set(range(9))
    assert many.mean() == pytest.approx(4.0, abs=0.15)
    assert many.std() == pytest.approx(1.8, abs=0.15)


def test_block_field_rejects_bad_heights():
    with pytest.raises(ValueError, match="non-negative"):
        BlockField(np.full((10, 10), -1.0))
    with pytest.raises(ValueError, match="does not fit"):
        BlockField(np.ones((40, 10)))


def test_rocks_span_and_uncompensated_tilt():
    h = random_support_heights(0)
    assert h.min() == 0.0 and h.max() == pytest.approx(0.07)
    terrain = RockTerrain(h)
    robot = SimBackend(SimConfig().noiseless(), terrain=terrain, seed=0)
    for _ in range(100):
        robot.write_goal_ticks(robot.initial_goal_ticks)
        robot.step()
    fz = robot.read_foot_forces_n()[:, 2]
    roll, pitch = roll_pitch_deg(robot.true_base_pose()[1])
    robot.close()
    # Without posture control the rigid stance rests on some supports and tilts by degrees.
    assert (fz > 0.5).sum() >= 3
    assert np.hypot(roll, pitch) > 3.0
    assert fz.sum() == pytest.approx(2.13 * 9.81, rel=0.1)
    with pytest.raises(ValueError, match="6 non-negative"):
        RockTerrain(np.zeros(5))


def test_balance_board_profile_limits():
    t = np.arange(0.0, bb.profile_duration_s(), 0.01)
    tilt = np.array([bb.dissertation_tilt_profile(x) for x in t])
    assert np.abs(tilt[:, 0]).max() == pytest.approx(bb.MAX_ROLL_RAD, rel=0.01)
    assert np.abs(tilt[:, 1]).max() == pytest.approx(bb.MAX_PITCH_RAD, rel=0.01)
    rate = np.abs(np.diff(tilt, axis=0)) / 0.01
    assert rate.max() <= bb.MAX_RATE_RAD_S * 1.35  # the circles' ramps add a little
    np.testing.assert_allclose(tilt[[0, -1]], 0.0, atol=1e-9)  # starts and ends level


def test_balance_board_follows_its_profile_under_the_robot():
    board = bb.BalanceBoard()
    robot = SimBackend(SimConfig().noiseless(), terrain=board, seed=0)
    worst = 0.0
    for _ in range(300):
        robot.write_goal_ticks(robot.initial_goal_ticks)
        robot.step()
        worst = max(worst, np.abs(np.subtract(board.tilt_rad(),
                                              bb.dissertation_tilt_profile(robot.time_s))).max())
    roll, _ = roll_pitch_deg(robot.true_base_pose()[1])
    robot.close()
    assert worst < np.deg2rad(0.5)
    # At t = 3 s the board is at +10.5 deg roll; the uncompensated robot tilts with it.
    assert roll == pytest.approx(np.degrees(bb.dissertation_tilt_profile(3.0)[0]), abs=1.5)


def test_terrains_are_descriptions_the_builder_turns_into_bodies():
    """Descriptions list the bodies in creation order; the PyBullet builder splits compounds
    past its 16-child limit, keeps the order and puts the terrain's friction on every body."""
    flat = np.full((10, 10), 4.0)  # one height level: 100 blocks in one compound
    field = BlockField(flat, friction=0.6)
    bodies = field.bodies()
    assert [type(b) for b in bodies] == [BoxCompound, Plane, BoxCompound]
    assert len(bodies[0].boxes) == 5 and len(bodies[2].boxes) == 100
    assert bodies[1].z_m == pytest.approx(-0.022)
    c = p.connect(p.DIRECT)
    try:
        built = build_terrain(field, c)
        assert len(built.body_ids) == 2 + 7  # frame, floor, ceil(100 / 16) block bodies
        assert all(p.getDynamicsInfo(b, -1, physicsClientId=c)[1] == pytest.approx(0.6)
                   for b in built.body_ids)
        for i, j in [(0, 0), (9, 9), (3, 7)]:  # every block survived the split
            x, y = -0.375 + (i + 0.5) * BLOCK_SIZE_M, 0.375 - (j + 0.5) * BLOCK_SIZE_M
            assert ray_height(c, x, y) == pytest.approx(0.04 - 0.016, abs=1e-6)
        built.update(1.0)  # static: nothing to drive
        with pytest.raises(RuntimeError, match="no driven joints"):
            built.joint_angles_rad()
    finally:
        p.disconnect(c)


def test_rock_supports_are_yawed_boxes_on_a_floor():
    terrain = RockTerrain(np.array([0.0, 0.01, 0.02, 0.03, 0.04, 0.05]), robot_yaw_rad=0.4)
    bodies = terrain.bodies()
    assert isinstance(bodies[0], Plane) and len(bodies) == 6  # the 0 m support is the floor
    assert all(isinstance(b, Box) and b.yaw_rad == 0.4 for b in bodies[1:])
    assert [b.centre_m[2] * 2 for b in bodies[1:]] == pytest.approx([0.01, 0.02, 0.03, 0.04, 0.05])
    c = p.connect(p.DIRECT)
    try:
        build_terrain(terrain, c)
        for (x, y), h in zip(terrain.support_xy_m, terrain.heights_m):
            assert ray_height(c, x, y) == pytest.approx(h, abs=1e-6)
            assert terrain.height_at(x, y) == h
    finally:
        p.disconnect(c)


def test_balance_board_needs_a_backend_to_report_its_tilt_and_rejects_bad_bodies():
    board = bb.BalanceBoard(profile=lambda t: (0.1 * t, -0.05))
    with pytest.raises(RuntimeError, match="not been built"):
        board.tilt_rad()
    assert board.drive_targets_rad(-0.3) == (0.0, -0.05)  # level in roll while settling
    assert board.drive_targets_rad(2.0) == pytest.approx((0.2, -0.05))
    with pytest.raises(NotImplementedError):
        BlockField.table_e1().drive_targets_rad(0.0)

    class Bad(FlatTerrain):
        def bodies(self):
            return ["not a body"]

    c = p.connect(p.DIRECT)
    try:
        with pytest.raises(TypeError, match="unknown terrain body"):
            build_terrain(Bad(), c)
    finally:
        p.disconnect(c)
