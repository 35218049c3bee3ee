"""Foxglove messages: the link frames chain to the controller's forward kinematics."""

import numpy as np
import pytest

from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import forward_kinematics, inverse_kinematics
from hexapod_gym.robot.rotations import matrix_from_quaternion_wxyz
from hexapod_gym.rollout import foxglove


def _chain(tfs: list[dict], child: str) -> tuple[np.ndarray, np.ndarray]:
    """World pose (R, p) of ``child`` from a list of FrameTransform dicts."""
    by_child = {t["child_frame_id"]: t for t in tfs}
    rot, pos = np.eye(3), np.zeros(3)
    chain = []
    while child in by_child:
        chain.append(by_child[child])
        child = by_child[child]["parent_frame_id"]
    for t in reversed(chain):
        q = t["rotation"]
        r = matrix_from_quaternion_wxyz(np.array([q["w"], q["x"], q["y"], q["z"]]))
        pos = pos + rot @ np.array([t["translation"][k] for k in "xyz"])
        rot = rot @ r
    return rot, pos


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_foot_frames_are_the_forward_kinematics(seed):
    rng = np.random.default_rng(seed)
    feet = geometry.initial_foot_positions_body() + rng.uniform(-0.02, 0.02, (6, 3))
    q = inverse_kinematics(feet).joint_angles_rad
    msg = foxglove.frame_transforms_message(1.25, np.array([1.0, 0.0, 0.0, 0.0]), 0.0, q)
    tfs = msg["transforms"]
    assert tfs[0]["timestamp"] == {"sec": 1, "nsec": 250_000_000}
    assert len(tfs) == 1 + 6 * 4
    fk = forward_kinematics(q)
    for i, leg in enumerate(geometry.LEG_NAMES):
        _, p = _chain(tfs, f"{leg}_foot")
        np.testing.assert_allclose(p, fk[i], atol=1e-12)


def test_scene_log_and_timestamps():
    scene = foxglove.robot_scene_message()
    frames = {e["frame_id"] for e in scene["entities"]}
    assert "base_link" in frames and len(frames) == 1 + 18
    assert foxglove.log_message(0.5, "error", "lost communication")["level"] == 4
    with pytest.raises(ValueError, match="level"):
        foxglove.log_message(0.0, "loud", "x")
    with pytest.raises(ValueError, match=">= 0"):
        foxglove.timestamp(-1.0)
    assert set(foxglove.SCHEMAS) >= {"foxglove.FrameTransforms", "foxglove.Log",
                                     "foxglove.SceneUpdate"}
