"""Rendering the env: which modes work here, the camera that follows the robot, real-time pacing.

"rgb_array" is an offscreen camera of the simulators; "human" is PyBullet's GUI window
(``backend="sim"``, a display needed), paced to real time. The robot backends have no camera.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from hexapod_gym.episode.backends import SIM_BACKENDS

__all__ = ["CAMERA_PITCH_DEG", "CAMERA_YAW_OFFSET_DEG", "Pacer", "follow_camera",
           "render_modes_here", "rgb_array"]

#: The camera looks at the robot from this far to the side of its start heading [deg] ...
CAMERA_YAW_OFFSET_DEG = 35.0
#: ... and this far down [deg].
CAMERA_PITCH_DEG = -25.0


def render_modes_here(backend: str = "sim") -> list[str]:
    """The render modes of ``backend`` that work in this process: "rgb_array" on the
    simulators (an offscreen camera), "human" only on PyBullet ("sim") where a GUI window can
    open (on Linux: DISPLAY or WAYLAND_DISPLAY set); none on the robot backends."""
    if backend not in SIM_BACKENDS:
        return []
    headless = sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return ["rgb_array"] if headless or backend != "sim" else ["human", "rgb_array"]


def _target(position_m: np.ndarray) -> list[float]:
    """What the camera looks at: 5 cm below {B}."""
    return [float(position_m[0]), float(position_m[1]), float(position_m[2]) - 0.05]


def rgb_array(backend, backend_name: str, position_m: np.ndarray, distance_m: float,
              start_yaw_rad: float, width: int, height: int) -> np.ndarray:
    """A (height, width, 3) uint8 frame of the robot at ``position_m`` [m] from ``distance_m``
    [m]; RuntimeError on a backend without a camera."""
    if not hasattr(backend, "camera_rgb"):
        raise RuntimeError(f"backend {backend_name!r} has no camera (sim only)")
    return backend.camera_rgb(_target(position_m), distance_m,
                              math.degrees(start_yaw_rad) + CAMERA_YAW_OFFSET_DEG,
                              CAMERA_PITCH_DEG, width, height)


def follow_camera(backend, backend_name: str, position_m: np.ndarray, distance_m: float,
                  start_yaw_rad: float) -> None:
    """Point the GUI window's camera at the robot; RuntimeError without a GUI."""
    if not hasattr(backend, "follow_camera"):
        raise RuntimeError(f"backend {backend_name!r} has no GUI camera (sim only)")
    backend.follow_camera(_target(position_m), distance_m,
                          math.degrees(start_yaw_rad) + CAMERA_YAW_OFFSET_DEG, CAMERA_PITCH_DEG)


class Pacer:
    """Holds a loop to real time: :meth:`wait` returns no earlier than ``period_s`` [s] after
    the previous frame was due (a late frame is not caught up)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self._next: float | None = None

    def wait(self) -> None:
        now = time.perf_counter()
        due = now if self._next is None else self._next
        if due > now:
            time.sleep(due - now)
        self._next = max(due, now) + self.period_s
