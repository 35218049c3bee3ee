"""Rebuildable testbeds: a terrain as an STL mesh and a block field as a cut list.

* :func:`terrain_triangles` / :func:`write_stl`: a block field's blocks as closed boxes (each
  block from the cavity floor, 1.6 cm below the platform surface, to its top: the Appendix E-2
  geometry, in the world frame of the simulator), a heightfield as one closed solid (its
  surface, side walls and a flat bottom ``HEIGHTFIELD_BASE_M`` under its lowest point), and
  other boxes as they are (infinite planes are left out). Binary or ASCII STL, metres.
  Neighbouring blocks are ``gap_m`` apart (each shrunk by half of it on every side): the
  boxes stay disjoint, so the mesh is a set of watertight shells whose volume is the blocks'.
* :func:`write_cut_list`: the block heights [cm] as the CSV grid that
  :meth:`~hexapod_gym.terrain.blocks.BlockField.from_csv` reads back (the Table E.1 convention:
  top = height - 1.6 cm above the platform, rows along +x, columns along -y), with comment
  lines giving the block side and, per height, the count and a stack of the 10 / 30 / 50 mm
  foam sheets the dissertation cut its blocks from (Appendix E-2).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from hexapod_gym.terrain.base import Box, BoxCompound, Heightfield, Plane, Terrain
from hexapod_gym.terrain.blocks import FRAME_DEPTH_M, BlockField

#: Clearance between neighbouring blocks in the STL [m] (module docstring): within the
#: waterjet cut's tolerance, far below the 10 mm foot radius.
DEFAULT_GAP_M = 0.0005
#: Thickness of a heightfield solid under its lowest point [m].
HEIGHTFIELD_BASE_M = 0.01
#: Foam sheet thicknesses the blocks were stacked from [cm] (Appendix E-2: 10, 30, 50 mm).
SHEETS_CM = (5.0, 3.0, 1.0)

# The 12 triangles of a box with corners indexed by (x, y, z) bits, outward (counter-clockwise).
_BOX_FACES = np.array([
    [0, 2, 3], [0, 3, 1],  # -z
    [4, 5, 7], [4, 7, 6],  # +z
    [0, 1, 5], [0, 5, 4],  # -y
    [2, 6, 7], [2, 7, 3],  # +y
    [0, 4, 6], [0, 6, 2],  # -x
    [1, 3, 7], [1, 7, 5],  # +x
])
# corner k: x bit = k & 1, y bit = (k >> 1) & 1, z bit = (k >> 2) & 1
_CORNER_BITS = np.array([[k & 1, (k >> 1) & 1, (k >> 2) & 1] for k in range(8)], dtype=float)


def box_triangles(half_extents_m, centre_m, yaw_rad: float = 0.0) -> np.ndarray:
    """(12, 3, 3) outward triangles of a box [m]."""
    h = np.asarray(half_extents_m, dtype=float)
    local = (2 * _CORNER_BITS - 1) * h
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    corners = local @ rot.T + np.asarray(centre_m, dtype=float)
    return corners[_BOX_FACES]


def block_boxes(field: BlockField, gap_m: float = DEFAULT_GAP_M) -> list[tuple[tuple, tuple]]:
    """(half extents, centre) [m] of every block higher than 0 (cavity floor to top), shrunk by
    ``gap_m / 2`` on each side."""
    if not 0 <= gap_m < field.block_size_m:
        raise ValueError(f"gap_m must be in [0, block size), got {gap_m}")
    tops = field.block_top_m()
    out = []
    for i, j in zip(*np.nonzero(field.heights_cm > 0)):
        x, y = field.block_centre_xy_m(int(i), int(j))
        half_h = (tops[i, j] + FRAME_DEPTH_M) / 2
        half = (field.block_size_m / 2 - gap_m / 2, field.block_size_m / 2 - gap_m / 2, half_h)
        out.append((half, (x, y, -FRAME_DEPTH_M + half_h)))
    return out


def heightfield_triangles(hf: Heightfield, base_m: float = HEIGHTFIELD_BASE_M) -> np.ndarray:
    """A closed solid under a heightfield: surface (two triangles per cell, as PyBullet),
    side walls, and a bottom at ``min - base_m`` (per cell, so every edge has two faces)."""
    h = hf.heights_m
    nx, ny = h.shape
    xs = hf.origin_xy_m[0] + hf.spacing_m * np.arange(nx)
    ys = hf.origin_xy_m[1] + hf.spacing_m * np.arange(ny)
    z0 = float(h.min()) - base_m
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    top = np.stack([X, Y, h], axis=-1)
    bot = np.stack([X, Y, np.full_like(h, z0)], axis=-1)
    a, b = top[:-1, :-1], top[1:, :-1]
    c, d = top[1:, 1:], top[:-1, 1:]
    tris = [np.stack([a, b, c], -2), np.stack([a, c, d], -2)]
    a, b = bot[:-1, :-1], bot[1:, :-1]
    c, d = bot[1:, 1:], bot[:-1, 1:]
    tris += [np.stack([a, c, b], -2), np.stack([a, d, c], -2)]
    out = [t.reshape(-1, 3, 3) for t in tris]

    def wall(t_line, b_line, outward_flip):
        p0, p1 = t_line[:-1], t_line[1:]
        q0, q1 = b_line[:-1], b_line[1:]
        t1, t2 = np.stack([q0, q1, p1], -2), np.stack([q0, p1, p0], -2)
        if outward_flip:
            t1, t2 = t1[:, ::-1], t2[:, ::-1]
        return [t1, t2]

    out += wall(top[:, 0], bot[:, 0], False)      # y = y0 side, along +x
    out += wall(top[:, -1], bot[:, -1], True)     # y = y1 side
    out += wall(top[0, :], bot[0, :], True)       # x = x0 side, along +y
    out += wall(top[-1, :], bot[-1, :], False)    # x = x1 side
    return np.concatenate(out)


def terrain_triangles(terrain: Terrain, gap_m: float = DEFAULT_GAP_M) -> np.ndarray:
    """(n, 3, 3) triangles [m] of ``terrain`` (module docstring); ValueError if it has none."""
    if isinstance(terrain, BlockField):
        boxes = block_boxes(terrain, gap_m)
        if not boxes:
            raise ValueError("the block field has no block higher than 0 cm: nothing to export")
        return np.concatenate([box_triangles(h, c) for h, c in boxes])
    parts = []
    for body in terrain.bodies():
        if isinstance(body, Box):
            parts.append(box_triangles(body.half_extents_m, body.centre_m, body.yaw_rad))
        elif isinstance(body, BoxCompound):
            parts += [box_triangles(h, c) for h, c in body.boxes]
        elif isinstance(body, Heightfield):
            parts.append(heightfield_triangles(body))
        elif isinstance(body, Plane):
            continue  # infinite
        else:
            raise TypeError(f"{type(terrain).__name__}: cannot export a {type(body).__name__}")
    if not parts:
        raise ValueError(f"{type(terrain).__name__} has only infinite planes: nothing to export")
    return np.concatenate(parts)


def _normals(tris: np.ndarray) -> np.ndarray:
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.where(length > 0, length, 1.0)


def write_stl(triangles: np.ndarray, path: str | Path, ascii: bool = False,
              name: str = "hexapod_gym_terrain") -> Path:
    """Write (n, 3, 3) triangles [m] as binary (default) or ASCII STL."""
    tris = np.asarray(triangles, dtype=float)
    if tris.ndim != 3 or tris.shape[1:] != (3, 3) or not np.all(np.isfinite(tris)):
        raise ValueError(f"triangles must be a finite (n, 3, 3) array, got {tris.shape}")
    p = Path(path)
    normals = _normals(tris)
    if ascii:
        lines = [f"solid {name}"]
        for nrm, t in zip(normals, tris):
            lines.append(f"  facet normal {nrm[0]:.6e} {nrm[1]:.6e} {nrm[2]:.6e}")
            lines.append("    outer loop")
            lines += [f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}" for v in t]
            lines += ["    endloop", "  endfacet"]
        lines.append(f"endsolid {name}")
        p.write_text("\n".join(lines) + "\n")
        return p
    records = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")])
    records["n"], records["v"] = normals, tris
    header = name.encode("ascii", "replace")[:80].ljust(80, b" ")
    with p.open("wb") as f:
        f.write(header)
        f.write(struct.pack("<I", len(tris)))
        f.write(records.tobytes())
    return p


def sheet_stack_cm(height_cm: float) -> tuple[list[float], float]:
    """Greedy stack of the 5 / 3 / 1 cm sheets for a block height [cm], and what is left
    (< 1 cm: trimmed or shimmed)."""
    left, stack = float(height_cm), []
    for s in SHEETS_CM:
        while left >= s - 1e-9:
            stack.append(s)
            left -= s
    return stack, round(left, 6)


def write_cut_list(field: BlockField, path: str | Path) -> Path:
    """The block field's heights [cm] as a CSV grid :meth:`BlockField.from_csv` reads back,
    with comment lines (module docstring)."""
    p = Path(path)
    h = field.heights_cm
    lines = [
        ("# hexapod_gym block field cut list: block heights [cm], rows along +x (walking "
         "direction), columns along -y (column 1 on the left)"),
        (f"# square blocks of {100 * field.block_size_m:g} cm, set in a "
         f"{100 * FRAME_DEPTH_M:g} cm deep cavity: block top = height - 1.6 cm above the "
         "platform (Appendix E-2)"),
    ]
    values, counts = np.unique(h[h > 0], return_counts=True)
    for v, n in zip(values, counts):
        stack, left = sheet_stack_cm(float(v))
        sheets = " + ".join(f"{s:g}" for s in stack) or "none"
        lines.append(f"# {v:g} cm: {n} block(s); sheets {sheets} cm"
                     + (f", {10 * left:g} mm left to trim/shim" if left > 0 else ""))
    lines += [",".join(f"{x:g}" for x in row) for row in h]
    p.write_text("\n".join(lines) + "\n")
    return p
