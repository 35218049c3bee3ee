"""Slopes and steps: the robot starts at the origin on flat ground (or on the top) and walks +x.

* :class:`SlopeTerrain` ``up``: flat to ``start_x_m``, then a ramp rising at ``angle_deg`` over
  ``length_m``, then a flat top; ``down``: the same descending (the robot starts on the top);
  ``side``: the whole ground tilted about the x axis (rising to +y), so the robot walks along
  the fall line's normal with its body rolled. Built as a heightfield (planar patches meet on
  grid lines, so the triangulated surface is exact).
* :class:`StepTerrain` ``up``: a box of ``height_m`` whose edge is at ``start_x_m``; ``down``:
  the robot starts on the box and steps off its edge. A plane at z = 0 is the ground.
"""

from __future__ import annotations

import math

import numpy as np

from hexapod_gym.terrain.base import DEFAULT_GROUND_FRICTION, Box, Plane, Terrain
from hexapod_gym.terrain.heightfield import (
    DEFAULT_SPACING_M,
    DEFAULT_X_RANGE_M,
    DEFAULT_Y_RANGE_M,
    HeightfieldTerrain,
    grid_axes,
)

SLOPE_DIRECTIONS = ("up", "down", "side")
STEP_DIRECTIONS = ("up", "down")
#: Defaults: where the ramp or step edge begins [m] (the standing front feet reach 0.22 m
#: ahead of {B}, Appendix C, so 0.3 m leaves them on the flat), the ramp length [m].
DEFAULT_START_X_M = 0.3
DEFAULT_RAMP_LENGTH_M = 1.0
#: Largest slope accepted [deg]: beyond it the ground friction (0.8) cannot hold a foot.
MAX_SLOPE_DEG = 35.0


def slope_heights(angle_deg: float, direction: str, start_x_m: float = DEFAULT_START_X_M,
                  length_m: float = DEFAULT_RAMP_LENGTH_M,
                  spacing_m: float = DEFAULT_SPACING_M) -> np.ndarray:
    """The slope's height grid [m] over the default heightfield extent (module docstring)."""
    if direction not in SLOPE_DIRECTIONS:
        raise ValueError(f"slope direction must be one of {SLOPE_DIRECTIONS}, got {direction!r}")
    if not 0 <= angle_deg <= MAX_SLOPE_DEG:
        raise ValueError(f"slope angle_deg must be in 0..{MAX_SLOPE_DEG}, got {angle_deg}")
    if not length_m > 0:
        raise ValueError(f"ramp length_m must be > 0, got {length_m}")
    xs, ys = grid_axes(DEFAULT_X_RANGE_M, DEFAULT_Y_RANGE_M, spacing_m)
    grade = math.tan(math.radians(angle_deg))
    if direction == "side":
        return np.broadcast_to(grade * ys[None, :], (xs.size, ys.size)).copy()
    rise = grade * np.clip(xs - start_x_m, 0.0, length_m)
    if direction == "down":
        rise = grade * length_m - rise
    return np.broadcast_to(rise[:, None], (xs.size, ys.size)).copy()


class SlopeTerrain(HeightfieldTerrain):
    """A ramp up or down, or a sideways tilted ground (module docstring); ``angle_deg`` [deg]."""

    def __init__(self, angle_deg: float, direction: str = "up",
                 start_x_m: float = DEFAULT_START_X_M, length_m: float = DEFAULT_RAMP_LENGTH_M,
                 friction: float = DEFAULT_GROUND_FRICTION) -> None:
        super().__init__(slope_heights(angle_deg, direction, start_x_m, length_m),
                         DEFAULT_SPACING_M, (DEFAULT_X_RANGE_M[0], DEFAULT_Y_RANGE_M[0]),
                         friction)
        self.angle_deg = float(angle_deg)
        self.direction = direction


class StepTerrain(Terrain):
    """One step of ``height_m`` [m] up or down at ``start_x_m`` [m] (module docstring)."""

    #: Extent of the step's box [m]: its far side and its width.
    LENGTH_M = 3.0
    WIDTH_M = 3.0

    def __init__(self, height_m: float, direction: str = "up",
                 start_x_m: float = DEFAULT_START_X_M,
                 friction: float = DEFAULT_GROUND_FRICTION) -> None:
        if direction not in STEP_DIRECTIONS:
            raise ValueError(f"step direction must be one of {STEP_DIRECTIONS}, got {direction!r}")
        if not (math.isfinite(height_m) and height_m > 0):
            raise ValueError(f"step height_m must be > 0, got {height_m}")
        self.height_m = float(height_m)
        self.direction = direction
        self.start_x_m = float(start_x_m)
        self.friction = friction
        if direction == "up":
            self._x_lo, self._x_hi = self.start_x_m, self.start_x_m + self.LENGTH_M
        else:
            self._x_lo, self._x_hi = self.start_x_m - self.LENGTH_M, self.start_x_m

    def bodies(self) -> list[Plane | Box]:
        half = ((self._x_hi - self._x_lo) / 2, self.WIDTH_M / 2, self.height_m / 2)
        centre = ((self._x_hi + self._x_lo) / 2, 0.0, self.height_m / 2)
        return [Plane(0.0), Box(half, centre, 0.0, (0.55, 0.5, 0.45, 1.0))]

    def height_at(self, x_m: float, y_m: float) -> float:
        on = self._x_lo <= x_m <= self._x_hi and abs(y_m) <= self.WIDTH_M / 2
        return self.height_m if on else 0.0

    def height_grid(self) -> tuple[np.ndarray, float]:
        """``height_at`` at 1 cm over 1.2 m x 1.2 m around the edge [m] (roughness figures)."""
        xs = self.start_x_m + np.arange(-0.6, 0.6 + 1e-9, 0.01)
        ys = np.arange(-0.6, 0.6 + 1e-9, 0.01)
        return np.array([[self.height_at(float(x), float(y)) for y in ys] for x in xs]), 0.01
