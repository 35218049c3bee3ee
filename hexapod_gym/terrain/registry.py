"""Terrains by name: the one place that maps a terrain name to its description.

========================  ===================================================  ==========
name                      what                                                 seeded
========================  ===================================================  ==========
``flat``                  the infinite floor                                   no
``table_e1``              the Table E.1 block field (Appendix E-2)             no
``table_e1_mirrored``     ... mirrored left-right (and ``_reversed``,          no
                          front-back; ``_transposed``, rows and columns)
``random_blocks``         a seeded random block field (Appendix E-2 method)    yes
``rocks``                 six seeded supports under the standing feet          yes
``balance_board``         the driven §6.2.3 board                              no
========================  ===================================================  ==========

Adding a terrain: its class in this package and one entry in :func:`make_terrain`.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import partial

from hexapod_gym.terrain.balance_board import BalanceBoard, dissertation_tilt_profile
from hexapod_gym.terrain.base import FlatTerrain, Terrain
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.terrain.rocks import RockTerrain

TABLE_E1_VARIANTS = ("table_e1_mirrored", "table_e1_reversed", "table_e1_transposed")
TERRAINS = ("flat", "table_e1", *TABLE_E1_VARIANTS, "random_blocks", "rocks", "balance_board")
#: Terrains drawn from a seed (``terrain_seed``).
SEEDED_TERRAINS = ("random_blocks", "rocks")
#: Terrains that are block fields (walks start on the platform before them).
BLOCK_FIELDS = ("table_e1", *TABLE_E1_VARIANTS, "random_blocks")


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
    if name == "table_e1":
        return BlockField.table_e1()
    if name in TABLE_E1_VARIANTS:
        return BlockField.table_e1(name.removeprefix("table_e1_"))
    if name == "random_blocks":
        return BlockField.random(seed)
    if name == "rocks":
        if body_height_gait_m is None:
            raise ValueError("terrain 'rocks' needs body_height_gait_m (the standing pose)")
        return RockTerrain.random(seed, robot_xy_m=tuple(robot_xy_m), robot_yaw_rad=robot_yaw_rad,
                                  body_height_gait_m=body_height_gait_m)
    if name == "balance_board":
        if board_rest_s is None:
            return BalanceBoard()
        return BalanceBoard(profile=partial(dissertation_tilt_profile, rest_s=board_rest_s))
    raise ValueError(f"terrain must be one of {TERRAINS}, got {name!r}")
