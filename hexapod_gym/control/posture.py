"""Posture calculation (§5.2, §6.1.1, §7.2.1): height, roll and pitch of {B} from the sensors.

Definitions (§5.2.1): {B} has x forward, y left, z up, origin at the IMU. The posture is

* height h [m]: z-position of {B} above the ground, estimated proprioceptively as the negative
  mean z of the feet in contact, computed in {B} by forward kinematics of the measured servo
  positions (eq 5.19 / 7.1; eq 6.1 uses all six feet when standing);
* roll phi [rad]: rotation about the x axis of {B}; positive = left side up (right-hand rule
  about x forward);
* pitch theta [rad]: rotation about the y axis of {B}; positive = nose down (§5.2.1, with z up
  and y left).

Roll and pitch are the ZYX (yaw-pitch-roll) Euler angles of the orientation of {B} in a world
frame with z up: R = Rz(psi) Ry(theta) Rx(phi). The IMU's own frame mapping (eq 5.20-5.22,
Appendix D) belongs to the real-robot backend; :class:`ImuReading` already holds the
orientation of {B}.

A foot is in contact when the z component of its force sensor reading (sensor frame, along the
tibia, positive when pressed) exceeds 0.5 N (§7.2.1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hexapod_gym.control.params import PostureCalcParams
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import _forward_kinematics, forward_kinematics
from hexapod_gym.robot.rotations import roll_pitch_from_quaternion
from hexapod_gym.robot.servo_map import ticks_to_radians


@dataclass(frozen=True)
class PostureEstimate:
    """Posture of {B} from one set of sensor readings.

    height_m: h [m] (eq 5.19 / 6.1 / 7.1).
    roll_rad: phi [rad], positive = left side up.
    pitch_rad: theta [rad], positive = nose down.
    contact: (6,) bool, foot sensor z force > threshold (§7.2.1).
    n_height_feet: number of feet the height was averaged over (0 = no foot in contact: the
        previous height is held).
    foot_positions_m: (6, 3) measured foot positions in {B} from forward kinematics [m].
    foot_force_z_n: (6,) sensor-frame z forces used for contact and force control [N].
    """

    height_m: float
    roll_rad: float
    pitch_rad: float
    contact: np.ndarray
    n_height_feet: int
    foot_positions_m: np.ndarray
    foot_force_z_n: np.ndarray


def contact_mask(foot_force_z_n: np.ndarray, threshold_n: float = 0.5) -> np.ndarray:
    """(6,) bool: feet whose sensor z force exceeds ``threshold_n`` [N] (§7.2.1)."""
    return np.asarray(foot_force_z_n, dtype=float) > threshold_n


def body_height(foot_positions_m: np.ndarray, use: np.ndarray | None = None) -> float:
    """Height h = -mean z of the selected feet in {B} [m] (eq 5.19 / 7.1; all feet: eq 6.1).

    Returns NaN when no foot is selected.
    """
    z = np.asarray(foot_positions_m, dtype=float)[:, 2]
    if use is None:
        return float(-np.mean(z))
    sel = np.asarray(use, dtype=bool)
    if not sel.any():
        return float("nan")
    return float(-np.mean(z[sel]))


def foot_positions_from_ticks(present_ticks: np.ndarray) -> np.ndarray:
    """Measured foot positions in {B} [m], (6, 3), from 18 present positions [ticks]."""
    q = ticks_to_radians(np.asarray(present_ticks, dtype=float)).reshape(geometry.N_LEGS, 3)
    return forward_kinematics(q)


class PostureEstimator:
    """The Posture Calculation block of Figure 7.4, with the one piece of state it needs.

    When no foot is in contact (n = 0, for which eq 5.19 is undefined) the previous height is
    held; before any estimate exists, the mean over all six feet is used.
    """

    def __init__(self, params: PostureCalcParams) -> None:
        self.params = params
        self.reset()

    def reset(self) -> None:
        """Forget the held height."""
        self._last_height: float | None = None

    def update(
        self, present_ticks: np.ndarray, quaternion_wxyz: np.ndarray, foot_forces_n: np.ndarray
    ) -> PostureEstimate:
        """Posture from present ticks (18,), IMU quaternion (4,) and foot forces (6, 3) [N]."""
        # ticks_to_radians checks the ticks finite, so FK skips its own check
        feet = _forward_kinematics(
            ticks_to_radians(np.asarray(present_ticks, dtype=float)).reshape(geometry.N_LEGS, 3))
        fz = np.asarray(foot_forces_n, dtype=float)[:, 2].copy()
        contact = fz > self.params.contact_threshold_n  # contact_mask
        if self.params.height_from_contact_feet:
            n = int(np.count_nonzero(contact))
            z = feet[:, 2][contact]
        else:
            n = geometry.N_LEGS
            z = feet[:, 2]
        if n > 0:
            # body_height: -np.mean(z), which is add.reduce(z) / n
            h = -(float(np.add.reduce(z)) / n)
        elif self._last_height is not None:
            h = self._last_height
        else:
            h = body_height(feet)
        self._last_height = h
        roll, pitch = roll_pitch_from_quaternion(quaternion_wxyz)
        return PostureEstimate(
            height_m=h,
            roll_rad=roll,
            pitch_rad=pitch,
            contact=contact,
            n_height_feet=n,
            foot_positions_m=feet,
            foot_force_z_n=fz,
        )
