"""Byte-level encoders and decoders of hexapod_gym.real against the examples of
shared/reference/protocols.md, the frame mapping of §5.2.3 / Appendix D, config loading,
safety helpers and policy loading. No serial ports, no threads."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import numpy as np
import pytest

from hexapod_gym.control.posture import roll_pitch_from_quaternion
from hexapod_gym.policies.robot import PolicyLoadError, load_rollout_policy
from hexapod_gym.real import dynamixel_protocol as dp
from hexapod_gym.real import imu as gx3
from hexapod_gym.real import optoforce as of
from hexapod_gym.real.config import ConfigError, SafetySection, load_config, parse_config
from hexapod_gym.real.safety import GoalGuard, LostCommunication, TiltCutoff, Watchdog, check_tilt

H = bytes.fromhex


# ---------------------------------------------------------------------- Dynamixel
def test_ping_and_status_examples():
    assert dp.ping_packet(1) == H("FF FF 01 02 01 FB")
    assert dp.status_packet(1) == H("FF FF 01 02 00 FC")
    pkt = dp.parse_packet(H("FF FF 01 02 00 FC"))
    assert (pkt.servo_id, pkt.error, pkt.params) == (1, 0, b"")


def test_sync_write_example():
    pkt = dp.sync_write_packet(0x1E, 4, {0: [0x10, 0x00, 0x50, 0x01], 1: [0x20, 0x02, 0x60, 0x03]})
    assert pkt == H("FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67")


def test_goal_words_little_endian():
    pkt = dp.sync_write_packet(dp.ADDR_GOAL_POSITION, 2, dict(zip([8, 10], dp.words_le([512, 1023]))))
    assert pkt[5:] == H("1E 02 08 00 02 0A FF 03") + pkt[-1:]
    assert dp.parse_packet(pkt).code == dp.INST_SYNC_WRITE


def test_sync_read_request_and_reply():
    req = dp.sync_read_packet(dp.ADDR_PRESENT_POSITION, 2, [1, 2, 3])
    assert req[:7] == H("FF FF FD 07 84 24 02") and req[7:10] == bytes([1, 2, 3])
    assert dp.parse_packet(req).servo_id == dp.USB2AX_ID
    reply = dp.status_packet(dp.USB2AX_ID, 0, H("00 02 FF FF FF 03"))
    pkt = dp.parse_packet(reply)
    assert pkt.servo_id == 0xFD and reply[3] == 2 * 3 + 2
    values, valid = dp.decode_sync_read(pkt.params, 3, 2)
    assert valid.tolist() == [True, False, True]
    assert values.tolist() == [512, 0, 1023]  # the FF slot is 0 and invalid, never 0xFFFF


def test_sync_read_limit_and_errors():
    with pytest.raises(dp.ProtocolError, match="USB2AX limit"):
        dp.sync_read_packet(36, 2, list(range(120)))
    with pytest.raises(dp.ProtocolError, match="bad checksum"):
        dp.parse_packet(H("FF FF 01 02 00 FD"))
    with pytest.raises(dp.ProtocolError, match="expected 2 x 2"):
        dp.decode_sync_read(b"\x00\x02\x00", 2, 2)


def test_split_packets_resynchronises():
    buf = bytearray(H("00 13 FF FF FF 01 02 00 FC FF FF 02 03 00"))
    out = dp.split_packets(buf)
    assert out == [H("FF FF 01 02 00 FC")]
    assert bytes(buf) == H("FF FF 02 03 00")  # partial packet kept
    buf += H("05 F5")
    assert dp.split_packets(buf) == [H("FF FF 02 03 00 05 F5")]
    assert dp.error_names(0b0010_0100) == ["overheating", "overload"]
    assert dp.decode_load(0x400 | 512) == pytest.approx(-512 / 1023)


# ---------------------------------------------------------------------- 3DM-GX3-25
def test_gx3_commands_and_c8_roundtrip():
    assert gx3.continuous_mode_command(0xC8) == H("C4 C1 29 C8")
    assert gx3.STOP_CONTINUOUS == H("FA 75 B4")
    m = np.eye(3)
    frame = gx3.encode_c8([0, 0, -1], [0.1, -0.2, 0.3], m, 62500)
    assert len(frame) == 67 and frame[0] == 0xC8
    assert struct.unpack(">H", frame[-2:])[0] == sum(frame[:-2]) & 0xFFFF
    s = gx3.decode_reply(frame)
    assert s.timer_s == pytest.approx(1.0)
    np.testing.assert_allclose(s.angular_rate_rad_s, [0.1, -0.2, 0.3], rtol=1e-6)
    bad = frame[:-1] + bytes([frame[-1] ^ 1])
    with pytest.raises(ValueError, match="bad checksum"):
        gx3.decode_reply(bad)
    assert len(gx3.encode_c5(m, 0)) == 43
    assert len(gx3.continuous_mode_ack(0xC8, 5)) == 8


def test_gx3_stream_parser_skips_garbage_and_bad_frames():
    p = gx3.Gx3StreamParser()
    good = gx3.encode_c8([0, 0, -1], [0, 0, 0], np.eye(3), 1)
    bad = good[:-1] + bytes([good[-1] ^ 0xFF])
    stream = gx3.continuous_mode_ack(0xC8, 0) + b"\x00\x12" + bad + good
    out = p.feed(stream[:30]) + p.feed(stream[30:])
    assert len(out) == 1 and out[0].timer_ticks == 1
    assert p.acks == 1 and p.bad_frames >= 1


def _m_nose_down(theta: float) -> np.ndarray:
    """M of a level-heading IMU (x north) whose y axis (robot forward) dips by theta: rows are
    the IMU axes in NED coordinates (Diebel / MicroStrain: v_I = M v_N)."""
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[1, 0, 0], [0, c, s], [0, -s, c]], float)


def _m_left_up(phi: float) -> np.ndarray:
    """M when the IMU x axis (robot left) rises by phi."""
    c, s = math.cos(phi), math.sin(phi)
    return np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]], float)


def test_frame_mapping_signs_from_first_principles():
    """Nose down = positive pitch, left side up = positive roll (§5.2.1), through eq 5.21-5.22
    and through the quaternion path the controller uses."""
    th = math.radians(7.0)
    for m, want in ((_m_nose_down(th), (0.0, th)), (_m_left_up(th), (th, 0.0))):
        assert gx3.roll_pitch_eq_5_21(m) == pytest.approx(want, abs=1e-12)
        q = gx3.quaternion_wxyz_from_matrix(gx3.body_rotation_in_world(m))
        assert roll_pitch_from_quaternion(q) == pytest.approx(want, abs=1e-9)
    # Level: identity.
    q = gx3.quaternion_wxyz_from_matrix(gx3.body_rotation_in_world(np.eye(3)))
    np.testing.assert_allclose(q, [1, 0, 0, 0], atol=1e-12)
    # A rate about the IMU x axis (robot left) is a pitch rate of {B}.
    s = gx3.to_body(gx3.Gx3Sample(np.zeros(3), np.array([0.5, 0, 0]), np.eye(3), 0))
    np.testing.assert_allclose(s.angular_rate_rad_s, [0, 0.5, 0])


def test_eq_5_21_is_zxy_of_body_and_zyx_to_second_order():
    rng = np.random.default_rng(0)
    for _ in range(20):
        roll, pitch, yaw = rng.uniform(-0.3, 0.3, 3)
        # R_WB = Rz(yaw) Rx(roll) Ry(pitch): ZXY Euler angles of {B}.
        r_wb = _rz(yaw) @ _rx(roll) @ _ry(pitch)
        m = gx3.imu_matrix_from_body_rotation(r_wb)
        assert gx3.roll_pitch_eq_5_21(m) == pytest.approx((roll, pitch), abs=1e-9)
        np.testing.assert_allclose(gx3.body_rotation_in_world(m), r_wb, atol=1e-9)
    r5 = math.radians(5.0)
    m = gx3.imu_matrix_from_body_rotation(_rz(0.4) @ _ry(r5) @ _rx(r5))  # ZYX 5 + 5 deg
    zyx = roll_pitch_from_quaternion(gx3.quaternion_wxyz_from_matrix(gx3.body_rotation_in_world(m)))
    assert zyx == pytest.approx((r5, r5), abs=1e-9)
    assert np.degrees(np.abs(np.subtract(gx3.roll_pitch_eq_5_21(m), zyx))).max() < 0.1


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_mounting_validation():
    with pytest.raises(ValueError, match="not a rotation"):
        gx3.validate_mounting(np.diag([1.0, 1.0, -1.0]))  # a reflection


# ---------------------------------------------------------------------- OptoForce
def test_optoforce_config_frame():
    # AA 00 32 03, SPEED 1 (1000 Hz), FILTER 4 (15 Hz), ZERO 0; checksum 0x00E4 = sum of 7 bytes.
    assert of.config_frame(1000, 15, False) == H("AA 00 32 03 01 04 00 00 E4")
    assert of.config_frame(100, 15, True) == H("AA 00 32 03 0A 04 FF 01 EC")
    assert of.parse_config_frame(of.config_frame(333, 50, True)) == (333, 50, True)
    with pytest.raises(ValueError, match="speed_hz"):
        of.config_frame(500, 15)


def test_optoforce_frame_roundtrip_and_status():
    counts = np.arange(12).reshape(4, 3) * 100 - 300
    f = of.encode_frame(7, 0, counts)
    assert len(f) == 34 and f[:4] == H("AA 07 08 1C")
    d = of.decode_frame(f)
    assert d.counter == 7 and d.ok and (d.counts == counts).all()
    err = of.decode_frame(of.encode_frame(8, 1 << 10, counts))
    assert not err.ok
    over = of.decode_frame(of.encode_frame(9, 1 << 6, counts))
    assert over.ok and over.overloaded
    with pytest.raises(ValueError, match="bad checksum"):
        of.decode_frame(f[:-1] + bytes([f[-1] ^ 1]))


def test_optoforce_parser_resync():
    p = of.DaqStreamParser()
    a = of.encode_frame(1, 0, np.ones((4, 3)))
    b = of.encode_frame(2, 0, 2 * np.ones((4, 3)))
    bad = b[:-1] + bytes([b[-1] ^ 0x10])
    frames = p.feed(b"\xaa\x00\x50" + a[:20]) + p.feed(a[20:] + bad + b)
    assert [x.counter for x in frames] == [1, 2]
    assert p.bad_frames == 1


# ---------------------------------------------------------------------- config
def test_example_config_matches_platform_and_dissertation():
    cfg = load_config()
    assert cfg.control_period_s == 0.01
    assert cfg.bus.servo_ids == (8, 10, 12, 14, 16, 18, 2, 4, 6, 7, 9, 11, 13, 15, 17, 19, 3, 5)
    assert cfg.bus.settings.return_delay == 0  # §4.3.2.1
    assert cfg.force.speed_hz == 1000 and cfg.force.filter_hz == 15  # §4.3.2.3
    assert cfg.force.daqs[0].channels[0].sensitivity[2] == 398.16  # Appendix A-2, ISE0A019
    np.testing.assert_array_equal(np.array(cfg.imu.mounting), gx3.STOCK_R_BI)
    t = np.arange(100, 118)
    np.testing.assert_array_equal(cfg.from_raw_ticks(cfg.to_raw_ticks(t)), t)


def _cfg_dict():
    import yaml

    from hexapod_gym.real.config import example_config_path

    return yaml.safe_load(example_config_path().read_text())


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d["bus"].pop("port"), "bus: missing key 'port'"),
        (lambda d: d["bus"]["servo_ids"].__setitem__("RR", [8, 10, 14]), "duplicate id"),
        (lambda d: d["bus"].__setitem__("baudrate", 1200), "bootloader"),
        (lambda d: d["bus"].__setitem__("colour", "red"), "unknown key"),
        (lambda d: d["imu"]["mounting"].__setitem__("imu_z_in_body", [0, 0, 1]), "not a rotation"),
        (lambda d: d["force"]["daqs"][1]["channels"].__setitem__(2, None), "no force sensor channel for leg"),
        (lambda d: d["force"].__setitem__("speed_hz", 500), "speed_hz"),
        (lambda d: d["bus"]["signs"].__setitem__("LF", [1, 2, 1]), "+1 or -1"),
    ],
)
def test_bad_configs_name_the_problem(edit, message):
    d = _cfg_dict()
    edit(d)
    with pytest.raises(ConfigError, match=message.replace("+", r"\+")):
        parse_config(d, "test.yaml")


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.yaml")


def test_signs_and_offsets():
    d = _cfg_dict()
    d["bus"]["signs"]["RR"] = [-1, 1, 1]
    d["bus"]["offsets_ticks"]["RR"] = [5, -3, 0]
    cfg = parse_config(d)
    raw = cfg.to_raw_ticks(np.full(18, 600))
    assert raw[:3].tolist() == [512 - 88 + 5, 600 - 3, 600]
    assert cfg.from_raw_ticks(raw)[:3].tolist() == [600, 600, 600]


# ---------------------------------------------------------------------- safety, policy
def test_goal_guard_clamps_and_slews():
    s = SafetySection()
    guard = GoalGuard(s, 0.01)
    lo, hi = s.tick_limits()
    guard.reset(np.full(18, 512))
    out, n = guard(np.full(18, 1023))
    assert (out - 512).max() == 20 and n == 18  # 2000 ticks/s x 10 ms
    for _ in range(200):
        out, _ = guard(np.full(18, 1023))
    assert (out <= hi).all() and (out == np.minimum(hi, 1023)).all()
    standing = load_rollout_policy("classical").standing_goal_ticks()
    assert ((standing >= lo) & (standing <= hi)).all()


def test_watchdog_and_tilt():
    w = Watchdog(3)
    w.update(False)
    w.update(False)
    w.update(True)
    w.update(False)
    w.update(False)
    with pytest.raises(LostCommunication, match="3 consecutive"):
        w.update(False, "imu invalid")
    check_tilt(0.1, -0.1, 25.0)
    with pytest.raises(TiltCutoff, match="pitch -26"):
        check_tilt(0.0, math.radians(-26), 25.0)


def test_policy_loading(tmp_path):
    assert load_rollout_policy("classical").name == "classical"
    assert load_rollout_policy("uncompensated", "walking").controller.mode == "uncompensated"
    with pytest.raises(PolicyLoadError, match="no such file"):
        load_rollout_policy(str(tmp_path / "model.zip"))
    (tmp_path / "model.zip").write_bytes(b"PK")  # .zip: a trained residual model (its own tests)
    with pytest.raises(PolicyLoadError, match="no provenance.json"):
        load_rollout_policy(str(tmp_path / "model.zip"))
    (tmp_path / "model.onnx").write_bytes(b"x")
    with pytest.raises(PolicyLoadError, match="unsupported policy file type"):
        load_rollout_policy(str(tmp_path / "model.onnx"))


def test_safety_section_replace_keeps_limits():
    s = replace(SafetySection(), max_tilt_deg=10.0)
    assert s.tick_limits()[0].shape == (18,)
