"""PyBullet builder of the terrain descriptions in :mod:`hexapod_gym.terrain`.

:func:`build_terrain` creates a terrain's bodies in a PyBullet client in the order the terrain
lists them, sets its friction on each body's base, and returns a :class:`BuiltTerrain` whose
:meth:`~BuiltTerrain.update` drives a dynamic terrain (the balance board) every physics step.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from hexapod_gym.terrain.base import Box, BoxCompound, Heightfield, Plane, Terrain, TiltingBoard

#: PyBullet 3.2.7 silently drops the children of a compound shape past the 16th.
_MAX_COMPOUND_CHILDREN = 16


class BuiltTerrain:
    """A terrain's bodies in one PyBullet client."""

    def __init__(self, terrain: Terrain, client_id: int) -> None:
        self.terrain = terrain
        self.client_id = client_id
        self.body_ids: list[int] = []
        #: The driven board's body id, -1 if none.
        self.board_id = -1
        self._board: TiltingBoard | None = None

    def update(self, time_s: float) -> None:
        """Set the driven joints' targets for backend time ``time_s`` [s] (no-op if static)."""
        if self._board is None:
            return
        roll, pitch = self.terrain.drive_targets_rad(time_s)
        b = self._board
        p.setJointMotorControlArray(
            self.board_id, [0, 1], p.POSITION_CONTROL, targetPositions=[roll, pitch],
            forces=[b.drive_torque_nm] * 2, positionGains=[b.position_gain] * 2,
            physicsClientId=self.client_id,
        )

    def joint_angles_rad(self) -> tuple[float, float]:
        """Present (roll, pitch) joint angles [rad] of the driven board."""
        if self._board is None:
            raise RuntimeError("this terrain has no driven joints")
        s = p.getJointStates(self.board_id, [0, 1], physicsClientId=self.client_id)
        return s[0][0], s[1][0]


def build_terrain(terrain: Terrain, client_id: int) -> BuiltTerrain:
    """Create ``terrain``'s bodies in PyBullet client ``client_id``; returns the handle."""
    built = BuiltTerrain(terrain, client_id)
    for body in terrain.bodies():
        if isinstance(body, Plane):
            built.body_ids.append(_plane(client_id, body))
        elif isinstance(body, Box):
            built.body_ids.append(_box(client_id, body))
        elif isinstance(body, BoxCompound):
            boxes = body.boxes
            for k in range(0, len(boxes), _MAX_COMPOUND_CHILDREN):
                built.body_ids.append(
                    _static_compound(client_id, boxes[k:k + _MAX_COMPOUND_CHILDREN], body.rgba))
                if body.contact_stiffness_n_m is not None:
                    # A compliant (foam) surface: PyBullet's soft contact on this body.
                    p.changeDynamics(built.body_ids[-1], -1,
                                     contactStiffness=body.contact_stiffness_n_m,
                                     contactDamping=body.contact_damping_n_s_m,
                                     physicsClientId=client_id)
        elif isinstance(body, Heightfield):
            built.body_ids.append(_heightfield(client_id, body))
        elif isinstance(body, TiltingBoard):
            if built._board is not None:
                raise ValueError("a terrain can have at most one TiltingBoard")
            built.board_id = _tilting_board(client_id, body)
            built._board = body
            built.update(0.0)
            built.body_ids.append(built.board_id)
            terrain.bind_joint_reader(built.joint_angles_rad)
        else:
            raise TypeError(f"unknown terrain body {body!r} in {type(terrain).__name__}")
    for b in built.body_ids:
        p.changeDynamics(b, -1, lateralFriction=terrain.friction, physicsClientId=client_id)
    return built


def _plane(client_id: int, plane: Plane) -> int:
    shape = p.createCollisionShape(p.GEOM_PLANE, physicsClientId=client_id)
    if plane.z_m == 0.0:
        return p.createMultiBody(0.0, shape, physicsClientId=client_id)
    return p.createMultiBody(0.0, shape, basePosition=[0, 0, plane.z_m],
                             physicsClientId=client_id)


def _box(client_id: int, box: Box) -> int:
    half = list(box.half_extents_m)
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=client_id)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(box.rgba),
                              physicsClientId=client_id)
    quat = p.getQuaternionFromEuler([0.0, 0.0, box.yaw_rad])
    return p.createMultiBody(0.0, col, vis, basePosition=list(box.centre_m),
                             baseOrientation=quat, physicsClientId=client_id)


def _heightfield(client_id: int, hf: Heightfield) -> int:
    """A GEOM_HEIGHTFIELD body. PyBullet's heightfield data runs x fastest (rows along x) and
    the shape is centred on its grid's middle in x and y and on its mid height in z, so the
    body is placed there (checked by ray tests in tests/terrain/test_more_terrains.py)."""
    h = hf.heights_m
    nx, ny = h.shape
    col = p.createCollisionShape(
        p.GEOM_HEIGHTFIELD, meshScale=[hf.spacing_m, hf.spacing_m, 1.0],
        heightfieldData=np.asarray(h, dtype=float).ravel(order="F").tolist(),
        numHeightfieldRows=nx, numHeightfieldColumns=ny, physicsClientId=client_id)
    x0, y0 = hf.origin_xy_m
    centre = [x0 + (nx - 1) * hf.spacing_m / 2, y0 + (ny - 1) * hf.spacing_m / 2,
              (float(h.min()) + float(h.max())) / 2]
    body = p.createMultiBody(0.0, col, basePosition=centre, physicsClientId=client_id)
    p.changeVisualShape(body, -1, rgbaColor=list(hf.rgba), physicsClientId=client_id)
    return body


def _static_compound(client_id: int, boxes, rgba) -> int:
    """One static body made of boxes (half extents, centre); a single colour."""
    half = [list(b[0]) for b in boxes]
    pos = [list(b[1]) for b in boxes]
    col = p.createCollisionShapeArray(
        [p.GEOM_BOX] * len(boxes), halfExtents=half, collisionFramePositions=pos,
        physicsClientId=client_id,
    )
    # (createVisualShapeArray's rgbaColors argument crashes PyBullet 3.2.7: colour below.)
    vis = p.createVisualShapeArray(
        [p.GEOM_BOX] * len(boxes), halfExtents=half, visualFramePositions=pos,
        physicsClientId=client_id,
    )
    body = p.createMultiBody(0.0, col, vis, physicsClientId=client_id)
    p.changeVisualShape(body, -1, rgbaColor=list(rgba), physicsClientId=client_id)
    return body


def _tilting_board(client_id: int, b: TiltingBoard) -> int:
    """The board: a fixed massless base at the pivot, a small sphere on the roll joint (x),
    the board box on the pitch joint (y)."""
    half = list(b.half_extents_m)
    board_centre = list(b.board_centre_m)
    board_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half,
                                       collisionFramePosition=board_centre,
                                       physicsClientId=client_id)
    board_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(b.rgba),
                                    visualFramePosition=board_centre,
                                    physicsClientId=client_id)
    small = p.createCollisionShape(p.GEOM_SPHERE, radius=b.pivot_radius_m,
                                   physicsClientId=client_id)
    return p.createMultiBody(
        baseMass=0.0,
        baseCollisionShapeIndex=-1,
        basePosition=list(b.pivot_m),
        linkMasses=[b.pivot_mass_kg, b.board_mass_kg],
        linkCollisionShapeIndices=[small, board_col],
        linkVisualShapeIndices=[-1, board_vis],
        linkPositions=[[0, 0, 0], [0, 0, 0]],
        linkOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
        linkInertialFramePositions=[[0, 0, 0], board_centre],
        linkInertialFrameOrientations=[[0, 0, 0, 1], [0, 0, 0, 1]],
        linkParentIndices=[0, 1],
        linkJointTypes=[p.JOINT_REVOLUTE, p.JOINT_REVOLUTE],
        linkJointAxis=[[1, 0, 0], [0, 1, 0]],
        physicsClientId=client_id,
    )
