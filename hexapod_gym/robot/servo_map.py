"""Joint angles <-> AX-12A ticks with the dissertation's offsets and signs (numpy, no PyBullet).

    ticks = 512 + round(sign * (q - offset) * 1023 / 300 deg)        (SPEC §2, Appendix C)

``sign`` is -1 for right legs, +1 for left legs; ``offset`` is 0 (coxa), 13.09 deg (femur),
-57.6 deg (tibia). Arrays hold the 18 servos leg-major (see :mod:`hexapod_gym.robot.geometry`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hexapod_gym.robot import geometry

_SIGN = geometry.servo_side_sign()
_OFFSET = geometry.servo_offsets_rad()


class TickResult(NamedTuple):
    """goal_ticks: (18,) int64 in 0..1023; in_range: (18,) bool, False where clipped."""

    goal_ticks: np.ndarray
    in_range: np.ndarray


def radians_to_ticks_float(joint_angles_rad: np.ndarray) -> np.ndarray:
    """Continuous (unrounded, unclipped) tick value of each servo, shape (..., 18)."""
    q = _flat18(joint_angles_rad, "joint_angles_rad")
    return geometry.CENTER_TICK + _SIGN * (q - _OFFSET) * geometry.TICKS_PER_RAD


def radians_to_ticks(joint_angles_rad: np.ndarray) -> TickResult:
    """Round joint angles (..., 18) or (..., 6, 3) [rad] to goal ticks, clipped to 0..1023.

    Out-of-range angles are clipped and reported in ``in_range`` (never wrapped).
    """
    t = np.rint(radians_to_ticks_float(joint_angles_rad))
    in_range = (t >= geometry.MIN_TICK) & (t <= geometry.MAX_TICK)
    return TickResult(np.clip(t, geometry.MIN_TICK, geometry.MAX_TICK).astype(np.int64), in_range)


def ticks_to_radians(ticks: np.ndarray) -> np.ndarray:
    """Joint angles [rad], shape (..., 18), of tick values (..., 18) (int or float)."""
    t = np.asarray(ticks, dtype=float)
    if t.shape[-1:] != (geometry.N_SERVOS,):
        raise ValueError(f"ticks must have shape (..., 18), got {t.shape}")
    if not np.isfinite(t).all():
        raise ValueError("ticks contain NaN or inf")
    return _OFFSET + (t - geometry.CENTER_TICK) / (_SIGN * geometry.TICKS_PER_RAD)


#: Mechanical range of each joint of a PhantomX MK-II leg [deg], in this package's joint
#: convention (hexapod_ros: coxa yaw, femur ``qf``, tibia ``qt``; same for every leg); None: the
#: servo's own range bounds that side.
#: Source: hase111111/phantomx-leg-display (GitHub), ``phantom_cross/hexapod_param.py``, the
#: PhantomX Mk-2 ranges theta1 -81..81, theta2 -105..99, theta3 -145..25.5 deg, in a leg-plane
#: convention (x out, z up, theta3 = 0 with the tibia in line with the femur) whose forward
#: kinematics equal :func:`hexapod_gym.robot.kinematics.leg_plane_positions` with
#: ``qf = -theta2`` and ``qt = -theta3 - 90 deg`` (tested). The dissertation gives no ranges.
#: The tibia's fold side (theta3 = -145, qt = 55 deg) is *not* used: the classical controller
#: folds the tibia to 62 deg crossing Table E.1 (§7.4.2), and stopped at 55 deg the forward walk
#: fails the dissertation's Table E.1 criteria that the real robot met (the tilts:
#: docs/results.md, "Reproducing the dissertation") - the source's figure (or its convention
#: on that side) contradicts the dissertation's own experiment, which has the final word.
#: Legs folding through each other or the body are stopped by the model's self-collision.
MECHANICAL_RANGE_DEG: dict[str, tuple[float | None, float | None]] = {
    "coxa": (-81.0, 81.0),
    "femur": (-99.0, 105.0),
    "tibia": (-115.5, None),
}


def servo_range_rad() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint angle of each servo's 0..1023 tick range [rad], (18,) each."""
    a = ticks_to_radians(np.full(geometry.N_SERVOS, float(geometry.MIN_TICK)))
    b = ticks_to_radians(np.full(geometry.N_SERVOS, float(geometry.MAX_TICK)))
    return np.minimum(a, b), np.maximum(a, b)


def joint_limits_rad() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper joint angle of each servo [rad], (18,) each: the mechanical range of
    the joint (:data:`MECHANICAL_RANGE_DEG`) within the servo's tick range."""
    lo, hi = servo_range_rad()
    mech = np.deg2rad(np.array([[np.nan if v is None else v for v in MECHANICAL_RANGE_DEG[j]]
                                for j in geometry.JOINT_NAMES]))
    mech_lo = np.tile(mech[:, 0], geometry.N_LEGS)
    mech_hi = np.tile(mech[:, 1], geometry.N_LEGS)
    return (np.where(np.isnan(mech_lo), lo, np.maximum(lo, mech_lo)),
            np.where(np.isnan(mech_hi), hi, np.minimum(hi, mech_hi)))


def validate_ticks(ticks: np.ndarray, name: str = "goal_ticks") -> np.ndarray:
    """Check an (18,) vector of servo ticks and return it as int64.

    Raises ValueError naming the problem: wrong shape, NaN/inf, non-integer values, or ticks
    outside 0..1023.
    """
    a = np.asarray(ticks)
    if a.shape != (geometry.N_SERVOS,):
        raise ValueError(f"{name} must have shape (18,), got {a.shape}")
    if a.dtype.kind not in "iuf":
        raise ValueError(f"{name} must be numeric, got dtype {a.dtype}")
    if a.dtype.kind == "f":
        if not np.all(np.isfinite(a)):
            bad = [geometry.SERVO_NAMES[i] for i in np.flatnonzero(~np.isfinite(a))]
            raise ValueError(f"{name} contains NaN or inf for servos {bad}")
        if not np.all(a == np.rint(a)):
            raise ValueError(f"{name} must be whole ticks, got {a}")
    out_of_range = (a < geometry.MIN_TICK) | (a > geometry.MAX_TICK)
    if np.any(out_of_range):
        bad = {geometry.SERVO_NAMES[i]: int(a[i]) for i in np.flatnonzero(out_of_range)}
        raise ValueError(f"{name} outside 0..1023: {bad}")
    return a.astype(np.int64)


def _flat18(x: np.ndarray, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.shape[-2:] == (geometry.N_LEGS, 3):
        a = a.reshape(a.shape[:-2] + (geometry.N_SERVOS,))
    if a.shape[-1:] != (geometry.N_SERVOS,):
        raise ValueError(f"{name} must have shape (..., 18) or (..., 6, 3), got {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} contains NaN or inf")
    return a
