"""Terrains by name: the one place that maps a terrain name to its description.

========================  ===================================================  ==========
name                      what                                                 seeded
========================  ===================================================  ==========
``flat``                  the infinite floor                                   no
``table_e1``              the Table E.1 block field (Appendix E-2), SPX 45     no
                          foam blocks (:mod:`.compliance`)
``table_e1_mirrored``     ... mirrored left-right (and ``_reversed``,          no
                          front-back; ``_transposed``, rows and columns)
``random_blocks``         a seeded random block field (Appendix E-2 method)    yes
``rocks``                 six seeded supports under the standing feet          yes
``balance_board``         the driven §6.2.3 board                              no
``ladder_0`` .. ``_11``   the terrain ladder's block field of that level       yes
                          (:mod:`~hexapod_gym.terrain.ladder`)
``slope_up``              a 10 deg ramp up (``_down``: down; ``_side``: the    no
                          ground tilted sideways) (:mod:`.slopes`)
``step_up``               a 3 cm step up (``step_down``: down)                 no
``smooth_random``         a seeded band-limited heightfield (:mod:`.heightfield`) yes
``table_e1_foam``         the old name of ``table_e1`` (now foam)              no
``<block field>_rigid``   a block field above with rigid blocks: table_e1,     as above
                          its variants, random_blocks, ladder_0 .. _11
========================  ===================================================  ==========

Block fields are the dissertation's SPX 45 foam (Appendix E-2) by default; the ``_rigid`` names
keep the rigid boxes of the earlier results (docs/results.md).

:func:`terrain_from_spec` also reads parameterised specs for the command line:
``slope_up:15`` (angle [deg]), ``step_down:0.05`` (height [m]), ``ladder:LEVEL`` (with a seed),
a ``.csv`` block field (heights [cm], the Table E.1 convention) and a ``.png`` heightmap.

Adding a terrain: its class in this package and one entry in :func:`make_terrain`.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

from hexapod_gym.terrain.balance_board import BalanceBoard, dissertation_tilt_profile
from hexapod_gym.terrain.base import FlatTerrain, Terrain
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.heightfield import HeightfieldTerrain
from hexapod_gym.terrain.ladder import N_LEVELS, ladder_field
from hexapod_gym.terrain.rocks import RockTerrain
from hexapod_gym.terrain.slopes import SlopeTerrain, StepTerrain

TABLE_E1_VARIANTS = ("table_e1_mirrored", "table_e1_reversed", "table_e1_transposed")
LADDER_TERRAINS = tuple(f"ladder_{k}" for k in range(N_LEVELS))
#: Defaults of the named slopes [deg] and steps [m] (a step below the 7.5 cm walking leg lift,
#: Appendix C).
DEFAULT_SLOPE_DEG = 10.0
DEFAULT_STEP_M = 0.03
SLOPES = ("slope_up", "slope_down", "slope_side")
STEPS = ("step_up", "step_down")
#: The block fields with foam blocks (the default material) ...
_FOAM_FIELDS = ("table_e1", *TABLE_E1_VARIANTS, "random_blocks", *LADDER_TERRAINS)
#: ... and the same with rigid ones.
RIGID_BLOCK_FIELDS = tuple(f"{n}_rigid" for n in _FOAM_FIELDS)
TERRAINS = ("flat", "table_e1", *TABLE_E1_VARIANTS, "random_blocks", "rocks", "balance_board",
            *LADDER_TERRAINS, *SLOPES, *STEPS, "smooth_random", "table_e1_foam",
            *RIGID_BLOCK_FIELDS)
#: Terrains drawn from a seed (``terrain_seed``).
SEEDED_TERRAINS = ("random_blocks", "rocks", *LADDER_TERRAINS, "smooth_random",
                   "random_blocks_rigid", *(f"{n}_rigid" for n in LADDER_TERRAINS))
#: Terrains that are block fields (walks start on the platform before them).
BLOCK_FIELDS = (*_FOAM_FIELDS, "table_e1_foam", *RIGID_BLOCK_FIELDS)


def make_terrain(
    name: str,
    seed: int = 0,
    *,
    robot_xy_m: Sequence[float] = (0.0, 0.0),
    robot_yaw_rad: float = 0.0,
    body_height_gait_m: float | None = None,
    board_rest_s: float | None = None,
) -> Terrain:
    """The terrain ``name`` (one of :data:`TERRAINS`).

    seed: of the seeded terrains. robot_xy_m [m], robot_yaw_rad [rad], body_height_gait_m [m]:
    the standing pose the rocks are placed under (required for "rocks"). board_rest_s: the
    board profile's rest between its parts [s] (None: the profile's default).
    """
    if name == "flat":
        return FlatTerrain()
    material = "rigid" if name in RIGID_BLOCK_FIELDS else "foam"
    name = name.removesuffix("_rigid") if name in RIGID_BLOCK_FIELDS else name
    if name in ("table_e1", "table_e1_foam"):
        return BlockField.table_e1(material=material)
    if name in TABLE_E1_VARIANTS:
        return BlockField.table_e1(name.removeprefix("table_e1_"), material=material)
    if name == "random_blocks":
        return BlockField.random(seed, material=material)
    if name == "rocks":
        if body_height_gait_m is None:
            raise ValueError("terrain 'rocks' needs body_height_gait_m (the standing pose)")
        return RockTerrain.random(seed, robot_xy_m=tuple(robot_xy_m), robot_yaw_rad=robot_yaw_rad,
                                  body_height_gait_m=body_height_gait_m)
    if name == "balance_board":
        if board_rest_s is None:
            return BalanceBoard()
        return BalanceBoard(profile=partial(dissertation_tilt_profile, rest_s=board_rest_s))
    if name in LADDER_TERRAINS:
        return ladder_field(int(name.removeprefix("ladder_")), seed, material=material)
    if name in SLOPES:
        return SlopeTerrain(DEFAULT_SLOPE_DEG, name.removeprefix("slope_"))
    if name in STEPS:
        return StepTerrain(DEFAULT_STEP_M, name.removeprefix("step_"))
    if name == "smooth_random":
        return HeightfieldTerrain.smooth_random(seed)
    raise ValueError(f"terrain must be one of {TERRAINS}, got {name!r}")


def terrain_from_spec(spec: str, seed: int = 0, height_scale_m: float | None = None) -> Terrain:
    """A terrain from a command-line spec: a name of :data:`TERRAINS` (``rocks`` under the
    standing pose at the origin), ``slope_up:ANGLE_DEG`` (``_down``, ``_side``),
    ``step_up:HEIGHT_M`` (``_down``), ``ladder:LEVEL``, a ``.csv`` block field [cm] or a
    ``.png`` heightmap (``height_scale_m`` [m] for full white). ValueError naming a bad spec."""
    from pathlib import Path

    from hexapod_gym.robot import geometry

    name, sep, arg = spec.partition(":")
    suffix = Path(spec).suffix.lower()
    if suffix == ".csv":
        return BlockField.from_csv(spec)
    if suffix in (".png", ".tif", ".tiff", ".bmp"):
        if height_scale_m is None:
            raise ValueError(f"a heightmap image ({spec}) needs a height scale [m]")
        return HeightfieldTerrain.from_image(spec, height_scale_m)
    if not sep:
        if name == "rocks":
            return make_terrain(name, seed, body_height_gait_m=geometry.STANDING_BODY_HEIGHT_M)
        return make_terrain(name, seed)
    try:
        value = float(arg)
    except ValueError:
        raise ValueError(f"terrain spec {spec!r}: {arg!r} is not a number") from None
    if name in SLOPES:
        return SlopeTerrain(value, name.removeprefix("slope_"))
    if name in STEPS:
        return StepTerrain(value, name.removeprefix("step_"))
    if name == "ladder":
        if value != int(value):
            raise ValueError(f"terrain spec {spec!r}: the ladder level must be an integer")
        return ladder_field(int(value), seed)
    raise ValueError(f"terrain spec {spec!r}: parameterised specs are slope_up|down|side:DEG, "
                     f"step_up|down:M and ladder:LEVEL")
