"""Where ``PhantomXPosture-v0`` gets the robot's state for its reward, termination and metrics.

The observation is always what the robot measures. The reward, the fall test and the metrics
want the body's attitude, position and contacts, which only the simulator knows exactly. A
*state source* answers those questions for one episode:

* :class:`SimTruth` (``backend="sim"``) - the simulator's ground truth: {B} pose from PyBullet,
  body-terrain contacts, the servos' mechanical energy.
* :class:`RobotEstimate` (``backend="emulated"`` / ``"real"``) - the robot's own estimates:
  roll, pitch and yaw from the IMU, height from the forward kinematics of the present positions
  (the observation's height estimate); no position (x, y stay at the start pose: no
  odometry), no body contact (unknown: None) and no energy (None: no power measurement).

``read(imu, height_m)`` -> (position (3,) [m], roll, pitch, yaw [rad], body contacts or None),
called once per control period after the sensors were read.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from hexapod_gym.backends.base import ImuReading


class SimTruth:
    """Simulator ground truth of a :class:`~hexapod_gym.backends.sim.SimBackend`."""

    ground_truth = True

    def __init__(self, backend) -> None:
        import pybullet as p

        self._p = p
        self.backend = backend
        self._client, self._robot = backend.client_id, backend.robot_id
        self._com_local = p.getDynamicsInfo(self._robot, -1, physicsClientId=self._client)[3]

    def read(self, imu: ImuReading, height_m: float):
        c, rid = self._client, self._robot
        com, (x, y, z, w) = self._p.getBasePositionAndOrientation(rid, physicsClientId=c)
        cx, cy, cz = self._com_local
        # {B} origin = COM - R c (SimBackend.true_base_pose), R from the xyzw quaternion.
        r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
        r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
        r20, r21, r22 = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
        pos = np.array([com[0] - (r00 * cx + r01 * cy + r02 * cz),
                        com[1] - (r10 * cx + r11 * cy + r12 * cz),
                        com[2] - (r20 * cx + r21 * cy + r22 * cz)])
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return pos, roll, pitch, yaw, self.backend.body_contacts()

    def energy_j(self) -> float | None:
        return self.backend.mechanical_energy_j()

    def base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """World linear and angular velocity of the body (privileged observations)."""
        return self.backend.true_base_velocity()


class RobotEstimate:
    """The robot's own estimates (no simulator): IMU attitude, FK height, start x, y."""

    ground_truth = False

    def __init__(self, start_xy_m: Sequence[float]) -> None:
        self._x0, self._y0 = float(start_xy_m[0]), float(start_xy_m[1])

    def read(self, imu: ImuReading, height_m: float):
        w, x, y, z = (float(v) for v in imu.quaternion_wxyz)
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.array([self._x0, self._y0, float(height_m)]), roll, pitch, yaw, None

    def energy_j(self) -> float | None:
        return None

    def base_velocity(self):
        raise RuntimeError("no ground-truth velocity without the simulator")
