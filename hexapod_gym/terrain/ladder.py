"""A terrain ladder: block fields by difficulty level, and a curriculum over the levels.

The mechanism follows legged_gym's terrain curriculum (Rudin et al. 2022, legged_gym
``terrain.py``/``legged_robot.py``: rows of terrains of increasing difficulty, each robot moved
one level up when it walked far enough, one down when it did not, and sent to a random level
once it passes the top). The terrains are the dissertation's block fields (Appendix E-2: a
10 x 10 field of square blocks in the 16 mm deep frame, heights in the Table E.1 convention)
made harder by their height range, and scaled to the robot (§8.3.4: "scaled to present the same
relative terrain unevenness to legged robots of different sizes"):

* level ``L`` sets the height range ``HEIGHT_RANGE_LEG_FRACTIONS[L] x leg_length_m``: from
  0.5 cm (level 0) to 20 cm (level 11) for the PhantomX's 0.257 m leg. Table E.1 (range 8 cm,
  std 1.8 cm) lies at level 6; above the walking leg lift (7.5 cm, Appendix C) feet catch on
  block edges, and at 20 cm the blocks stand higher than the walking body (7.2 cm) is held,
  beyond what the robot can cross.
* heights follow the Appendix E-2 method scaled to that range: N(range / 2, range x 1.8 / 8)
  (Appendix E-2's N(4 cm, 1.8 cm) on 0..8 cm) clipped to 0..range, rounded to whole mm (a cut
  list's precision).
* the block side is ``BLOCK_LEG_FRACTION x leg_length_m`` (7.5 cm for the PhantomX,
  Appendix E-2).
* a field is deterministic from ``(level, seed)``. The seed draws one standard normal per block
  and every level scales the same draws, so a seed's fields differ between levels by their
  height scale only (common random numbers): difficulty rises monotonically with the level for
  every seed, and level-to-level differences are not masked by a new arrangement.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hexapod_gym.terrain.blocks import (
    BLOCK_SIZE_M,
    MAX_HEIGHT_CM,
    RANDOM_MEAN_CM,
    RANDOM_STD_CM,
    BlockField,
    with_block_material,
)
from hexapod_gym.terrain.roughness import LEG_LENGTH_M

#: Height range of each level for the PhantomX [cm]: 0.5 cm up to 20 cm (module docstring).
PHANTOMX_RANGES_CM = np.array([0.5, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 17.0, 20.0])
#: The same ranges as fractions of the leg length (what scales to another robot).
HEIGHT_RANGE_LEG_FRACTIONS = PHANTOMX_RANGES_CM / 100.0 / LEG_LENGTH_M
N_LEVELS = len(PHANTOMX_RANGES_CM)
#: Block side as a fraction of the leg length (Appendix E-2's 7.5 cm on the PhantomX).
BLOCK_LEG_FRACTION = BLOCK_SIZE_M / LEG_LENGTH_M
#: Appendix E-2's std / range (1.8 cm over 0..8 cm) and mean / range (4 / 8).
STD_PER_RANGE = RANDOM_STD_CM / MAX_HEIGHT_CM
MEAN_PER_RANGE = RANDOM_MEAN_CM / MAX_HEIGHT_CM
#: Field size in blocks (Appendix E-2).
FIELD_SHAPE = (10, 10)


def check_level(level: int) -> int:
    """``level`` as an int in 0..N_LEVELS-1; ValueError (TypeError for a non-integer)."""
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)):
        raise TypeError(f"ladder level must be an integer in 0..{N_LEVELS - 1}, got {level!r}")
    if not 0 <= level < N_LEVELS:
        raise ValueError(f"ladder level must be in 0..{N_LEVELS - 1}, got {level}")
    return int(level)


def height_range_m(level: int, leg_length_m: float = LEG_LENGTH_M) -> float:
    """Height range of ``level`` [m] for a robot of leg length ``leg_length_m`` [m]."""
    return float(HEIGHT_RANGE_LEG_FRACTIONS[check_level(level)] * leg_length_m)


def ladder_heights_cm(level: int, seed: int, leg_length_m: float = LEG_LENGTH_M,
                      shape: tuple[int, int] = FIELD_SHAPE) -> np.ndarray:
    """Block heights [cm] of the ladder field ``(level, seed)`` (module docstring)."""
    level = check_level(level)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"ladder seed must be an integer >= 0, got {seed!r}")
    if not leg_length_m > 0:
        raise ValueError(f"leg_length_m must be > 0, got {leg_length_m}")
    z = np.random.default_rng(int(seed)).standard_normal(shape)
    r_cm = 100.0 * height_range_m(level, leg_length_m)
    h = np.clip(MEAN_PER_RANGE * r_cm + STD_PER_RANGE * r_cm * z, 0.0, r_cm)
    return np.round(h, 1)  # whole mm


def ladder_field(level: int, seed: int, leg_length_m: float = LEG_LENGTH_M,
                 material: str | None = None, **kwargs) -> BlockField:
    """The ladder's block field at ``level`` from ``seed``, block side scaled with the leg.
    material: "foam" (default, the dissertation's blocks) or "rigid"."""
    return BlockField(ladder_heights_cm(level, seed, leg_length_m),
                      block_size_m=BLOCK_LEG_FRACTION * leg_length_m,
                      **with_block_material(material, kwargs))


def parse_levels(spec: str | int | Sequence[int]) -> list[int]:
    """Levels from "0-7", "0,2,5", an int or a list; ValueError naming a bad one."""
    if isinstance(spec, str):
        out: list[int] = []
        for part in spec.replace(" ", "").split(","):
            lo, sep, hi = part.partition("-")
            try:
                a, b = int(lo), int(hi) if sep else int(lo)
            except ValueError:
                raise ValueError(f"levels: {part!r} in {spec!r} is not a level or a range A-B") \
                    from None
            if b < a:
                raise ValueError(f"levels: range {part!r} ends before it starts")
            out += list(range(a, b + 1))
    elif isinstance(spec, (int, np.integer)):
        out = [int(spec)]
    else:
        out = [int(v) for v in spec]
    if not out:
        raise ValueError("levels: none given")
    for lv in out:
        check_level(lv)
    if len(set(out)) != len(out):
        raise ValueError(f"levels: {spec!r} repeats a level")
    return out


class TerrainCurriculum:
    """Per-robot ladder levels moved by success, legged_gym style (module docstring).

    ``n_robots`` robots start at levels drawn uniformly from 0..``max_init_level``; after each
    episode :meth:`update` moves a robot up one level on success, down one on failure (neither:
    stays). A robot that succeeds at the top level is sent to a uniformly drawn level
    (legged_gym: so the top is not forgotten while the lower levels stay in the mix). The
    generator is seeded: the same updates give the same levels.
    """

    def __init__(self, n_robots: int, max_init_level: int = 0, seed: int = 0,
                 n_levels: int = N_LEVELS) -> None:
        if n_robots < 1:
            raise ValueError(f"n_robots must be >= 1, got {n_robots}")
        if not 1 <= n_levels <= N_LEVELS:
            raise ValueError(f"n_levels must be in 1..{N_LEVELS}, got {n_levels}")
        if not 0 <= max_init_level < n_levels:
            raise ValueError(f"max_init_level must be in 0..{n_levels - 1}, got {max_init_level}")
        self.n_levels = n_levels
        self._rng = np.random.default_rng(seed)
        self.levels = self._rng.integers(0, max_init_level + 1, n_robots)

    def update(self, success: np.ndarray, failure: np.ndarray,
               robots: np.ndarray | None = None) -> np.ndarray:
        """Move ``robots`` (indices; default all) by their episode outcome (bool arrays of the
        same length; a robot may be neither). Returns the new levels of all robots."""
        idx = np.arange(len(self.levels)) if robots is None else np.asarray(robots, dtype=int)
        s, f = np.asarray(success, dtype=bool), np.asarray(failure, dtype=bool)
        if s.shape != idx.shape or f.shape != idx.shape:
            raise ValueError(f"success and failure must have one entry per robot ({idx.shape}), "
                             f"got {s.shape} and {f.shape}")
        if np.any(s & f):
            raise ValueError("a robot cannot both succeed and fail in one episode")
        new = self.levels[idx] + s.astype(int) - f.astype(int)
        top = new >= self.n_levels
        new[top] = self._rng.integers(0, self.n_levels, int(top.sum()))
        self.levels[idx] = np.clip(new, 0, self.n_levels - 1)
        return self.levels.copy()

    def field(self, robot: int, seed: int, leg_length_m: float = LEG_LENGTH_M) -> BlockField:
        """The ladder field of ``robot``'s present level from ``seed``."""
        return ladder_field(int(self.levels[robot]), seed, leg_length_m)
