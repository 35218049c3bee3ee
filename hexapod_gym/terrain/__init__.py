"""Terrains (arenas) for the PyBullet backend."""

from hexapod_gym.terrain.base import FlatTerrain, Terrain

__all__ = ["FlatTerrain", "Terrain"]
