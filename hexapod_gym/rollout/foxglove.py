"""Foxglove-native messages of the rollout log: the robot's frames, its shape and its events.

The MCAP log (:mod:`hexapod_gym.rollout.log`) writes, beside its plot channels:

* ``/tf`` - one ``foxglove.FrameTransform`` per link per tick: ``world`` -> ``base_link`` (the
  IMU attitude, the estimated height), ``base_link`` -> ``<leg>_coxa`` -> ``<leg>_femur`` ->
  ``<leg>_tibia`` -> ``<leg>_foot`` from the present positions, with the frames of
  :func:`hexapod_gym.robot.kinematics.forward_kinematics` (so the foot frames sit where the
  controller's FK puts the feet);
* ``/robot`` - one ``foxglove.SceneUpdate`` at the start: a box per link, locked to its frame
  (Appendix C lengths, the URDF's body box), so Foxglove's 3D panel shows the robot move;
* ``/log`` - ``foxglove.Log`` for events (start, stop and its cause, safety events).

Messages are JSON with JSON-schema channels named after Foxglove's well-known schemas; the
schemas here are the subsets of the fields we write. Numpy only.

Why hand-written (issue 31): the Foxglove SDK (``foxglove-sdk`` 0.30.3 on PyPI, import
``foxglove``) ships the official schemas only as protobuf (``foxglove.messages.FrameTransform.
get_schema()``: encoding "protobuf", a FileDescriptorSet; ``.encode()`` gives protobuf bytes);
the JSON schemas are in the npm package ``@foxglove/schemas`` only. Taking the SDK's schemas
means protobuf messages: from its own native writer (``foxglove.open_mcap``) in place of the
log's crash-safe MCAP writer (:mod:`hexapod_gym.rollout.log`), or from ours with a 54 MB native
dependency for four message types, and the log's reader (rollout.log) and its tests decoding
protobuf instead of JSON. So the few fields we write stay here as JSON schemas, and
``tests/rollout/test_foxglove_schemas.py`` checks them field by field (names, types, nesting,
the Log levels) against the SDK's official definitions when the SDK is installed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from hexapod_gym.robot import geometry

#: Foxglove's Log levels.
LOG_LEVELS = {"debug": 1, "info": 2, "warning": 3, "error": 4, "fatal": 5}
#: Cross-section of the link boxes drawn in the 3D panel [m] (the AX-12A's 32 x 50 mm body,
#: roughly; drawing only).
LINK_SECTION_M = 0.03

_TIME = {"type": "object", "properties": {"sec": {"type": "integer"},
                                          "nsec": {"type": "integer"}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
#: JSON schemas of the Foxglove messages written (subsets of the well-known schemas).
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.FrameTransform": {
        "title": "foxglove.FrameTransform", "type": "object",
        "properties": {"timestamp": _TIME, "parent_frame_id": {"type": "string"},
                       "child_frame_id": {"type": "string"}, "translation": _VEC3,
                       "rotation": _QUAT}},
    "foxglove.FrameTransforms": {
        "title": "foxglove.FrameTransforms", "type": "object",
        "properties": {"transforms": {"type": "array", "items": {"$ref": "#/$defs/tf"}}},
        "$defs": {"tf": {"type": "object", "properties": {
            "timestamp": _TIME, "parent_frame_id": {"type": "string"},
            "child_frame_id": {"type": "string"}, "translation": _VEC3, "rotation": _QUAT}}}},
    "foxglove.Log": {
        "title": "foxglove.Log", "type": "object",
        "properties": {"timestamp": _TIME, "level": {"type": "integer"},
                       "message": {"type": "string"}, "name": {"type": "string"},
                       "file": {"type": "string"}, "line": {"type": "integer"}}},
    "foxglove.SceneUpdate": {
        "title": "foxglove.SceneUpdate", "type": "object",
        "properties": {"deletions": {"type": "array"}, "entities": {"type": "array", "items": {
            "type": "object", "properties": {
                "timestamp": _TIME, "frame_id": {"type": "string"}, "id": {"type": "string"},
                "lifetime": _TIME, "frame_locked": {"type": "boolean"},
                "cubes": {"type": "array", "items": {"type": "object", "properties": {
                    "pose": _POSE, "size": _VEC3, "color": _COLOR}}}}}}}},
}


def timestamp(t_s: float) -> dict[str, int]:
    """Foxglove ``Time`` of ``t_s`` [s] (>= 0)."""
    if not (t_s >= 0 and math.isfinite(t_s)):
        raise ValueError(f"timestamp must be finite and >= 0, got {t_s}")
    sec = math.floor(t_s)
    return {"sec": sec, "nsec": min(999_999_999, round((t_s - sec) * 1e9))}


def _quat_z(angle: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2))


def _quat_y(angle: float) -> tuple[float, float, float, float]:
    return (0.0, math.sin(angle / 2), 0.0, math.cos(angle / 2))


def link_transforms(joint_angles_rad: np.ndarray) -> list[tuple[str, str, tuple, tuple]]:
    """(parent, child, translation (x, y, z) [m], rotation (x, y, z, w)) of every leg link for
    (18,) joint angles [rad] (package convention, leg-major coxa/femur/tibia).

    Per leg, in the leg's vertical plane (x outwards, z up): the coxa frame at the mount,
    yawed by the mount angle plus the coxa angle; the femur frame L_c out, pitched by q_f; the
    tibia frame L_f along the femur, pitched by q_t + 90 deg (the tibia hangs down at
    q_f + q_t = 0); the foot L_t along the tibia - the chain of eq. (r, z) of
    :mod:`hexapod_gym.robot.kinematics`.
    """
    q = np.asarray(joint_angles_rad, dtype=float).reshape(geometry.N_LEGS, 3)
    if not np.all(np.isfinite(q)):
        raise ValueError("joint angles must be finite")
    out = []
    for i, leg in enumerate(geometry.LEG_NAMES):
        mx, my = (float(v) for v in geometry.COXA_MOUNT_XY_M[i])
        yaw = float(geometry.MOUNT_YAW_RAD[i]) + float(geometry.SIDE_SIGN[i]) * q[i, 0]
        out.append(("base_link", f"{leg}_coxa", (mx, my, -geometry.IMU_ABOVE_COXA_PLANE_M),
                    _quat_z(yaw)))
        out.append((f"{leg}_coxa", f"{leg}_femur", (geometry.COXA_LENGTH_M, 0.0, 0.0),
                    _quat_y(q[i, 1])))
        out.append((f"{leg}_femur", f"{leg}_tibia", (geometry.FEMUR_LENGTH_M, 0.0, 0.0),
                    _quat_y(q[i, 2] + math.pi / 2)))
        out.append((f"{leg}_tibia", f"{leg}_foot", (geometry.TIBIA_LENGTH_M, 0.0, 0.0),
                    (0.0, 0.0, 0.0, 1.0)))
    return out


def frame_transforms_message(t_s: float, quaternion_wxyz: np.ndarray, height_m: float,
                             joint_angles_rad: np.ndarray) -> dict[str, Any]:
    """One ``foxglove.FrameTransforms`` of a tick: world -> base_link (attitude, height) and
    every link."""
    w, x, y, z = (float(v) for v in quaternion_wxyz)
    h = float(height_m) if math.isfinite(height_m) else 0.0
    ts = timestamp(t_s)
    tfs = [("world", "base_link", (0.0, 0.0, h), (x, y, z, w)),
           *link_transforms(joint_angles_rad)]
    return {"transforms": [
        {"timestamp": ts, "parent_frame_id": p, "child_frame_id": c,
         "translation": dict(zip("xyz", (float(v) for v in tr))),
         "rotation": dict(zip("xyzw", (float(v) for v in rot)))} for p, c, tr, rot in tfs]}


def robot_scene_message(t_s: float = 0.0) -> dict[str, Any]:
    """``foxglove.SceneUpdate`` drawing the body and every link as boxes locked to their
    frames (the body box of the URDF, the link lengths of Appendix C)."""
    from hexapod_gym.robot.urdf import BODY_BOX_M

    ts = timestamp(t_s)
    s = LINK_SECTION_M

    def box(frame: str, length: float, rgba: tuple) -> dict[str, Any]:
        return {"timestamp": ts, "frame_id": frame, "id": frame, "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": True,
                "cubes": [{"pose": {"position": {"x": length / 2, "y": 0.0, "z": 0.0},
                                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                           "size": {"x": length, "y": s, "z": s},
                           "color": dict(zip("rgba", rgba))}]}

    body = {"timestamp": ts, "frame_id": "base_link", "id": "base_link",
            "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": True,
            "cubes": [{"pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                                "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                       "size": dict(zip("xyz", (float(v) for v in BODY_BOX_M))),
                       "color": {"r": 0.1, "g": 0.1, "b": 0.1, "a": 1.0}}]}
    entities = [body]
    for leg in geometry.LEG_NAMES:
        entities += [box(f"{leg}_coxa", geometry.COXA_LENGTH_M, (0.6, 0.6, 0.6, 1.0)),
                     box(f"{leg}_femur", geometry.FEMUR_LENGTH_M, (0.7, 0.7, 0.7, 1.0)),
                     box(f"{leg}_tibia", geometry.TIBIA_LENGTH_M, (0.8, 0.8, 0.8, 1.0))]
    return {"deletions": [], "entities": entities}


def log_message(t_s: float, level: str, message: str, name: str = "hexapod-gym") -> dict[str, Any]:
    """One ``foxglove.Log`` record; ``level`` one of :data:`LOG_LEVELS`."""
    if level not in LOG_LEVELS:
        raise ValueError(f"level must be one of {sorted(LOG_LEVELS)}, got {level!r}")
    return {"timestamp": timestamp(t_s), "level": LOG_LEVELS[level], "message": str(message),
            "name": name, "file": "", "line": 0}
