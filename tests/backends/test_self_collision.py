"""Self-collision: legs that are swung into each other touch (a servo-mode policy cannot fold a
leg through another), and such contacts are no fall and no terrain load."""

import numpy as np
import pybullet as p

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend


def _pose(b: SimBackend, q: np.ndarray) -> list:
    for jid, a in zip(b._joint_ids, q):
        p.resetJointState(b.robot_id, jid, float(a), physicsClientId=b.client_id)
    p.performCollisionDetection(physicsClientId=b.client_id)
    return p.getContactPoints(b.robot_id, b.robot_id, physicsClientId=b.client_id)


def test_legs_swung_into_each_other_collide_adjacent_links_do_not():
    with SimBackend(SimConfig(settle_s=0.1), seed=0) as b:
        q = b.true_joint_angles_rad().copy()
        assert _pose(b, q) == ()  # the standing pose: no self contact (coxa-body excluded)
        crossed = q.copy()
        crossed[6] += 1.0  # RF coxa towards RM
        crossed[3] -= 1.0  # RM coxa towards RF
        pts = _pose(b, crossed)
        legs = {p.getJointInfo(b.robot_id, cp[k], physicsClientId=b.client_id)[12].decode()[:2]
                for cp in pts for k in (3, 4)}
        assert pts and legs == {"RF", "RM"}
        assert b.body_contacts() == 0  # self contacts are no body-on-terrain contact


def test_goals_past_a_joints_mechanical_range_stop_at_it():
    """The URDF carries the legs' mechanical ranges (servo_map.MECHANICAL_RANGE_DEG): a goal
    tick beyond the RF coxa's range (still inside the servo's 0..1023, +-150 deg) is stopped at
    the limit instead of swinging the leg round."""
    from hexapod_gym.robot import geometry
    from hexapod_gym.robot.servo_map import joint_limits_rad, radians_to_ticks_float

    _lo, hi = joint_limits_rad()
    with SimBackend(SimConfig(settle_s=0.1), seed=0) as b:
        goal = b.initial_goal_ticks.copy()
        rf_coxa = geometry.SERVO_NAMES.index("RF_coxa")
        q = b.true_joint_angles_rad().copy()
        q[rf_coxa] = hi[rf_coxa] + np.deg2rad(25)  # 25 deg past the bracket's stop
        target = radians_to_ticks_float(q)[rf_coxa]
        assert 0 <= target <= 1023  # the servo could go there; the bracket cannot
        goal[rf_coxa] = round(target)
        for _ in range(150):
            b.write_goal_ticks(goal)
            b.step()
        reached = b.true_joint_angles_rad()[rf_coxa]
        assert hi[rf_coxa] - np.deg2rad(3) < reached < hi[rf_coxa] + np.deg2rad(1.5)
