"""Where the controller's foot forces come from: the foot sensors, or an estimate from the servos.

A configuration choice at the sensor-reading layer (:attr:`hexapod_gym.episode.core.Episode.
force_source`): the controller code is unchanged, it is handed other numbers in the same frame
and sign as :meth:`~hexapod_gym.backends.base.ServoBackend.read_foot_forces_n` (z along the sensor
axis, up the leg, positive when pressed on the ground).

* ``"sensor"`` - the six 3-axis OptoForce sensors (the default; no substitution at all, so the
  trajectories are bit-identical to an episode without a force source).
* ``"sensor_z"`` - the sensors' z axis only, x and y zeroed: a 1-axis load cell per foot
  (§8.3.3 asks for the comparison). The Figure 7.4 controller reads only the z component
  (``PostureEstimator.update`` takes ``foot_forces_n[:, 2]`` for the contact test and the leg
  force controllers; the batch controller the same), so this gives the same goal ticks as
  ``"sensor"``: a z-only sensor loses nothing for this controller.
* ``"estimated_load"`` - no foot sensors: the servos' Present Load (register 40-41,
  :meth:`~hexapod_gym.backends.base.ServoBackend.read_present_load`) x stall torque ->
  joint torques -> foot forces through the leg Jacobian
  (:func:`hexapod_gym.control.force_estimation.estimate_from_load`).
* ``"estimated_position"`` - no foot sensors, no load reads: the drive recomputed from the last
  goal written and the present position through the compliance law
  (:func:`hexapod_gym.control.force_estimation.estimate_from_position`).

The estimates subtract the motors' back-EMF torque (``back_emf``, on by default), with each
servo's speed from the change of its present position over the last period: the AX-12A's drive
is not the torque of a moving motor, and without it the estimate of a swinging leg is wrong by
tens of newtons (walking on Table E.1: 13.9 N RMS error without, 2.8 N with,
``studies/force_estimation_error.py``). The estimates can be low-pass filtered (``filter_hz``: a first-order filter at the control rate,
like the OptoForce DAQ's 15 Hz filter that the sensor path has, §4.3.2.3) and scaled by a standing
calibration (``weight_calibration``: at the first reading, all six feet down on a standing robot,
the gain that makes the estimated vertical forces add up to the robot's weight, 20.9 N of §6.1.2.1
- the mean bias of the gear friction and the drive's dead band).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from hexapod_gym.backends.base import ServoBackend
from hexapod_gym.control import force_estimation as fe
from hexapod_gym.robot import ax12

if TYPE_CHECKING:
    from hexapod_gym.episode.core import Episode, SensorReading

#: The force sources (the first is the default).
FORCE_SOURCES = ("sensor", "sensor_z", "estimated_load", "estimated_position")
#: Sources that estimate the forces from the servos (no foot sensors used).
ESTIMATED_SOURCES = ("estimated_load", "estimated_position")
#: Static foot force of the standing robot [N]: f_s = 20.9 N total (§6.1.2.1, SPEC §2).
ROBOT_WEIGHT_N = 20.9


def check_force_source(name: str) -> str:
    """``name`` if it is one of FORCE_SOURCES; ValueError naming ``force_source`` otherwise."""
    if name not in FORCE_SOURCES:
        raise ValueError(f"force_source must be one of {FORCE_SOURCES}, got {name!r}")
    return name


@dataclass(frozen=True)
class ForceSourceConfig:
    """Options of an estimated force source.

    actuator: the servos' registers and motor constants the estimate assumes (compliance
        margin, punch, slope, torque limit, supply voltage -> stall torque).
    filter_hz: cut-off of a first-order low-pass on the estimate [Hz]; None = unfiltered.
    weight_calibration: scale the estimate so that the first reading's z forces sum to
        ROBOT_WEIGHT_N (take it standing on all six feet).
    back_emf: subtract the motor's back-EMF torque, with each servo's speed from the change of
        its present position over the last period (the drive of a moving motor is not its
        torque: without this a swinging leg reads tens of newtons,
        studies/force_estimation_error.py). On by default.
    """

    actuator: ax12.AX12AParams = field(default_factory=ax12.AX12AParams)
    filter_hz: float | None = None
    weight_calibration: bool = False
    back_emf: bool = True

    def __post_init__(self) -> None:
        if self.filter_hz is not None and not (self.filter_hz > 0 and math.isfinite(self.filter_hz)):
            raise ValueError(f"filter_hz must be > 0 and finite or None, got {self.filter_hz}")


class ForceSource:
    """Substitutes the foot forces of each :class:`~hexapod_gym.episode.core.SensorReading`.

    name: one of FORCE_SOURCES other than "sensor" (that one needs no substitution: use None).
    config: :class:`ForceSourceConfig`. control_period_s: the period the filter runs at [s].
    State (filter, calibration gain, last estimate) is cleared by :meth:`reset`.
    """

    def __init__(self, name: str, config: ForceSourceConfig | None = None,
                 control_period_s: float = 0.01) -> None:
        if check_force_source(name) == "sensor":
            raise ValueError("force_source='sensor' substitutes nothing: use no ForceSource")
        self.name = name
        self.config = config or ForceSourceConfig()
        if not (control_period_s > 0 and math.isfinite(control_period_s)):
            raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
        self.control_period_s = float(control_period_s)
        fc = self.config.filter_hz
        self._alpha = 1.0 if fc is None else -math.expm1(-2.0 * math.pi * fc * control_period_s)
        self.reset()

    def reset(self) -> None:
        """Forget the filter state, the calibration gain and the last estimate."""
        self._filtered: np.ndarray | None = None
        self._prev_ticks: np.ndarray | None = None
        self.gain = 1.0
        self._calibrated = False
        #: The last :class:`~hexapod_gym.control.force_estimation.ForceEstimate` (None before
        #: the first estimate, and for "sensor_z").
        self.last_estimate: fe.ForceEstimate | None = None

    def check_backend(self, backend: ServoBackend) -> None:
        """ValueError if ``backend`` cannot feed this source (estimated_load needs loads)."""
        if self.name == "estimated_load" and not getattr(backend, "has_present_load", False):
            raise ValueError(f"force_source='estimated_load' needs a backend that reads the "
                             f"servos' present load; {type(backend).__name__} does not")

    def estimate(self, backend: ServoBackend, reading: SensorReading,
                 goal_ticks: np.ndarray | None) -> np.ndarray:
        """(6, 3) foot forces [N] in the sensor frames for this period's reading."""
        if self.name == "sensor_z":
            out = np.array(reading.foot_forces_n, dtype=float, copy=True)
            out[:, :2] = 0.0
            return out
        quat = reading.imu.quaternion_wxyz
        act = self.config.actuator
        ticks = np.asarray(reading.present_ticks, dtype=float)
        speed = None
        if self.config.back_emf and self._prev_ticks is not None:
            speed = (ticks - self._prev_ticks) / self.control_period_s  # [ticks/s]
        self._prev_ticks = ticks.copy()
        if self.name == "estimated_load":
            est = fe.estimate_from_load(ticks, backend.read_present_load(), quat, act, speed)
        else:
            if goal_ticks is None:  # before the first write: the backend's standing goal
                goal_ticks = getattr(backend, "initial_goal_ticks", reading.present_ticks)
            est = fe.estimate_from_position(ticks, goal_ticks, quat, act, speed)
        self.last_estimate = est
        f = est.foot_forces_sensor_n
        if self.config.weight_calibration and not self._calibrated:
            total = float(np.sum(est.foot_forces_body_n[:, 2]))
            self.gain = ROBOT_WEIGHT_N / total if total > 0.1 * ROBOT_WEIGHT_N else 1.0
            self._calibrated = True
        f = f * self.gain
        if self._filtered is None or self._alpha == 1.0:
            self._filtered = f.copy()
        else:
            self._filtered = self._filtered + self._alpha * (f - self._filtered)
        return self._filtered.copy()

    def substitute(self, episode: Episode, reading: SensorReading) -> SensorReading:
        """``reading`` with its foot forces replaced by this source's."""
        forces = self.estimate(episode.backend, reading, episode.goal_ticks)
        return replace(reading, foot_forces_n=forces)


def make_force_source(name: str, backend: ServoBackend | None = None, *,
                      filter_hz: float | None = None, weight_calibration: bool = False,
                      back_emf: bool = True,
                      actuator: ax12.AX12AParams | None = None) -> ForceSource | None:
    """The force source ``name`` for ``backend`` (None for "sensor": no substitution).

    The actuator registers default to the backend's simulator configuration where it has one
    (``backend.config.actuator``), else the AX-12A factory defaults.
    """
    if check_force_source(name) == "sensor":
        return None
    if actuator is None:
        actuator = getattr(getattr(backend, "config", None), "actuator", None)
        if not isinstance(actuator, ax12.AX12AParams):
            actuator = ax12.AX12AParams()
    period = float(getattr(backend, "control_period_s", 0.01)) if backend is not None else 0.01
    src = ForceSource(name, ForceSourceConfig(actuator, filter_hz, weight_calibration, back_emf),
                      period)
    if backend is not None:
        src.check_backend(backend)
    return src


__all__ = ["ESTIMATED_SOURCES", "FORCE_SOURCES", "ForceSource", "ForceSourceConfig",
           "check_force_source", "make_force_source"]
