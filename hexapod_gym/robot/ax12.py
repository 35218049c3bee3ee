"""Dynamixel AX-12A actuator model: the compliance controller and the DC motor behind it.

Pure numpy, vectorised over servos; the PyBullet backend applies its output as explicit joint
torque every physics step. Sources: ROBOTIS AX-12A e-manual and ``reference/platform.md``;
the numbers that ROBOTIS does not publish are marked as estimates.

The AX-12A has no PID (§4.1.1 of the dissertation). Its firmware drives the motor with a duty
that depends on the position error ``e = goal - present`` [ticks] only:

* ``|e| <= margin``: no drive (compliance margin, default 1 tick);
* beyond the margin the duty jumps to ``punch`` (default 32/1023) and rises linearly to the
  torque limit over ``slope`` ticks (compliance slope, default 32);
* the torque limit (register 34, default 1023 = 100 %) caps the duty.

The motor is a DC motor behind a 254:1 gear, so the output torque is

    tau = tau_stall(V) * (duty * sgn(e) - omega / omega_0(V))

which is the torque-speed line (stall 1.5 N m and no-load 6.18 rad/s at 12 V, linear in the
supply voltage) at full duty, and back-EMF braking when the drive is off. Torque, duty and speed
here are in the servo's own tick direction; the joint-space sign is applied by the backend.

A non-zero moving speed (register 32) makes the servo's internal setpoint slew towards the goal
at that speed instead of jumping (:func:`slew_setpoint`); 0 means no limit (the default).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: AX-12A stall torque at 12 V [N m] (ROBOTIS e-manual).
STALL_TORQUE_12V_NM = 1.5
#: AX-12A no-load speed at 12 V [rad/s]: 59 rpm (ROBOTIS e-manual).
NO_LOAD_SPEED_12V_RAD_S = 59.0 * 2.0 * np.pi / 60.0
#: One tick of the moving-speed register [rad/s]: 0.111 rpm (ROBOTIS e-manual).
MOVING_SPEED_UNIT_RAD_S = 0.111 * 2.0 * np.pi / 60.0
#: Largest standard deviation of a servo's zero error (its potentiometer's centre against the
#: kinematic model's joint zero) a simulated robot accepts [ticks]: 16 ticks is 4.7 deg (0.29
#: deg/tick, ROBOTIS e-manual), a mis-assembled horn rather than a spread between units.
MAX_ZERO_ERROR_STD_TICKS = 16.0
#: Ticks per radian of the position registers (1023 ticks over 300 deg, SPEC §2).
TICKS_PER_RAD = 1023.0 / np.deg2rad(300.0)


@dataclass(frozen=True)
class AX12AParams:
    """Registers and physical parameters of the AX-12A model (factory defaults)."""

    #: Supply voltage [V]: a 3S LiPo, 11.1 V nominal (SPEC §2 scales the 12 V figures to it).
    supply_voltage_v: float = 11.1
    #: Compliance margin [ticks], registers 26/27, default 1 (ROBOTIS e-manual).
    compliance_margin_ticks: float = 1.0
    #: Compliance slope [ticks], registers 28/29, default 32 (ROBOTIS e-manual).
    compliance_slope_ticks: float = 32.0
    #: Punch (minimum drive past the margin) [0..1023], register 48, default 32 (e-manual).
    punch: float = 32.0
    #: Torque limit [0..1023], register 34, default 1023 = 100 % (ROBOTIS e-manual).
    torque_limit: float = 1023.0
    #: Moving speed [0..1023, x 0.111 rpm], register 32, 0 = no speed control (e-manual).
    moving_speed: float = 0.0
    #: Coulomb friction of the gear train at the output [N m]. Estimate (2 % of stall): no
    #: AX-12A identification data is public (``reference/platform.md``).
    coulomb_friction_nm: float = 0.03
    #: Viscous friction at the output beyond back-EMF [N m s/rad]. Estimate.
    viscous_friction_nm_s: float = 0.0
    #: Gear-train friction per N m of motor torque [-] (load-dependent friction, as identified
    #: for Dynamixel MX servos by the BAM actuator models, Duclusaud et al. 2024). 0 = none, the
    #: default: no AX-12A value is published. A plant hypothesis / calibration knob.
    load_friction_ratio: float = 0.0
    #: Time constant of the servo's first-order response to a new goal [s]: the internal
    #: setpoint approaches the goal as 1 - exp(-t / tau). 0 = immediate, the default. ROBOTIS
    #: does not publish the firmware's response; platform.md reports 17-50 ms
    #: command-to-motion latency. A plant hypothesis / calibration knob.
    setpoint_time_constant_s: float = 0.0
    #: Gear-train backlash [ticks]: the free play between the motor and the output shaft (the
    #: potentiometer reads the output). 0 = none, the default: ROBOTIS publishes no AX-12A
    #: figure. A plant hypothesis (issue 29: the flat walk's roll / pitch are 3-6x smoother
    #: in the simulator than on the robot); :func:`hexapod_gym.core.servo.servo_drive` has the
    #: model.
    backlash_ticks: float = 0.0

    def __post_init__(self) -> None:
        checks = {
            "supply_voltage_v": self.supply_voltage_v > 0,
            "compliance_margin_ticks": 0 <= self.compliance_margin_ticks <= 255,
            "compliance_slope_ticks": 1 <= self.compliance_slope_ticks <= 254,
            "punch": 0 <= self.punch <= 1023,
            "torque_limit": 0 <= self.torque_limit <= 1023,
            "moving_speed": 0 <= self.moving_speed <= 1023,
            "coulomb_friction_nm": self.coulomb_friction_nm >= 0,
            "viscous_friction_nm_s": self.viscous_friction_nm_s >= 0,
            "load_friction_ratio": 0 <= self.load_friction_ratio < 1,
            "setpoint_time_constant_s": 0 <= self.setpoint_time_constant_s <= 1,
            "backlash_ticks": 0 <= self.backlash_ticks <= 20,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"AX12AParams out of range: {', '.join(bad)} ({self})")

    @cached_property
    def punch_duty(self) -> float:
        """Duty just past the margin: punch, capped by the torque limit."""
        return min(self.punch, self.torque_limit) / 1023.0

    @cached_property
    def ramp_duty(self) -> float:
        """Duty added over the compliance slope, up to the torque limit."""
        return self.torque_limit / 1023.0 - self.punch_duty

    @cached_property
    def inverse_slope(self) -> float:
        return 1.0 / self.compliance_slope_ticks

    @cached_property
    def speed_damping(self) -> float:
        """Torque lost per rad/s of output speed [N m s/rad]: back-EMF + viscous friction."""
        return self.stall_torque_nm / self.no_load_speed_rad_s + self.viscous_friction_nm_s

    @property
    def stall_torque_nm(self) -> float:
        """Stall torque at the supply voltage [N m] (linear in voltage, platform.md)."""
        return STALL_TORQUE_12V_NM * self.supply_voltage_v / 12.0

    @property
    def no_load_speed_rad_s(self) -> float:
        """No-load speed at the supply voltage [rad/s] (linear in voltage, platform.md)."""
        return NO_LOAD_SPEED_12V_RAD_S * self.supply_voltage_v / 12.0

    @property
    def moving_speed_rad_s(self) -> float:
        """Speed limit of the internal setpoint [rad/s]; inf when the register is 0."""
        return np.inf if self.moving_speed == 0 else self.moving_speed * MOVING_SPEED_UNIT_RAD_S


def compliance_duty(error_ticks: np.ndarray, params: AX12AParams) -> np.ndarray:
    """Signed motor duty in [-1, 1] for position errors ``goal - present`` [ticks]."""
    e = np.asarray(error_ticks, dtype=float)
    beyond = np.abs(e) - params.compliance_margin_ticks
    ramp = params.punch_duty + params.ramp_duty * np.minimum(
        beyond * params.inverse_slope, 1.0
    )
    return np.where(beyond > 0.0, np.copysign(ramp, e), 0.0)


def motor_torque_nm(
    duty: np.ndarray, speed_rad_s: np.ndarray, params: AX12AParams
) -> np.ndarray:
    """Output torque [N m] of the geared DC motor at a duty and output speed (tick direction).

    ``tau_stall * (duty - omega/omega_0)`` minus viscous friction; Coulomb friction is applied
    separately by the backend (as an implicit velocity constraint, which does not chatter).
    """
    w = np.asarray(speed_rad_s, dtype=float)
    return params.stall_torque_nm * np.asarray(duty, dtype=float) - params.speed_damping * w


def servo_torque_nm(
    setpoint_ticks: np.ndarray,
    present_ticks: np.ndarray,
    speed_rad_s: np.ndarray,
    params: AX12AParams,
) -> np.ndarray:
    """Output torque [N m] in the tick direction of servos at ``present_ticks``.

    ``present_ticks`` is the servo's own (integer) potentiometer reading; ``setpoint_ticks`` the
    goal (or the slewed setpoint when a moving speed is set); ``speed_rad_s`` the output speed in
    the tick direction.
    """
    duty = compliance_duty(np.asarray(setpoint_ticks, float) - present_ticks, params)
    return motor_torque_nm(duty, speed_rad_s, params)


def slew_setpoint(
    setpoint_ticks: np.ndarray, goal_ticks: np.ndarray, dt_s: float, params: AX12AParams
) -> np.ndarray:
    """Move the internal setpoint towards the goal: a first-order response with
    ``setpoint_time_constant_s`` (if > 0), at most at the moving speed (register 32, if set)."""
    goal = np.asarray(goal_ticks, dtype=float)
    if params.moving_speed == 0 and params.setpoint_time_constant_s == 0:
        return goal
    s = np.asarray(setpoint_ticks, dtype=float)
    target = goal
    if params.setpoint_time_constant_s > 0:
        target = s + (goal - s) * -np.expm1(-dt_s / params.setpoint_time_constant_s)
    if params.moving_speed == 0:
        return target
    step = params.moving_speed_rad_s * TICKS_PER_RAD * dt_s
    return s + np.clip(target - s, -step, step)


class ServoTorque:
    """:func:`servo_torque_nm` (and :func:`slew_setpoint`'s pass-through case) for a fixed number
    of servos, with the parameters hoisted and the buffers preallocated: the physics step's
    fast path.

    The same ufuncs in the same order on the same operands (``a + b`` and ``b + a``, ``a * b``
    and ``b * a`` round alike), so the torques are the same floats as
    ``servo_torque_nm(setpoint, present, speed, params)``; ``tests/robot`` pins it. The returned
    array is a buffer that the next call overwrites.
    """

    def __init__(self, params: AX12AParams, n: int) -> None:
        self.params = params
        self._margin = float(params.compliance_margin_ticks)
        self._punch = float(params.punch_duty)
        self._ramp = float(params.ramp_duty)
        self._inv_slope = float(params.inverse_slope)
        self._stall = float(params.stall_torque_nm)
        self._damping = float(params.speed_damping)
        self._e = np.empty(n)
        self._beyond = np.empty(n)
        self._duty = np.empty(n)
        self._off = np.empty(n, dtype=bool)
        self._tau = np.empty(n)
        self._tmp = np.empty(n)
        # tau_stall * duty(e) for the integer errors -span..span (the duty formula of __call__
        # on those errors, so the same floats); beyond them the drive is saturated at
        # +-(punch + ramp) (|e| - margin >= slope + 2 gives min(., 1) = 1 exactly), which the
        # table's ends hold, so a clipped lookup serves every integer error.
        self._span = int(np.ceil(self._margin + params.compliance_slope_ticks)) + 2
        e = np.arange(-self._span, self._span + 1, dtype=float)
        zero = np.zeros_like(e)
        self._table = self.__call__(e, zero, zero, _n=e.size).copy()
        self._idx = np.empty(n, dtype=np.intp)

    def __call__(self, setpoint_ticks: np.ndarray, present_ticks: np.ndarray,
                 speed_rad_s: np.ndarray, _n: int | None = None) -> np.ndarray:
        """Output torque [N m] (tick direction); all arguments float64 arrays of length n."""
        if _n is None:
            e, beyond, duty, off, tau, tmp = (self._e, self._beyond, self._duty, self._off,
                                              self._tau, self._tmp)
        else:  # building the table: fresh buffers of that length
            e, beyond, duty, tau, tmp = (np.empty(_n) for _ in range(5))
            off = np.empty(_n, dtype=bool)
        np.subtract(setpoint_ticks, present_ticks, out=e)
        # compliance_duty: beyond = |e| - margin; ramp = punch + ramp * min(beyond / slope, 1)
        np.abs(e, out=beyond)
        beyond -= self._margin
        np.multiply(beyond, self._inv_slope, out=duty)
        np.minimum(duty, 1.0, out=duty)
        duty *= self._ramp
        duty += self._punch
        np.copysign(duty, e, out=duty)
        # np.where(beyond > 0, ramp, 0.0): +0.0 where the drive is off (not beyond > 0, NaN too)
        np.greater(beyond, 0.0, out=off)
        np.logical_not(off, out=off)
        np.copyto(duty, 0.0, where=off)
        # motor_torque_nm: tau_stall * duty - damping * omega
        np.multiply(duty, self._stall, out=tau)
        np.multiply(speed_rad_s, self._damping, out=tmp)
        tau -= tmp
        return tau

    def integer_error(self, setpoint_ticks: np.ndarray, present_ticks: np.ndarray,
                      speed_rad_s: np.ndarray) -> np.ndarray:
        """:meth:`__call__` for whole-tick setpoints and readings (any integer error): the
        static torque from the table, then the speed term; the same floats."""
        e, idx, tau, tmp = self._e, self._idx, self._tau, self._tmp
        np.subtract(setpoint_ticks, present_ticks, out=e)
        e += self._span
        np.copyto(idx, e, casting="unsafe")
        self._table.take(idx, mode="clip", out=tau)  # the method: no np.take wrapper
        np.multiply(speed_rad_s, self._damping, out=tmp)
        tau -= tmp
        return tau


# ------------------------------------------------------------------ present load (reg. 40-41)
#: Full scale of the Present Load magnitude (register 40-41, bits 0-9): 1023 = 100 % of the
#: maximum drive (ROBOTIS AX-12A e-manual; ``reference/protocols.md``: "0..1023 x 0.1 %").
PRESENT_LOAD_FULL_SCALE = 1023
#: Direction bit of Present Load (bit 10): set = clockwise drive, i.e. towards decreasing
#: position ticks (ROBOTIS e-manual: CW = lower goal positions).
PRESENT_LOAD_DIRECTION_BIT = 0x400


def encode_present_load(duty: np.ndarray) -> np.ndarray:
    """Raw Present Load register words (int64, 0..2047) of signed drives ``duty`` in [-1, 1].

    The AX-12A reports as its load the drive its compliance law puts on the motor: ROBOTIS
    describes Present Load as an approximation of the drive's magnitude and direction, not a
    torque measurement (so §8.3.2's "joint current feedback" is, on an AX-12A, this drive). It
    is a magnitude in 1/1023 steps (bits 0-9, rounded, capped at 1023) and the
    direction in bit 10 (set for a drive towards decreasing ticks). Zero drive reads 0.
    """
    d = np.asarray(duty, dtype=float)
    if not np.all(np.isfinite(d)):
        raise ValueError(f"duty contains NaN or inf: {d}")
    mag = np.minimum(np.rint(np.abs(d) * PRESENT_LOAD_FULL_SCALE), PRESENT_LOAD_FULL_SCALE)
    mag = mag.astype(np.int64)
    return np.where((d < 0) & (mag > 0), mag | PRESENT_LOAD_DIRECTION_BIT, mag)


def decode_present_load(raw: np.ndarray) -> np.ndarray:
    """Signed load fraction in [-1, 1] (tick direction) of raw Present Load words 0..2047.

    The vectorised :func:`hexapod_gym.real.dynamixel_protocol.decode_load` (bit 10 set ->
    negative). Raises ValueError for words outside 0..2047.
    """
    r = np.asarray(raw, dtype=np.int64)
    if np.any((r < 0) | (r > 2047)):
        raise ValueError(f"Present Load words must be in 0..2047, got {r}")
    mag = (r & 0x3FF) / float(PRESENT_LOAD_FULL_SCALE)
    return np.where(r & PRESENT_LOAD_DIRECTION_BIT, -mag, mag)


def present_load(error_ticks: np.ndarray, params: AX12AParams) -> np.ndarray:
    """What the servo's Present Load register reads, as a signed fraction in [-1, 1], for
    position errors ``setpoint - present`` [ticks]: the compliance-law drive
    (:func:`compliance_duty`: 0 inside the compliance margin, the dead band; punch then the
    slope beyond it; capped by the torque limit), quantised to 1/1023 with its direction bit."""
    return decode_present_load(encode_present_load(compliance_duty(error_ticks, params)))
