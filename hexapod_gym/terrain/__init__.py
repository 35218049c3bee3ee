"""Terrains (arenas): numpy-only descriptions of what the robot stands on, built by a backend
(:mod:`hexapod_gym.backends.sim_terrain` for PyBullet)."""

from hexapod_gym.terrain.base import Box, BoxCompound, FlatTerrain, Plane, Terrain, TiltingBoard

__all__ = ["Box", "BoxCompound", "FlatTerrain", "Plane", "Terrain", "TiltingBoard"]
