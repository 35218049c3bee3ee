"""Standing on rocks (§6.2.2): one flat-topped support under each foot, at different heights.

The dissertation's robot stood on artificial rocks whose foot heights differed by up to ~7 cm
(SPEC §4); the exact arrangement is not given. Here each foot of the standing pose gets a square
support whose top height is explicit or drawn from a seeded generator and rescaled so that the
heights span ``span_m``.
"""

from __future__ import annotations

import numpy as np

from hexapod_gym.robot import geometry
from hexapod_gym.terrain.base import DEFAULT_GROUND_FRICTION, Box, Plane, Terrain

#: Side of each support's flat top [m]: room for the foot to move while the legs adjust. Estimate.
SUPPORT_SIZE_M = 0.09
#: Default height span of the supports [m] (SPEC §4: "foot heights span ~7 cm").
DEFAULT_SPAN_M = 0.07


def random_support_heights(seed: int, span_m: float = DEFAULT_SPAN_M) -> np.ndarray:
    """Six support heights [m] (RR..LF) with min 0 and max ``span_m``, from ``seed``."""
    rng = np.random.default_rng(seed)
    h = rng.uniform(0.0, 1.0, geometry.N_LEGS)
    h = (h - h.min()) / (h.max() - h.min())
    return span_m * h


class RockTerrain(Terrain):
    """Six flat-topped supports under the feet of the standing pose, on a flat floor (z = 0).

    ``heights_m``: (6,) top height of each support above the floor [m], leg order RR..LF.
    ``robot_xy_m``, ``robot_yaw_rad``: where the robot's {B} starts (must match the backend's
    ``SimConfig.initial_xy_m`` / ``initial_yaw_rad``).
    """

    def __init__(
        self,
        heights_m: np.ndarray,
        robot_xy_m: tuple[float, float] = (0.0, 0.0),
        robot_yaw_rad: float = 0.0,
        body_height_gait_m: float = geometry.STANDING_BODY_HEIGHT_M,
        support_size_m: float = SUPPORT_SIZE_M,
        friction: float = DEFAULT_GROUND_FRICTION,
    ) -> None:
        h = np.asarray(heights_m, dtype=float)
        if h.shape != (geometry.N_LEGS,) or not np.all(np.isfinite(h)) or h.min() < 0:
            raise ValueError(f"heights_m must be 6 non-negative heights, got {heights_m}")
        self.heights_m = h
        self.support_size_m = support_size_m
        self.friction = friction
        feet = geometry.initial_foot_positions_body(body_height_gait_m)[:, :2]
        c, s = np.cos(robot_yaw_rad), np.sin(robot_yaw_rad)
        self.support_xy_m = np.stack(
            [robot_xy_m[0] + c * feet[:, 0] - s * feet[:, 1],
             robot_xy_m[1] + s * feet[:, 0] + c * feet[:, 1]], axis=1)
        self.yaw_rad = robot_yaw_rad

    @classmethod
    def random(cls, seed: int, span_m: float = DEFAULT_SPAN_M, **kwargs) -> RockTerrain:
        return cls(random_support_heights(seed, span_m), **kwargs)

    def _support_at(self, x_m: float, y_m: float) -> int | None:
        c, s = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        for i, (sx, sy) in enumerate(self.support_xy_m):
            dx, dy = x_m - sx, y_m - sy
            u, v = c * dx + s * dy, -s * dx + c * dy
            if abs(u) <= self.support_size_m / 2 and abs(v) <= self.support_size_m / 2:
                return i
        return None

    def height_at(self, x_m: float, y_m: float) -> float:
        i = self._support_at(x_m, y_m)
        return 0.0 if i is None else float(self.heights_m[i])

    def bodies(self) -> list[Plane | Box]:
        """The floor, then one box per support higher than the floor, turned by the robot's yaw."""
        out: list[Plane | Box] = [Plane(0.0)]
        half_side = self.support_size_m / 2
        for (x, y), h in zip(self.support_xy_m, self.heights_m):
            if h <= 0.0:
                continue
            out.append(Box((half_side, half_side, h / 2), (x, y, h / 2), self.yaw_rad,
                           (0.5, 0.45, 0.4, 1.0)))
        return out
