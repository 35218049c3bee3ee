"""Open-loop scripted goal trajectories for testing the plant (no controller needed)."""

from __future__ import annotations

import numpy as np

from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import goal_ticks_for_feet


def shuffle_goal_ticks(t_s: float, period_s: float = 1.0, lift_m: float = 0.03,
                       sway_m: float = 0.01) -> np.ndarray:
    """Goal ticks at time ``t_s`` of a tripod shuffle in place.

    Each ``period_s`` one tripod lifts its feet by ``lift_m`` (half sine) while the other carries
    the robot, and the stance feet sway the body sideways by ``sway_m``: a motion that exercises
    the servos, contacts making and breaking and the body's roll, without any controller.
    """
    feet = geometry.initial_foot_positions_body(geometry.STANDING_BODY_HEIGHT_M)
    phase = (t_s / period_s) % 2.0
    lifted = geometry.TRIPOD_A if phase < 1.0 else geometry.TRIPOD_B
    h = np.sin(np.pi * (phase % 1.0))
    feet[list(lifted), 2] += lift_m * h
    feet[:, 1] += sway_m * np.sin(2 * np.pi * t_s / (2 * period_s))
    return goal_ticks_for_feet(feet)
