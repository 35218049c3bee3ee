"""Foxglove messages: the link frames chain to the controller's forward kinematics."""

import json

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


def test_a_simulated_rollout_log_has_foxglove_channels_at_simulated_time(tmp_path):
    """The log of a short simulated rollout: well-known schema names, one FrameTransforms per
    tick whose foot frames are the FK of the logged present positions, Log events, and
    message times equal to the ticks' simulated times."""
    pytest.importorskip("mcap", reason="the real extra (mcap)")
    from mcap.reader import make_reader

    from hexapod_gym.robot.servo_map import ticks_to_radians
    from hexapod_gym.rollout.run import main

    log = tmp_path / "run.mcap"
    assert main(["--backend", "sim", "--policy", "classical", "--seconds", "0.3",
                 "--log", str(log)]) == 0
    with open(log, "rb") as f:
        reader = make_reader(f)
        schemas = {c.topic: reader.get_summary().schemas[c.schema_id].name
                   for c in reader.get_summary().channels.values()}
        msgs = [(ch.topic, m.log_time, json.loads(m.data))
                for _, ch, m in reader.iter_messages()]
    assert schemas["/tf"] == "foxglove.FrameTransforms"
    assert schemas["/robot"] == "foxglove.SceneUpdate" and schemas["/log"] == "foxglove.Log"
    ticks = [(t, m) for topic, t, m in msgs if topic == "/hexapod/tick"]
    tfs = [(t, m) for topic, t, m in msgs if topic == "/tf"]
    assert len(tfs) == len(ticks) > 10
    for (t_tick, tick), (t_tf, tf) in zip(ticks, tfs):
        assert t_tick == t_tf == round(tick["t"] * 1e9)  # simulated time
        fk = forward_kinematics(
            ticks_to_radians(np.asarray(tick["present_ticks"], float)).reshape(6, 3))
        body = {t["child_frame_id"]: t for t in tf["transforms"]}
        base = body.pop("base_link")
        assert base["parent_frame_id"] == "world"
        _, p = _chain([t for t in tf["transforms"] if t["child_frame_id"] != "base_link"],
                      "LF_foot")
        np.testing.assert_allclose(p, fk[5], atol=1e-9)
    events = [m["message"] for topic, _, m in msgs if topic == "/log"]
    levels = {m["message"]: m["level"] for topic, _, m in msgs if topic == "/log"}
    assert any(e.startswith("control: policy classical") for e in events)
    assert levels["stop: completed"] == foxglove.LOG_LEVELS["info"]
