"""Terrain (the arena): what the simulated robot stands and walks on.

A terrain builds its static bodies into a PyBullet client and answers ``height_at(x, y)`` so
that the backend can place the robot. Terrains are simulator-side pieces: they import
PyBullet, and nothing above the servo interface uses them directly.
"""

from __future__ import annotations

import abc

import pybullet as p

#: Lateral friction of the ground surface (rubber foot on plywood). Estimate; PyBullet multiplies
#: it with the foot's friction (1.0).
DEFAULT_GROUND_FRICTION = 0.8


class Terrain(abc.ABC):
    """Static geometry under the robot."""

    friction: float = DEFAULT_GROUND_FRICTION
    #: True for terrains that move: the backend then calls :meth:`update` every physics step.
    dynamic: bool = False

    @abc.abstractmethod
    def build(self, client_id: int) -> list[int]:
        """Create the terrain's bodies in the client; returns their body ids."""

    @abc.abstractmethod
    def height_at(self, x_m: float, y_m: float) -> float:
        """Height of the top surface at a world (x, y) [m]."""

    def update(self, client_id: int, time_s: float) -> None:
        """Move the terrain to its state at backend time ``time_s`` (dynamic terrains only).

        ``time_s`` is negative while the robot settles after a reset and 0 when the run starts.
        """

    def _finish(self, client_id: int, body_ids: list[int]) -> list[int]:
        for b in body_ids:
            p.changeDynamics(b, -1, lateralFriction=self.friction, physicsClientId=client_id)
        return body_ids


class FlatTerrain(Terrain):
    """An infinite flat floor at z = 0."""

    def __init__(self, friction: float = DEFAULT_GROUND_FRICTION) -> None:
        self.friction = friction

    def build(self, client_id: int) -> list[int]:
        shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client_id)
        body = p.createMultiBody(0.0, shape, physicsClientId=client_id)
        return self._finish(client_id, [body])

    def height_at(self, x_m: float, y_m: float) -> float:
        return 0.0
