"""MuJoCo builder of the terrain descriptions in :mod:`hexapod_gym.terrain`.

The counterpart of :mod:`hexapod_gym.backends.sim_terrain` (PyBullet) for the same numpy
descriptions: :func:`terrain_mjcf` writes a terrain's bodies as MJCF (static geoms in the world
body; the :class:`~hexapod_gym.terrain.base.TiltingBoard` as a body on two hinges, roll then
pitch), and :class:`MujocoTerrain` drives the board every physics step.

Friction. PyBullet multiplies the two bodies' lateral frictions (foot 1.0 x ground 0.8);
MuJoCo takes the larger of the two geoms' values. The terrain geoms therefore carry friction 0
and the robot's geoms the product (``robot friction x terrain.friction``, set by the backend),
which gives the same friction coefficient on every robot-terrain pair.

The board's drive. PyBullet's POSITION_CONTROL motor (gain ``position_gain`` = kp, force bound
500 N m that the robot's load never reaches) is a velocity constraint
``qd = kp (q_target - q) / dt`` per step. Here each board hinge has a very large armature
(:data:`BOARD_ARMATURE_KG_M2`, so the robot's load and the board's weight do not move it, as the
500 N m drive does not yield) and :meth:`MujocoTerrain.update` sets that same joint velocity
before each step: the same first-order tracking of the profile, with the contacts seeing the
board's true surface velocity.

Compliant (foam) blocks. PyBullet's ``contactStiffness`` K [N/m] and ``contactDamping`` C
[N s/m] make each contact on the body a spring-damper in force units (ERP/CFM of an implicit
spring, whatever the masses). MuJoCo's contact is mass-normalised: with impedance d, the
direct reference ``solref = (-k, -b)`` and the regulariser R = (1 - d)/d * A' (A' =
``body_invweight0`` of the contacting body, MuJoCo's approximation of the contact's inverse
mass), a contact at rest solves R f = a_ref = -(b/d) v - (k/d) r, so

    f = -m' (k r + b v) / (1 - d),   m' = 1 / A'

and the foam's K, C are k = K (1 - d) / m', b = C (1 - d) / m' (:func:`compliant_solref`),
exact for a contact at rest or moving slowly; an accelerating contact also carries a virtual
mass 1 / (1 - d) times the body's (:data:`COMPLIANT_IMPEDANCE`). As m'
differs per robot body, each compliant box is two geoms: one that only the feet touch (the
feet's m') and one that only the other links touch (the shanks': the links that rest on
block edges), told apart by collision bits (:data:`FOOT_CONTACT_BIT`, :data:`LINK_CONTACT_BIT`).
They take ``priority`` 1, so a contact on them uses their parameters, and carry the friction
of the robot geom they meet. A soft normal row makes MuJoCo's friction rows soft too (their
regulariser is R / impratio), so a terrain with foam sets ``impratio``
:data:`COMPLIANT_IMPRATIO`: the friction rows' R is then 1 % of A', as near-rigid as the
other contacts' (PyBullet's foam is soft in the normal direction only).
"""

from __future__ import annotations

import math
import os

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (camera_rgb), before import
import mujoco
import numpy as np

from hexapod_gym.terrain.base import Box, BoxCompound, Heightfield, Plane, Terrain, TiltingBoard

#: Armature of the board's hinges [kg m^2]: ~1e5 x the board's own 0.12 kg m^2, so the
#: robot's load (< 10 N m) changes the board's speed by < 1e-6 rad/s per step.
BOARD_ARMATURE_KG_M2 = 1.0e4
#: Joint names of the board's hinges.
BOARD_JOINTS = ("board_roll", "board_pitch")
#: Name prefix of every terrain geom.
TERRAIN_GEOM_PREFIX = "terrain_"
#: Collision bit that the robot's feet add to their contype and a compliant box's foot geom
#: has as its only conaffinity (module docstring).
FOOT_CONTACT_BIT = 2
#: The same for the robot's other links and a compliant box's link geom.
LINK_CONTACT_BIT = 4
#: Impedance d of a compliant contact (solimp d0 = d_width). An accelerating foam contact
#: carries a virtual mass 1 / (1 - d) = 2 x the body's (module docstring). Smaller d is closer
#: to a pure spring but not stable at 500 Hz: d = 0.1 chatters (it holds still at 2 kHz), as
#: the stiff foam spring on a light foot is past the explicit step's limit (PyBullet's
#: implicit spring is not). At 0.5 the standing robot holds still, and foam lowers it by
#: PyBullet's amount (tests/backends/test_mujoco_backend.py; the figures: docs/results.md,
#: "Which engine").
COMPLIANT_IMPEDANCE = 0.5
#: impratio of a model with compliant boxes: their friction rows' regulariser is
#: R / impratio = (1 - d) / d / 100 * A' = 1 % of A', as the near-rigid contacts' (d 0.99).
COMPLIANT_IMPRATIO = 100.0
#: Geom name suffixes of a compliant box's two geoms.
COMPLIANT_FOOT_SUFFIX, COMPLIANT_LINK_SUFFIX = "_foot", "_link"


def compliant_compounds(terrain: Terrain) -> list[tuple[int, BoxCompound]]:
    """(index among ``terrain.bodies()``, body) of each compliant (foam) :class:`BoxCompound`."""
    return [(k, b) for k, b in enumerate(terrain.bodies())
            if isinstance(b, BoxCompound) and b.contact_stiffness_n_m is not None]


def has_compliant_boxes(terrain: Terrain) -> bool:
    """Whether ``terrain`` has a compliant (foam) :class:`BoxCompound`."""
    return bool(compliant_compounds(terrain))


def compliant_geom_name(body_index: int, box_index: int, suffix: str) -> str:
    """Name of a compliant box's foot or link geom (``suffix``: :data:`COMPLIANT_FOOT_SUFFIX`
    or :data:`COMPLIANT_LINK_SUFFIX`) of terrain body ``body_index``."""
    return f"{TERRAIN_GEOM_PREFIX}{body_index}_{box_index}{suffix}"


def compliant_solref(stiffness_n_m: float, damping_n_s_m: float, body_mass_kg: float,
                     impedance: float = COMPLIANT_IMPEDANCE) -> tuple[float, float]:
    """MuJoCo's direct ``solref`` (-k, -b) that makes a contact of a body with approximate
    mass ``body_mass_kg`` [kg] (1 / ``body_invweight0``) at impedance ``impedance`` a spring
    of ``stiffness_n_m`` [N/m] and a damper of ``damping_n_s_m`` [N s/m] (module docstring):
    k = K (1 - d) / m', b = C (1 - d) / m'."""
    if not (stiffness_n_m > 0 and damping_n_s_m >= 0 and body_mass_kg > 0
            and 0 < impedance < 1):
        raise ValueError(f"compliant_solref needs K > 0, C >= 0, m' > 0 and 0 < d < 1, got "
                         f"{stiffness_n_m}, {damping_n_s_m}, {body_mass_kg}, {impedance}")
    scale = (1.0 - impedance) / body_mass_kg
    return -stiffness_n_m * scale, -damping_n_s_m * scale


def _f(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in np.atleast_1d(v))


def _rgba(rgba) -> str:
    return _f(rgba)


def terrain_assets_mjcf(terrain: Terrain) -> str:
    """MJCF ``<asset>`` elements of ``terrain`` (its height fields), named as its geoms."""
    out = []
    for k, body in enumerate(terrain.bodies()):
        if isinstance(body, Heightfield):
            h = body.heights_m
            nx, ny = h.shape
            lo, hi = float(h.min()), float(h.max())
            span = max(hi - lo, 1e-6)
            # MuJoCo: rows along y (the first at the largest y), columns along x, elevations
            # scaled into [0, size z]; tests/backends/test_mujoco_backend.py casts rays
            elevation = " ".join(f"{v:.9g}" for v in ((h.T[::-1] - lo) / span).ravel())
            rx, ry = (nx - 1) * body.spacing_m / 2, (ny - 1) * body.spacing_m / 2
            out.append(f'<hfield name="{TERRAIN_GEOM_PREFIX}{k}_hf" nrow="{ny}" ncol="{nx}" '
                       f'size="{rx:.12g} {ry:.12g} {span:.12g} 0.05" elevation="{elevation}"/>')
    return "".join(out)


def terrain_mjcf(terrain: Terrain, foot_friction: float | None = None,
                 link_friction: float | None = None) -> str:
    """MJCF elements (for the ``<worldbody>``) of ``terrain``'s bodies, in its order.

    A :class:`Heightfield` becomes a ``hfield`` geom over the same grid
    (:func:`terrain_assets_mjcf`). A compliant :class:`BoxCompound` (foam) becomes two geoms
    per box (module docstring) that carry ``foot_friction`` and ``link_friction`` (the robot
    geoms' sliding friction, needed then) and a placeholder solref that the backend replaces
    with :func:`compliant_solref` of the compiled model's body masses.
    """
    if has_compliant_boxes(terrain) and (foot_friction is None or link_friction is None):
        raise ValueError(f"{type(terrain).__name__} has compliant boxes: terrain_mjcf needs "
                         f"the robot's foot_friction and link_friction")
    out: list[str] = []
    boards = 0
    for k, body in enumerate(terrain.bodies()):
        name = f"{TERRAIN_GEOM_PREFIX}{k}"
        if isinstance(body, Plane):
            out.append(f'<geom name="{name}" type="plane" size="0 0 1" pos="0 0 {body.z_m:.12g}" '
                       f'friction="0 0 0" rgba="0.8 0.8 0.8 1"/>')
        elif isinstance(body, Box):
            half = body.yaw_rad / 2
            out.append(f'<geom name="{name}" type="box" size="{_f(body.half_extents_m)}" '
                       f'pos="{_f(body.centre_m)}" quat="{math.cos(half):.12g} 0 0 '
                       f'{math.sin(half):.12g}" friction="0 0 0" rgba="{_rgba(body.rgba)}"/>')
        elif isinstance(body, BoxCompound):
            if body.contact_stiffness_n_m is not None:
                d = COMPLIANT_IMPEDANCE
                for i, (half_extents, centre) in enumerate(body.boxes):
                    for suffix, bit, mu, rgba in (
                            (COMPLIANT_FOOT_SUFFIX, FOOT_CONTACT_BIT, foot_friction, body.rgba),
                            (COMPLIANT_LINK_SUFFIX, LINK_CONTACT_BIT, link_friction,
                             (0, 0, 0, 0))):
                        out.append(f'<geom name="{compliant_geom_name(k, i, suffix)}" '
                                   f'type="box" '
                                   f'size="{_f(half_extents)}" pos="{_f(centre)}" '
                                   f'contype="0" conaffinity="{bit}" priority="1" condim="3" '
                                   f'friction="{mu:.12g} 0 0" solref="-1 -1" '
                                   f'solimp="{d:.12g} {d:.12g} 0.001" rgba="{_rgba(rgba)}"/>')
                continue
            for i, (half_extents, centre) in enumerate(body.boxes):
                out.append(f'<geom name="{name}_{i}" type="box" size="{_f(half_extents)}" '
                           f'pos="{_f(centre)}" friction="0 0 0" rgba="{_rgba(body.rgba)}"/>')
        elif isinstance(body, Heightfield):
            h = body.heights_m
            nx, ny = h.shape
            x0, y0 = body.origin_xy_m
            cx, cy = x0 + (nx - 1) * body.spacing_m / 2, y0 + (ny - 1) * body.spacing_m / 2
            out.append(f'<geom name="{name}" type="hfield" hfield="{name}_hf" '
                       f'pos="{cx:.12g} {cy:.12g} {float(h.min()):.12g}" friction="0 0 0" '
                       f'rgba="{_rgba(body.rgba)}"/>')
        elif isinstance(body, TiltingBoard):
            boards += 1
            if boards > 1:
                raise ValueError("a terrain can have at most one TiltingBoard")
            out.append(_board(name, body))
        else:
            raise TypeError(f"unknown terrain body {body!r} in {type(terrain).__name__}")
    return "".join(out)


#: Where the layout pad's geoms sit [m]: far below every terrain, out of the robot's reach.
LAYOUT_PAD_Z_M = -50.0
#: Name of the layout pad's body.
LAYOUT_PAD_BODY = "layout_pad"


def layout_pad_mjcf(terrain: Terrain) -> str:
    """A static body of inert-in-practice box geoms that gives every field of a block-field
    family the same MjData layout, so that ``mujoco.batch`` steps them in one batch.

    A :class:`~hexapod_gym.terrain.blocks.BlockField` writes one geom per non-zero cell (two
    for foam), so fields of one grid differ in their geom count and hence in their bounding
    volume hierarchy (``nbvh``), which is part of MjData's layout. The pad holds one geom per
    missing block geom, plus one: the geom counts and BVH sizes of all fields of a grid are
    then equal. The pad's geoms collide (a geom that cannot collide has no BVH node) but
    cannot touch anything: they sit :data:`LAYOUT_PAD_Z_M` below the terrain, and a body
    without joints is welded to the world, whose geoms MuJoCo never tests against it. The
    body comes after the robot (the robot's body and geom ids are unchanged) and the
    terrain's own geoms and their BVH are untouched. Other terrains: no pad ("")."""
    from hexapod_gym.terrain.blocks import BlockField

    if not isinstance(terrain, BlockField):
        return ""
    per_block = 2 if terrain.contact_stiffness_n_m is not None else 1
    missing = int(np.count_nonzero(np.asarray(terrain.heights_cm) <= 0)) * per_block
    geoms = "".join(f'<geom name="{LAYOUT_PAD_BODY}_{i}" type="box" size="0.001 0.001 0.001" '
                    f'pos="{0.01 * i:.12g} 0 0" friction="0 0 0" rgba="0 0 0 0"/>'
                    for i in range(missing + 1))
    return f'<body name="{LAYOUT_PAD_BODY}" pos="0 0 {LAYOUT_PAD_Z_M:.12g}">{geoms}</body>'


def _board(name: str, b: TiltingBoard) -> str:
    """Pivot body (the small sphere, roll hinge about x), the board (pitch hinge about y)."""
    arm = f'armature="{BOARD_ARMATURE_KG_M2:.12g}" damping="0" limited="false"'
    r = b.pivot_radius_m
    x, y, z = (2 * h for h in b.half_extents_m)
    m = b.board_mass_kg
    board_inertia = [m / 12 * (y * y + z * z), m / 12 * (x * x + z * z), m / 12 * (x * x + y * y)]
    return (
        f'<body name="{name}_pivot" pos="{_f(b.pivot_m)}">'
        f'<joint name="{BOARD_JOINTS[0]}" type="hinge" axis="1 0 0" {arm}/>'
        f'<inertial pos="0 0 0" mass="{b.pivot_mass_kg:.12g}" '
        f'diaginertia="{_f([0.4 * b.pivot_mass_kg * r * r] * 3)}"/>'
        f'<geom name="{name}_sphere" type="sphere" size="{r:.12g}" friction="0 0 0" '
        f'rgba="0.3 0.3 0.3 1"/>'
        f'<body name="{name}_board">'
        f'<joint name="{BOARD_JOINTS[1]}" type="hinge" axis="0 1 0" {arm}/>'
        f'<inertial pos="{_f(b.board_centre_m)}" mass="{m:.12g}" '
        f'diaginertia="{_f(board_inertia)}"/>'
        f'<geom name="{name}_box" type="box" size="{_f(b.half_extents_m)}" '
        f'pos="{_f(b.board_centre_m)}" friction="0 0 0" '
        f'rgba="{_rgba(b.rgba)}"/>'
        f"</body></body>"
    )


class MujocoTerrain:
    """A built terrain in one MuJoCo model: drives the board (if any) each physics step."""

    def __init__(self, terrain: Terrain, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self.terrain = terrain
        self.model, self.data = model, data
        self._board: TiltingBoard | None = next(
            (b for b in terrain.bodies() if isinstance(b, TiltingBoard)), None)
        self.geom_ids = np.array([g for g in range(model.ngeom)
                                  if (model.geom(g).name or "").startswith(TERRAIN_GEOM_PREFIX)],
                                 dtype=int)
        if self._board is not None:
            ids = [model.joint(n).id for n in BOARD_JOINTS]
            self._qpos = np.array([model.jnt_qposadr[i] for i in ids])
            self._dof = np.array([model.jnt_dofadr[i] for i in ids])
            self._dt = float(model.opt.timestep)
            terrain.bind_joint_reader(self.joint_angles_rad)

    def update(self, time_s: float) -> None:
        """Board joint velocities for backend time ``time_s`` [s]: kp (target - q) / dt."""
        if self._board is None:
            return
        target = np.asarray(self.terrain.drive_targets_rad(time_s), dtype=float)
        q = self.data.qpos[self._qpos]
        self.data.qvel[self._dof] = self._board.position_gain * (target - q) / self._dt

    def joint_angles_rad(self) -> tuple[float, float]:
        """Present (roll, pitch) joint angles [rad] of the driven board."""
        if self._board is None:
            raise RuntimeError("this terrain has no driven joints")
        q = self.data.qpos[self._qpos]
        return float(q[0]), float(q[1])
