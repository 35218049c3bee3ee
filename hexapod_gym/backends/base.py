"""The servo interface: what the real PhantomX offers, and what every backend implements.

The real robot is 18 AX-12A position servos on a Dynamixel bus, a MicroStrain IMU and six
OptoForce foot force sensors. A backend exposes exactly that and nothing more:

* :meth:`ServoBackend.write_goal_ticks` - 18 goal positions (SYNC_WRITE of register 30),
* :meth:`ServoBackend.read_present_ticks` - 18 present positions (register 36),
* :meth:`ServoBackend.read_imu` - orientation quaternion and angular rate,
* :meth:`ServoBackend.read_foot_forces_n` - six 3-axis foot forces in the sensor frames,
* :meth:`ServoBackend.step` - advance (sim) or wait (real) one control period,
* :meth:`ServoBackend.reset` and :meth:`ServoBackend.close`.

Nothing that uses this interface imports PyBullet; the controller and the environment drive
the simulator and the real robot through the same calls. Servo arrays are leg-major (see
:mod:`hexapod_gym.robot.geometry`).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from hexapod_gym.robot.servo_map import validate_ticks


@dataclass(frozen=True)
class ImuReading:
    """One IMU sample.

    quaternion_wxyz: (4,) orientation of {B} in the world frame (z up), unit quaternion w, x, y, z.
    angular_rate_rad_s: (3,) angular velocity of {B} expressed in {B} [rad/s].
    stamp_s: time of the sample [s] on the backend's clock.
    """

    quaternion_wxyz: np.ndarray
    angular_rate_rad_s: np.ndarray
    stamp_s: float


class ServoBackend(abc.ABC):
    """Abstract robot backend: the PhantomX's servo, IMU and foot-force interface."""

    #: Control period [s]: the time :meth:`step` advances or waits.
    control_period_s: float

    @abc.abstractmethod
    def reset(self, seed: int | None = None) -> None:
        """Bring the robot to its initial standing state; a seed makes it reproducible."""

    def write_goal_ticks(self, goal_ticks: np.ndarray) -> None:
        """Send 18 goal positions [ticks, integers 0..1023]; raises ValueError on bad input."""
        self._write_goal_ticks(validate_ticks(goal_ticks))

    @abc.abstractmethod
    def _write_goal_ticks(self, goal_ticks: np.ndarray) -> None:
        """Backend-specific write of already validated int64 ticks, shape (18,)."""

    @abc.abstractmethod
    def read_present_ticks(self) -> np.ndarray:
        """The latest 18 present positions [ticks], int64 shape (18,)."""

    @abc.abstractmethod
    def read_imu(self) -> ImuReading:
        """The latest IMU sample."""

    @abc.abstractmethod
    def read_foot_forces_n(self) -> np.ndarray:
        """The latest six foot force vectors [N], shape (6, 3), each in its sensor frame.

        The sensor frame's z axis is the force sensor's axis, along the tibia pointing from the
        foot towards the knee, so a foot pressed on the ground reads a positive z force.
        """

    @abc.abstractmethod
    def step(self) -> None:
        """Advance the simulation, or wait on the real robot, by one control period."""

    @property
    @abc.abstractmethod
    def time_s(self) -> float:
        """Backend clock [s] since the last reset."""

    def close(self) -> None:
        """Release the backend's resources; calling it twice is safe."""

    def __enter__(self) -> ServoBackend:  # noqa: PYI034 (py3.10 has no typing.Self)
        return self

    def __exit__(self, *exc) -> None:
        self.close()
