"""The balance board (§6.2.3): a board on a ball joint, tilted under the standing robot.

The dissertation tilted the board by hand, first in roll and in pitch separately, then in a
circular motion clockwise and anticlockwise, up to about 10.5 deg roll and 11.5 deg pitch and at
rates up to about 10.5 deg/s. Here the board is a kinematically driven body (two stiff
position-controlled revolute joints at the pivot, roll then pitch) following
:func:`dissertation_tilt_profile` or any profile ``t -> (roll, pitch)`` [rad].
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pybullet as p

from hexapod_gym.terrain.base import DEFAULT_GROUND_FRICTION, Terrain

#: §6.2.3: tilt magnitudes and the largest tilting rate applied to the board.
MAX_ROLL_RAD = np.deg2rad(10.5)
MAX_PITCH_RAD = np.deg2rad(11.5)
MAX_RATE_RAD_S = np.deg2rad(10.5)
#: Board top [m] (square side; thickness). Estimate: room for the 0.48 m wide stance.
BOARD_SIZE_M = 0.7
BOARD_THICKNESS_M = 0.02
#: Height of the pivot under the board's top surface [m]. Estimate (a tripod head).
PIVOT_DEPTH_M = 0.03
#: Board mass [kg] and joint drive limit [N m]: stiff enough to ignore the robot's load.
BOARD_MASS_KG = 3.0
DRIVE_TORQUE_NM = 500.0

#: Amplitude ramp at the start and end of each circle [s].
RAMP_S = 2.0

TiltProfile = Callable[[float], tuple[float, float]]


def _triangle(t: float, amplitude: float, rate: float) -> float:
    """0 -> +A -> -A -> 0 at a constant rate; 0 outside [0, 4A/rate]."""
    quarter = amplitude / rate
    if t <= 0.0 or t >= 4 * quarter:
        return 0.0
    if t < quarter:
        return rate * t
    if t < 3 * quarter:
        return amplitude - rate * (t - quarter)
    return -amplitude + rate * (t - 3 * quarter)


def dissertation_tilt_profile(t_s: float, rest_s: float = 1.0) -> tuple[float, float]:
    """Roll and pitch of the board [rad] at time ``t_s`` for the §6.2.3 sequence.

    rest, roll 0 -> +10.5 -> -10.5 -> 0 deg, rest, pitch likewise to 11.5 deg, rest, one circle
    clockwise and one anticlockwise (roll = 10.5 sin, pitch = 11.5 cos-1 shifted to start level),
    all at rates up to 10.5 deg/s, then level.
    """
    t = t_s - rest_s
    roll_span = 4 * MAX_ROLL_RAD / MAX_RATE_RAD_S
    if t < roll_span:
        return _triangle(t, MAX_ROLL_RAD, MAX_RATE_RAD_S), 0.0
    t -= roll_span + rest_s
    pitch_span = 4 * MAX_PITCH_RAD / MAX_RATE_RAD_S
    if t < pitch_span:
        return 0.0, _triangle(t, MAX_PITCH_RAD, MAX_RATE_RAD_S)
    t -= pitch_span + rest_s
    # Circles: the tilt vector turns at omega, so the rate is at most omega * 11.5 deg =
    # 10.5 deg/s; the amplitude ramps in and out over RAMP_S so the board starts and ends level.
    omega = MAX_RATE_RAD_S / MAX_PITCH_RAD
    circle = 2 * np.pi / omega
    if 0.0 <= t < 2 * circle:
        direction = 1.0 if t < circle else -1.0
        tau = t if t < circle else t - circle
        envelope = min(1.0, tau / RAMP_S, (circle - tau) / RAMP_S)
        phase = direction * omega * tau
        return envelope * MAX_ROLL_RAD * np.sin(phase), envelope * MAX_PITCH_RAD * np.cos(phase)
    return 0.0, 0.0


def profile_duration_s(rest_s: float = 1.0) -> float:
    """Length of :func:`dissertation_tilt_profile` including the final rest [s]."""
    omega = MAX_RATE_RAD_S / MAX_PITCH_RAD
    return (rest_s + 4 * MAX_ROLL_RAD / MAX_RATE_RAD_S + rest_s + 4 * MAX_PITCH_RAD / MAX_RATE_RAD_S
            + rest_s + 2 * 2 * np.pi / omega + rest_s)


class BalanceBoard(Terrain):
    """A square board whose top is at z = 0 when level, tilted about a pivot below its centre."""

    dynamic = True

    def __init__(
        self,
        profile: TiltProfile = dissertation_tilt_profile,
        center_xy_m: tuple[float, float] = (0.0, 0.0),
        friction: float = DEFAULT_GROUND_FRICTION,
    ) -> None:
        self.profile = profile
        self.center_xy_m = center_xy_m
        self.friction = friction
        self.board_id = -1

    def height_at(self, x_m: float, y_m: float) -> float:
        cx, cy = self.center_xy_m
        if abs(x_m - cx) <= BOARD_SIZE_M / 2 and abs(y_m - cy) <= BOARD_SIZE_M / 2:
            return 0.0
        return -0.5  # the floor far below

    def build(self, client_id: int) -> list[int]:
        cx, cy = self.center_xy_m
        half = [BOARD_SIZE_M / 2, BOARD_SIZE_M / 2, BOARD_THICKNESS_M / 2]
        board_centre = [0.0, 0.0, PIVOT_DEPTH_M - BOARD_THICKNESS_M / 2]  # from the pivot
        board_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half,
                                           collisionFramePosition=board_centre,
                                           physicsClientId=client_id)
        board_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.6, 0.4, 1],
                                        visualFramePosition=board_centre,
                                        physicsClientId=client_id)
        small = p.createCollisionShape(p.GEOM_SPHERE, radius=0.005, physicsClientId=client_id)
        self.board_id = p.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            basePosition=[cx, cy, -PIVOT_DEPTH_M],
            linkMasses=[0.1, BOARD_MASS_KG],
            linkCollisionShapeIndices=[small, board_col],
            linkVisualShapeIndices=[-1, board_vis],
            linkPositions=[[0, 0, 0], [0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkInertialFramePositions=[[0, 0, 0], board_centre],
            linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
            linkParentIndices=[0, 1],
            linkJointTypes=[p.JOINT_REVOLUTE, p.JOINT_REVOLUTE],
            linkJointAxis=[[1, 0, 0], [0, 1, 0]],
            physicsClientId=client_id,
        )
        self._client = client_id
        self.update(client_id, 0.0)
        return self._finish(client_id, [self.board_id])

    def tilt_rad(self) -> tuple[float, float]:
        """The board's present roll and pitch joint angles [rad]."""
        s = p.getJointStates(self.board_id, [0, 1], physicsClientId=self._client)
        return s[0][0], s[1][0]

    def update(self, client_id: int, time_s: float) -> None:
        roll, pitch = self.profile(max(time_s, 0.0))
        p.setJointMotorControlArray(
            self.board_id, [0, 1], p.POSITION_CONTROL, targetPositions=[roll, pitch],
            forces=[DRIVE_TORQUE_NM] * 2, positionGains=[0.5, 0.5], physicsClientId=client_id,
        )
