"""Quaternions, rotation matrices and ZYX Euler angles: the one place they are written.

Conventions: world z up; quaternions are unit (w, x, y, z) unless the name says ``xyzw``
(PyBullet's order); roll phi, pitch theta, yaw psi [rad] are the ZYX Euler angles,
R = Rz(psi) Ry(theta) Rx(phi), so positive pitch tilts the x axis (nose) down and positive roll
tilts the y axis (left side) up (§5.2.1).

Two roll/pitch variants exist on purpose, and their floats differ in the last bits:

* :func:`rpy_from_wxyz` - the per-step fast path: plain ``math`` on the four components as
  given (no normalisation, no checks). The observation, the sim ground truth and the robot's
  own estimate use it every control period.
* :func:`roll_pitch_from_quaternion` - the checked form: validates and normalises the
  quaternion, then numpy's arctan2/arcsin. The posture controller, the metrics and the
  scenario records use it.

Numpy only.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_from_wxyz(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """Roll, pitch, yaw [rad] of a unit quaternion given as four scalars (fast path).

    phi = atan2(2(wx + yz), 1 - 2(x^2 + y^2)), theta = asin(clip(2(wy - zx), -1, 1)),
    psi = atan2(2(wz + xy), 1 - 2(y^2 + z^2)). The quaternion is used as given: no
    normalisation and no validation.
    """
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def roll_pitch_wxyz(w: float, x: float, y: float, z: float) -> tuple[float, float]:
    """Roll and pitch [rad] of :func:`rpy_from_wxyz` without the yaw (fast path)."""
    return (math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)),
            math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x)))))


def _normalised_wxyz(quaternion_wxyz) -> np.ndarray:
    q = np.asarray(quaternion_wxyz, dtype=float)
    if q.shape != (4,):
        raise ValueError(f"quaternion_wxyz must have shape (4,), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise ValueError(f"quaternion_wxyz contains NaN or inf: {q}")
    norm = float(np.linalg.norm(q))
    if norm < 1e-9:
        raise ValueError("quaternion_wxyz has zero norm")
    return q / norm


def roll_pitch_from_quaternion(quaternion_wxyz: np.ndarray) -> tuple[float, float]:
    """Roll phi and pitch theta [rad] of {B} from its orientation quaternion (w, x, y, z).

    ZYX Euler angles, world z up: phi = atan2(2(wx + yz), 1 - 2(x^2 + y^2)),
    theta = asin(2(wy - zx)). Positive pitch tilts the x axis (nose) down (§5.2.1); positive
    roll tilts the y axis (left side) up. The quaternion is normalised first; raises
    ValueError for a wrong shape, NaN/inf or a zero quaternion.
    """
    w, x, y, z = _normalised_wxyz(quaternion_wxyz)
    roll = float(np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)))
    pitch = float(np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0)))
    return roll, pitch


def matrix_from_quaternion_wxyz(q) -> np.ndarray:
    """Rotation matrix (3, 3) of a (w, x, y, z) quaternion, normalised first (any norm > 0)."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def matrices_from_xyzw(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of n unit xyzw quaternions (n, 4), used as given."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((q.shape[0], 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - z * w)
    r[:, 0, 2] = 2 * (x * z + y * w)
    r[:, 1, 0] = 2 * (x * y + z * w)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - x * w)
    r[:, 2, 0] = 2 * (x * z - y * w)
    r[:, 2, 1] = 2 * (y * z + x * w)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def rotate_xyzw(x: float, y: float, z: float, w: float,
                v: tuple[float, float, float]) -> tuple[float, float, float]:
    """R v for a unit xyzw quaternion given as scalars, v a 3-vector (plain-float fast path).

    Same expressions as :func:`matrices_from_xyzw`, row by row, so the result equals
    ``matrices_from_xyzw(q[None])[0] @ v`` up to the matrix product's summation order.
    """
    vx, vy, vz = v
    r00, r01, r02 = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    r10, r11, r12 = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    r20, r21, r22 = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    return (r00 * vx + r01 * vy + r02 * vz,
            r10 * vx + r11 * vy + r12 * vz,
            r20 * vx + r21 * vy + r22 * vz)
