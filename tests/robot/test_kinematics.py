"""Forward/inverse kinematics and the tick mapping (numpy only)."""

import numpy as np
import pytest

from hexapod_gym.robot import geometry
from hexapod_gym.robot import kinematics as k
from hexapod_gym.robot import servo_map as s


def random_reachable_angles(rng, n):
    """Random joint angles on the hexapod_ros IK branch (knee above the femur-foot line,
    tibia within +-90 deg of perpendicular) with the foot outside the femur joint."""
    q = np.empty((0, 6, 3))
    while len(q) < n:
        c = np.empty((n, 6, 3))
        c[..., 0] = rng.uniform(-0.7, 0.7, (n, 6))
        c[..., 1] = rng.uniform(-1.2, 0.8, (n, 6))
        c[..., 2] = rng.uniform(-1.2, 1.2, (n, 6))
        r, _ = k.leg_plane_positions(c)
        ok = np.all(r - geometry.COXA_LENGTH_M > 0.005, axis=1)
        q = np.concatenate([q, c[ok]])
    return q[:n]


def test_standing_pose_is_symmetric_and_at_h_d():
    feet = geometry.initial_foot_positions_body(geometry.STANDING_BODY_HEIGHT_M)
    # h_d = 0.042 + 0.055 + 0.026 = 0.123 m (Table 6.3, SPEC §2).
    np.testing.assert_allclose(feet[:, 2], -0.123)
    q = k.inverse_kinematics(feet).joint_angles_rad
    np.testing.assert_allclose(q[:, 0], 0.0, atol=1e-12)  # feet on the neutral directions
    np.testing.assert_allclose(q[:, 1:], np.broadcast_to(q[0, 1:], (6, 2)), atol=1e-3)
    # Middle legs: foot 0.142 m out, 0.097 m below the coxa plane.
    r, z = k.leg_plane_positions(q)
    np.testing.assert_allclose(r, 0.142, atol=1e-4)
    np.testing.assert_allclose(z, -0.097, atol=1e-12)


def test_fk_known_configuration():
    # All joints at 0: femur horizontal, tibia straight down.
    q = np.zeros((6, 3))
    p = k.forward_kinematics(q)
    lm = 4  # left middle leg points along +y
    np.testing.assert_allclose(
        p[lm], [0.0, 0.100 + geometry.COXA_LENGTH_M + geometry.FEMUR_LENGTH_M,
                -0.026 - geometry.TIBIA_LENGTH_M],
        atol=1e-12,
    )
    rm = 1
    np.testing.assert_allclose(p[rm, 1],
                               -(0.100 + geometry.COXA_LENGTH_M + geometry.FEMUR_LENGTH_M))


def test_positive_coxa_swings_feet_backwards_on_both_sides():
    q0 = k.inverse_kinematics(geometry.initial_foot_positions_body()).joint_angles_rad
    q1 = q0.copy()
    q1[:, 0] += 0.1
    dx = k.forward_kinematics(q1)[:, 0] - k.forward_kinematics(q0)[:, 0]
    assert np.all(dx < -0.009)  # about 0.1 rad x 0.142 m, projected on x


def test_positive_femur_lowers_the_foot_positive_tibia_pulls_it_in():
    q0 = k.inverse_kinematics(geometry.initial_foot_positions_body()).joint_angles_rad
    qf = q0.copy()
    qf[:, 1] += 0.05
    assert np.all(k.forward_kinematics(qf)[:, 2] < k.forward_kinematics(q0)[:, 2])
    qt = q0.copy()
    qt[:, 2] += 0.05
    r0, _ = k.leg_plane_positions(q0)
    r1, _ = k.leg_plane_positions(qt)
    assert np.all(r1 < r0)


def test_ik_of_fk_round_trip():
    rng = np.random.default_rng(1)
    q = random_reachable_angles(rng, 200)
    res = k.inverse_kinematics(k.forward_kinematics(q))
    assert res.reachable.all()
    np.testing.assert_allclose(res.joint_angles_rad, q, atol=1e-9)


def test_fk_of_ik_round_trip_for_reachable_points():
    rng = np.random.default_rng(2)
    feet = geometry.initial_foot_positions_body() + rng.uniform(-0.03, 0.03, (100, 6, 3))
    res = k.inverse_kinematics(feet)
    assert res.reachable.all()
    np.testing.assert_allclose(k.forward_kinematics(res.joint_angles_rad), feet, atol=1e-12)
    np.testing.assert_allclose(res.foot_positions_m, feet)


def test_unreachable_targets_are_clamped_and_reported():
    feet = geometry.initial_foot_positions_body()
    far = feet.copy()
    far[0] += [-0.5, -0.5, -0.5]  # far beyond RR's reach
    far[4, 2] = -0.026 - 0.0  # LM foot in the coxa plane at 0.142 m: reachable
    near = feet.copy()
    near[2] = [0.12 + 0.052 * np.cos(-np.pi / 4), -0.06 + 0.052 * np.sin(-np.pi / 4), -0.026]
    for target, leg in ((far, 0), (near, 2)):
        res = k.inverse_kinematics(target)
        assert np.all(np.isfinite(res.joint_angles_rad))
        assert not res.reachable[leg]
        assert res.reachable[[i for i in range(6) if i != leg]].all()
        fk = k.forward_kinematics(res.joint_angles_rad)
        np.testing.assert_allclose(fk, res.foot_positions_m, atol=1e-9)
    # The far target lands on the outer reach sphere around the femur joint.
    res = k.inverse_kinematics(far)
    r, z = k.leg_plane_positions(res.joint_angles_rad)
    reach = np.hypot(r[0] - geometry.COXA_LENGTH_M, z[0])
    assert reach == pytest.approx(geometry.FEMUR_LENGTH_M + geometry.TIBIA_LENGTH_M
                                  - k.REACH_MARGIN_M)


def test_kinematics_reject_bad_input():
    with pytest.raises(ValueError, match="shape"):
        k.forward_kinematics(np.zeros((5, 3)))
    with pytest.raises(ValueError, match="NaN"):
        bad = np.zeros((6, 3))
        bad[2, 1] = np.nan
        k.inverse_kinematics(bad)


def test_hexapod_ros_local_frame_conversion():
    local = np.stack(
        [-geometry.INIT_FOOT_POS_X_M, geometry.INIT_FOOT_POS_Y_M,
         np.full(6, geometry.INIT_FOOT_POS_Z_M + 0.042)], axis=1
    )
    np.testing.assert_allclose(k.hexapod_ros_local_to_body(local),
                               geometry.initial_foot_positions_body())
    # hexapod_ros: coxa = atan2(fx, fy) + INIT_COXA_ANGLE must equal our coxa angle.
    rng = np.random.default_rng(3)
    feet = geometry.initial_foot_positions_body() + rng.uniform(-0.03, 0.03, (6, 3))
    q = k.inverse_kinematics(feet).joint_angles_rad
    loc_xy = np.stack([-(feet[:, 0] - geometry.COXA_MOUNT_XY_M[:, 0]),
                       geometry.SIDE_SIGN * (feet[:, 1] - geometry.COXA_MOUNT_XY_M[:, 1])], axis=1)
    coxa_ros = np.arctan2(loc_xy[:, 0], loc_xy[:, 1]) + geometry.INIT_COXA_ANGLE_RAD
    np.testing.assert_allclose(q[:, 0], coxa_ros, atol=1e-12)


# ---------------------------------------------------------------- ticks


def test_standing_pose_ticks():
    q = k.inverse_kinematics(geometry.initial_foot_positions_body()).joint_angles_rad
    ticks = s.radians_to_ticks(q).goal_ticks.reshape(6, 3)
    # femur: q = -34.43 deg; (q - 13.09) * 1023/300 = -162.0 -> right 512 + 162, left 512 - 162.
    # tibia: q = 19.68 deg; (q + 57.6) * 1023/300 = 263.5 -> right 248, left 776.
    np.testing.assert_array_equal(ticks[:3], [[512, 674, 248]] * 3)
    np.testing.assert_array_equal(ticks[3:], [[512, 350, 776]] * 3)


def test_ticks_radians_round_trip():
    ticks = np.arange(0, 1024, 57)[:18]
    ticks = np.resize(np.arange(0, 1024), 18 * 57)[::57][:18]
    back = s.radians_to_ticks(s.ticks_to_radians(ticks))
    np.testing.assert_array_equal(back.goal_ticks, ticks)
    assert back.in_range.all()
    q = np.random.default_rng(4).uniform(-1.0, 1.0, 18)
    err = s.ticks_to_radians(s.radians_to_ticks(q).goal_ticks) - q
    assert np.abs(err).max() <= 0.5 / geometry.TICKS_PER_RAD + 1e-12  # half a tick


def test_tick_signs_and_offsets():
    q = np.tile(geometry.SERVO_OFFSET_RAD, 6)
    np.testing.assert_array_equal(s.radians_to_ticks(q).goal_ticks, 512)
    q2 = q + np.deg2rad(300.0 / 1023.0) * 10
    t = s.radians_to_ticks(q2).goal_ticks.reshape(6, 3)
    np.testing.assert_array_equal(t[:3], 502)  # right legs: sign -1
    np.testing.assert_array_equal(t[3:], 522)  # left legs: sign +1


def test_out_of_range_angles_are_clipped_and_reported():
    q = np.zeros(18)
    q[5] = 3.5  # RM tibia far past the servo range
    res = s.radians_to_ticks(q)
    assert not res.in_range[5] and res.in_range[np.arange(18) != 5].all()
    assert 0 <= res.goal_ticks[5] <= 1023


def test_servo_range_is_300_degrees_around_the_offsets():
    lo, hi = s.servo_range_rad()
    np.testing.assert_allclose(hi - lo, np.deg2rad(300.0))
    assert np.all(lo < geometry.servo_offsets_rad()) and np.all(hi > geometry.servo_offsets_rad())


def test_joint_limits_are_the_mechanical_range_inside_the_servo_range():
    lo, hi = s.joint_limits_rad()
    slo, shi = s.servo_range_rad()
    assert np.all(lo >= slo) and np.all(hi <= shi) and np.all(hi > lo)
    deg = np.rad2deg(np.stack([lo, hi], axis=1)).reshape(6, 3, 2)
    sdeg = np.rad2deg(np.stack([slo, shi], axis=1)).reshape(6, 3, 2)
    for j, joint in enumerate(geometry.JOINT_NAMES):
        for side, v in enumerate(s.MECHANICAL_RANGE_DEG[joint]):
            want = sdeg[:, j, side] if v is None else np.full(6, v)  # None: the servo's range
            np.testing.assert_allclose(deg[:, j, side], want)
    assert s.MECHANICAL_RANGE_DEG["tibia"][1] is None  # the fold side: see the constant's note
    # every pose the controller commands (standing and walking heights) lies inside
    for height in (0.042, geometry.WALKING_BODY_HEIGHT_M):
        q = k.inverse_kinematics(geometry.initial_foot_positions_body(height)).joint_angles_rad
        assert np.all(q.reshape(18) > lo + np.deg2rad(20)) and np.all(q.reshape(18) < hi - np.deg2rad(20))


def test_mechanical_range_source_convention_maps_onto_ours():
    """The source's leg-plane kinematics (x = C + F cos t2 + T cos(t2 + t3),
    z = F sin t2 + T sin(t2 + t3)) equal ours with qf = -t2, qt = -t3 - 90 deg, so its ranges
    map as MECHANICAL_RANGE_DEG states."""
    from hexapod_gym.robot.kinematics import leg_plane_positions

    rng = np.random.default_rng(0)
    t2, t3 = rng.uniform(-2, 2, 50), rng.uniform(-2.5, 0.5, 50)
    x = geometry.COXA_LENGTH_M + geometry.FEMUR_LENGTH_M * np.cos(t2) + geometry.TIBIA_LENGTH_M * np.cos(t2 + t3)
    z = geometry.FEMUR_LENGTH_M * np.sin(t2) + geometry.TIBIA_LENGTH_M * np.sin(t2 + t3)
    q = np.zeros((50, 6, 3))
    q[..., 1], q[..., 2] = -t2[:, None], (-t3 - np.pi / 2)[:, None]
    r, zz = leg_plane_positions(q)
    np.testing.assert_allclose(r[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(zz[:, 0], z, atol=1e-12)
    src = {"femur": (-105.0, 99.0), "tibia": (-145.0, 25.5)}  # theta2, theta3 [deg]
    assert s.MECHANICAL_RANGE_DEG["femur"] == (-src["femur"][1], -src["femur"][0])
    # the tibia's extension side maps from theta3's upper bound; its fold side (theta3 = -145,
    # qt = 55 deg) is not used (the Table E.1 walk folds it to 62 deg)
    assert s.MECHANICAL_RANGE_DEG["tibia"][0] == -src["tibia"][1] - 90.0
    assert -src["tibia"][0] - 90.0 == 55.0


@pytest.mark.parametrize(
    "ticks, message",
    [
        (np.full(17, 512), "shape"),
        (np.full((6, 3), 512), "shape"),
        (np.array([512.0] * 17 + [np.nan]), "NaN"),
        (np.array([512] * 17 + [1024]), "outside 0..1023"),
        (np.array([512] * 17 + [-1]), "outside 0..1023"),
        (np.array([512.0] * 17 + [511.5]), "whole ticks"),
        (np.array(["512"] * 18), "numeric"),
    ],
)
def test_validate_ticks_rejects_bad_input(ticks, message):
    with pytest.raises(ValueError, match=message):
        s.validate_ticks(ticks)
