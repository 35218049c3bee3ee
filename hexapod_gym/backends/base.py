"""The servo interface: what the real PhantomX offers, and what every backend implements.

The real robot is 18 AX-12A position servos on a Dynamixel bus, a MicroStrain IMU and six
OptoForce foot force sensors. A backend exposes exactly that and nothing more:

* :meth:`ServoBackend.write_goal_ticks` - 18 goal positions (SYNC_WRITE of register 30),
* :meth:`ServoBackend.read_present_ticks` - 18 present positions (register 36),
* :meth:`ServoBackend.read_imu` - orientation quaternion and angular rate,
* :meth:`ServoBackend.read_foot_forces_n` - six 3-axis foot forces in the sensor frames,
* :meth:`ServoBackend.read_present_load` - optional: 18 present loads (register 40), the
  servos' drive, for estimating the foot forces without sensors,
* :meth:`ServoBackend.step` - advance (sim) or wait (real) one control period,
* :meth:`ServoBackend.reset` and :meth:`ServoBackend.close`.

Nothing that uses this interface imports PyBullet; the controller and the environment drive
the simulator and the real robot through the same calls. Servo arrays are leg-major (see
:mod:`hexapod_gym.robot.geometry`).

:class:`GroundTruth` is the second, simulator-only interface: the privileged state (true pose,
velocities, joint angles, contact forces and loads, motor work) and the camera, for rewards,
metrics, tests and rendering. A simulated backend implements both; the real robot only
:class:`ServoBackend`.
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

    #: Whether :meth:`read_present_load` is implemented (an optional capability).
    has_present_load: bool = False

    def read_present_load(self) -> np.ndarray:
        """Optional: the 18 servos' Present Load (AX-12A register 40-41) as a signed fraction
        of full drive in [-1, 1], in each servo's tick direction (positive: driving towards
        increasing ticks), leg-major, shape (18,). Backends that cannot read it raise
        NotImplementedError (:attr:`has_present_load` False)."""
        raise NotImplementedError(f"{type(self).__name__} does not read the servos' present load")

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


class GroundTruth(abc.ABC):
    """What only a simulator knows: privileged state for rewards, metrics, tests and rendering.

    A simulated backend implements it beside :class:`ServoBackend`; the real robot does not.
    World frame z up; positions [m], velocities [m/s, rad/s], forces [N]; quaternions unit
    (w, x, y, z); all values are those after the last physics step.
    """

    @abc.abstractmethod
    def true_base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,) [m] of the {B} origin, orientation quaternion (4,) wxyz) in the world."""

    @abc.abstractmethod
    def true_body_state(self) -> tuple[np.ndarray, float, float, float]:
        """(position (3,) [m] of the {B} origin, roll, pitch, yaw [rad], ZYX) - plain floats."""

    @abc.abstractmethod
    def true_base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(linear (3,) [m/s] of the body's centre of mass, angular (3,) [rad/s]), world frame."""

    @abc.abstractmethod
    def true_joint_angles_rad(self) -> np.ndarray:
        """The 18 joint angles [rad], leg-major (18,)."""

    @abc.abstractmethod
    def true_foot_forces_world_n(self) -> np.ndarray:
        """Unfiltered contact force of the terrain on each foot, world frame (6, 3) [N]."""

    @abc.abstractmethod
    def true_sensor_axes_world(self) -> np.ndarray:
        """Unit z axis of each foot force sensor's frame in the world frame (6, 3)."""

    @abc.abstractmethod
    def body_contacts(self) -> int:
        """Number of contact points between the body link ({B}) and anything else."""

    @abc.abstractmethod
    def mechanical_energy_j(self) -> float:
        """Servo motor work sum |tau omega| dt since the end of settling [J]."""

    @abc.abstractmethod
    def link_masses_kg(self) -> dict[str, float]:
        """Mass [kg] of each of the robot's links in the engine, by URDF link name (the body,
        ``base_link``, includes ``SimConfig.payload_kg``): what domain randomisation set."""

    @abc.abstractmethod
    def leg_contact_loads_n(self) -> tuple[float, float, float]:
        """Vertical contact force on the robot [N]: (feet, other leg links, body)."""

    @abc.abstractmethod
    def camera_rgb(self, target_xyz, distance_m: float, yaw_deg: float, pitch_deg: float,
                   width_px: int, height_px: int) -> np.ndarray:
        """An RGB image (height_px, width_px, 3) uint8 from a camera orbiting ``target_xyz`` [m]
        at ``distance_m`` [m], yaw and pitch [deg] (z up, roll 0)."""

    @abc.abstractmethod
    def follow_camera(self, target_xyz, distance_m: float, yaw_deg: float,
                      pitch_deg: float) -> None:
        """Point the GUI window's camera at ``target_xyz`` [m] (distance [m], yaw/pitch [deg])."""
