"""The dissertation's uneven terrain: a 10 x 10 block field in a flat platform (Appendix E-2).

Geometry (Appendix E-2, SPEC §4): 100 square blocks of 7.5 cm with heights in whole cm (Table E.1
or seeded random), set in a 16 mm deep cavity (6 mm plywood + 10 mm polystyrene frame) in the
middle of a 2.4 m x 1.2 m platform. A block's top is ``height - 1.6 cm`` relative to the platform
surface, which is the world's z = 0. The platform's long side is the world x axis; Table E.1's row
index runs along +x (row 1 is met first when walking forward from the -x end) and its column
index along -y (column 1 on the left, +y, side). The dissertation does not say how the table is
oriented on the platform; this choice is ours.

Random fields follow the same method: heights ~ N(4 cm, 1.8 cm), rounded to whole cm and clipped
to 0..8 cm, from a seeded generator.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hexapod_gym.terrain.base import DEFAULT_GROUND_FRICTION, BoxCompound, Plane, Terrain
from hexapod_gym.terrain.compliance import spx45_contact

#: Table E.1 [cm]: row i, column j.
TABLE_E1_CM = np.array(
    [
        [3, 7, 4, 3, 6, 4, 5, 6, 8, 5],
        [3, 4, 5, 5, 4, 5, 5, 5, 1, 6],
        [6, 7, 5, 8, 4, 4, 5, 2, 6, 5],
        [4, 7, 4, 4, 3, 3, 6, 2, 5, 6],
        [7, 3, 2, 2, 3, 4, 6, 5, 2, 0],
        [4, 2, 2, 3, 6, 2, 2, 3, 6, 3],
        [7, 6, 5, 5, 3, 3, 4, 2, 2, 3],
        [0, 3, 0, 6, 4, 8, 4, 4, 1, 4],
        [5, 4, 2, 3, 2, 7, 3, 2, 2, 6],
        [5, 3, 1, 4, 5, 6, 2, 6, 5, 3],
    ],
    dtype=float,
)

BLOCK_SIZE_M = 0.075  # Appendix E-2
FRAME_DEPTH_M = 0.016  # 6 mm plywood + 10 mm polystyrene (Appendix E-2)
BASE_THICKNESS_M = 0.006  # bottom plywood sheet (Appendix E-2)
PLATFORM_SIZE_M = (2.4, 1.2)  # Appendix E-2
#: Random block fields: N(mu, sigma) in cm, rounded, clipped to 0..8 cm (Appendix E-2).
RANDOM_MEAN_CM, RANDOM_STD_CM, MAX_HEIGHT_CM = 4.0, 1.8, 8.0


#: Block materials of the named fields: "foam" is the dissertation's SPX 45 (Appendix E-2,
#: :mod:`hexapod_gym.terrain.compliance`), the default; "rigid" the boxes of the earlier results.
BLOCK_MATERIALS = ("foam", "rigid")
DEFAULT_BLOCK_MATERIAL = "foam"


def block_contact(material: str) -> dict[str, float]:
    """The :class:`BlockField` contact keyword arguments of a block ``material`` (one of
    :data:`BLOCK_MATERIALS`): foam -> SPX 45's stiffness and damping, rigid -> none."""
    if material == "foam":
        return spx45_contact()
    if material == "rigid":
        return {}
    raise ValueError(f"block material must be one of {BLOCK_MATERIALS}, got {material!r}")


def with_block_material(material: str | None, kwargs: dict) -> dict:
    """``kwargs`` with the contact of ``material``; explicit contact keywords win when no
    material is named (None), and naming both is an error."""
    explicit = {"contact_stiffness_n_m", "contact_damping_n_s_m"} & kwargs.keys()
    if explicit:
        if material is not None:
            raise ValueError(f"give a block material ({material!r}) or contact keywords "
                             f"({sorted(explicit)}), not both")
        return kwargs
    return {**kwargs, **block_contact(DEFAULT_BLOCK_MATERIAL if material is None else material)}


def random_heights_cm(seed: int, shape: tuple[int, int] = (10, 10)) -> np.ndarray:
    """A random block field made the Appendix E-2 way, reproducible from ``seed``."""
    rng = np.random.default_rng(seed)
    return np.clip(np.rint(rng.normal(RANDOM_MEAN_CM, RANDOM_STD_CM, shape)), 0.0, MAX_HEIGHT_CM)


class BlockField(Terrain):
    """The 2.4 m x 1.2 m platform with a block field in its centre.

    ``heights_cm``: (rows, cols) block heights [cm]; rows along +x, columns along -y.
    ``center_xy_m``: world position of the field's centre (default: the platform's centre).
    ``block_size_m``: side of each square block [m] (default Appendix E-2's 7.5 cm; the terrain
    ladder scales it with the robot's leg length).
    ``contact_stiffness_n_m``, ``contact_damping_n_s_m``: a compliant block surface (foam),
    PyBullet's ``changeDynamics(contactStiffness, contactDamping)`` on the blocks only
    (:mod:`hexapod_gym.terrain.compliance`); None: rigid blocks. The constructor takes them as
    given (default rigid); the named fields (:meth:`table_e1`, :meth:`random`, :meth:`from_csv`,
    the ladder's) take a ``material`` instead, foam by default (:data:`BLOCK_MATERIALS`).
    """

    def __init__(
        self,
        heights_cm: np.ndarray | None = None,
        center_xy_m: tuple[float, float] = (0.0, 0.0),
        friction: float = DEFAULT_GROUND_FRICTION,
        block_size_m: float = BLOCK_SIZE_M,
        contact_stiffness_n_m: float | None = None,
        contact_damping_n_s_m: float | None = None,
    ) -> None:
        h = TABLE_E1_CM if heights_cm is None else np.asarray(heights_cm, dtype=float)
        if h.ndim != 2 or not np.all(np.isfinite(h)) or h.min() < 0:
            raise ValueError(f"heights_cm must be a 2-D array of non-negative heights, got {h}")
        rows, cols = h.shape
        if not (np.isfinite(block_size_m) and block_size_m > 0):
            raise ValueError(f"block_size_m must be > 0, got {block_size_m}")
        if rows * block_size_m > PLATFORM_SIZE_M[0] or cols * block_size_m > PLATFORM_SIZE_M[1]:
            raise ValueError(f"a {rows} x {cols} field does not fit the platform")
        if (contact_stiffness_n_m is None) != (contact_damping_n_s_m is None):
            raise ValueError("contact_stiffness_n_m and contact_damping_n_s_m go together "
                             f"(got {contact_stiffness_n_m}, {contact_damping_n_s_m})")
        if contact_stiffness_n_m is not None and not (
                contact_stiffness_n_m > 0 and contact_damping_n_s_m >= 0):
            raise ValueError(f"contact_stiffness_n_m must be > 0 and contact_damping_n_s_m >= 0, "
                             f"got {contact_stiffness_n_m}, {contact_damping_n_s_m}")
        self.heights_cm = h
        self.center_xy_m = center_xy_m
        self.friction = friction
        self.block_size_m = float(block_size_m)
        self.contact_stiffness_n_m = contact_stiffness_n_m
        self.contact_damping_n_s_m = contact_damping_n_s_m
        self.field_size_m = (rows * self.block_size_m, cols * self.block_size_m)

    @classmethod
    def table_e1(cls, variant: str = "original", material: str | None = None,
                 **kwargs) -> BlockField:
        """The dissertation's field (Table E.1), or a variant of it with the same height
        statistics: "mirrored" (left-right), "reversed" (front-back), "transposed" (rows and
        columns swapped). material: "foam" (default, Appendix E-2's SPX 45) or "rigid"."""
        grids = {"original": TABLE_E1_CM, "mirrored": TABLE_E1_CM[:, ::-1],
                 "reversed": TABLE_E1_CM[::-1, :], "transposed": TABLE_E1_CM.T}
        if variant not in grids:
            raise ValueError(f"Table E.1 variant must be one of {sorted(grids)}, got {variant!r}")
        return cls(np.ascontiguousarray(grids[variant]), **with_block_material(material, kwargs))

    @classmethod
    def from_csv(cls, path: str | Path, material: str | None = None, **kwargs) -> BlockField:
        """A measured or designed field: a CSV grid of block heights [cm] in the dissertation's
        convention (top = height - 1.6 cm above the platform), rows along +x. material: "foam"
        (default) or "rigid"."""
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"no block field file {p}")
        try:
            heights = np.loadtxt(p, delimiter=",", ndmin=2)
        except ValueError as exc:
            raise ValueError(f"{p}: not a CSV grid of heights in cm ({exc})") from None
        return cls(heights, **with_block_material(material, kwargs))

    @classmethod
    def random(cls, seed: int, material: str | None = None, **kwargs) -> BlockField:
        """A seeded random field made the Appendix E-2 way. material: "foam" (default) or
        "rigid"."""
        return cls(random_heights_cm(seed), **with_block_material(material, kwargs))

    @property
    def x_range_m(self) -> tuple[float, float]:
        """World x extent of the block field [m]."""
        cx = self.center_xy_m[0]
        return cx - self.field_size_m[0] / 2, cx + self.field_size_m[0] / 2

    def extent_xy_m(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The platform the field is set in (2.4 m x 1.2 m, Appendix E-2) [m]; the floor beside
        it is not part of the arena."""
        (cx, cy), (px, py) = self.center_xy_m, PLATFORM_SIZE_M
        return (cx - px / 2, cx + px / 2), (cy - py / 2, cy + py / 2)

    def block_top_m(self) -> np.ndarray:
        """Top of each block relative to the platform surface [m] (Appendix E-2)."""
        return self.heights_cm / 100.0 - FRAME_DEPTH_M

    def _cell(self, x_m: float, y_m: float) -> tuple[int, int] | None:
        cx, cy = self.center_xy_m
        lx, ly = self.field_size_m
        u, v = x_m - (cx - lx / 2), (cy + ly / 2) - y_m
        if 0.0 <= u < lx and 0.0 <= v < ly:
            return int(u // self.block_size_m), int(v // self.block_size_m)
        return None

    def height_at(self, x_m: float, y_m: float) -> float:
        cell = self._cell(x_m, y_m)
        if cell is not None:
            return float(self.block_top_m()[cell])
        px, py = PLATFORM_SIZE_M
        cx, cy = self.center_xy_m
        if abs(x_m - cx) <= px / 2 and abs(y_m - cy) <= py / 2:
            return 0.0
        return -(FRAME_DEPTH_M + BASE_THICKNESS_M)  # the floor beside the platform

    def bodies(self) -> list[BoxCompound | Plane]:
        """The platform (bottom sheet and frame, one compound), the floor beside it, then one
        compound of blocks per height level (Appendix E-2 geometry)."""
        cx, cy = self.center_xy_m
        px, py = PLATFORM_SIZE_M
        lx, ly = self.field_size_m
        floor_z = -(FRAME_DEPTH_M + BASE_THICKNESS_M)
        boxes: list[tuple[tuple[float, float, float], tuple[float, float, float]]] = []
        # Bottom plywood under the whole platform, then the frame around the cavity.
        boxes.append(((px / 2, py / 2, BASE_THICKNESS_M / 2), (cx, cy, floor_z + BASE_THICKNESS_M / 2)))
        fz = -FRAME_DEPTH_M / 2
        side_x = (px - lx) / 2
        boxes.append(((side_x / 2, py / 2, FRAME_DEPTH_M / 2), (cx - lx / 2 - side_x / 2, cy, fz)))
        boxes.append(((side_x / 2, py / 2, FRAME_DEPTH_M / 2), (cx + lx / 2 + side_x / 2, cy, fz)))
        side_y = (py - ly) / 2
        boxes.append(((lx / 2, side_y / 2, FRAME_DEPTH_M / 2), (cx, cy - ly / 2 - side_y / 2, fz)))
        boxes.append(((lx / 2, side_y / 2, FRAME_DEPTH_M / 2), (cx, cy + ly / 2 + side_y / 2, fz)))
        out: list[BoxCompound | Plane] = [BoxCompound(tuple(boxes), (0.55, 0.42, 0.3, 1.0)),
                                          Plane(floor_z)]
        tops = self.block_top_m()
        base = -FRAME_DEPTH_M
        for level in np.unique(self.heights_cm):
            if level <= 0:
                continue  # a 0 cm block is the cavity floor itself
            blocks = []
            for i, j in zip(*np.nonzero(self.heights_cm == level)):
                x, y = self.block_centre_xy_m(i, j)
                half_h = (tops[i, j] - base) / 2
                blocks.append(((self.block_size_m / 2, self.block_size_m / 2, half_h),
                               (x, y, base + half_h)))
            shade = 0.25 + 0.7 * min(level / MAX_HEIGHT_CM, 1.0)
            out.append(BoxCompound(tuple(blocks), (0.2, shade, 1.0 - 0.6 * shade, 1.0),
                                   self.contact_stiffness_n_m, self.contact_damping_n_s_m))
        return out

    def block_centre_xy_m(self, i: int, j: int) -> tuple[float, float]:
        """World (x, y) of the centre of block (row i, column j) [m]."""
        cx, cy = self.center_xy_m
        lx, ly = self.field_size_m
        return (cx - lx / 2 + (i + 0.5) * self.block_size_m,
                cy + ly / 2 - (j + 0.5) * self.block_size_m)
