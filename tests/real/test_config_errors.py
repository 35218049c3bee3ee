"""Bad robot configs give one ConfigError naming the key and the problem, never a silent
wrong value or a raw ValueError."""

from __future__ import annotations

import pytest

from hexapod_gym.real.config import ConfigError, example_config_path, load_config

EXAMPLE = example_config_path().read_text()


def _load(tmp_path, text):
    p = tmp_path / "robot.yaml"
    p.write_text(text)
    return load_config(p)


def test_example_loads():
    cfg = load_config()
    assert cfg.bus.port == "/dev/ttyACM0" and cfg.imu.port == "/dev/ttyACM1"


@pytest.mark.parametrize(("old", "new", "match"), [
    # a duplicate key (YAML keeps the last one silently)
    ("  max_tilt_deg: 25 ", "  max_tilt_deg: 25\n  max_tilt_deg: 80 ", r"duplicate key 'max_tilt_deg' at line \d+ \(first at line \d+\)"),
    ("bus:\n", "bus:\n  port: /dev/ttyUSB9\n", r"duplicate key 'port'"),
    # one serial port for two devices
    ("port: /dev/ttyACM1", "port: /dev/ttyACM0", r"imu.port: port '/dev/ttyACM0' is already bus.port"),
    ("port: /dev/ttyACM3", "port: /dev/ttyACM2", r"force.daqs\[1\].port: port '/dev/ttyACM2' is already force.daqs\[0\].port"),
    # joint limits beyond the servo's 0..1023 ticks
    ("    tibia: [-60, 70]", "    tibia: [-60, 170]", r"joint_limits_deg.tibia: 170 deg maps to -?\d+ ticks .* outside the servo's 0..1023"),
    ("    coxa: [-60, 60]", "    coxa: [-200, 60]", r"joint_limits_deg.coxa: -200 deg"),
    # quoted numbers inside lists
    ("    coxa: [-60, 60]", "    coxa: ['-60', '60']", r"joint_limits_deg.coxa\[0\]: expected a number, got '-60' .*remove the quotes"),
    ("  voltage_range_v: [9.5, 12.6]", "  voltage_range_v: ['9.5', 12.6]", r"voltage_range_v\[0\]: expected a number, got '9.5'"),
    ("    imu_y_in_body: [1, 0, 0]", "    imu_y_in_body: [1, '0', 0]", r"mounting.imu_y_in_body\[1\]: expected a number, got '0'"),
    ("sensitivity: [398.16, 398.16, 398.16]", "sensitivity: ['398.16', 398.16, 398.16]", r"channels\[0\].sensitivity"),
    ("    RR: [8, 10, 12]", "    RR: ['8', 10, 12]", r"servo_ids.RR\[0\]: expected an integer, got '8'"),
    ("  max_tilt_deg: 25 ", "  max_tilt_deg: '25' ", r"max_tilt_deg: expected a number, got '25'"),
    # the schema's (pydantic's) own checks, named the same way
    ("    RR: [8, 10, 12]", "    RR: [8, 10]", r"bus.servo_ids.RR: too few items \(no \[2\]\)"),
    ("    RR: [8, 10, 12]", "    RX: [8, 10, 12]", r"bus.servo_ids: unknown key 'RX' \(should be 'RR'"),
    ("  max_tilt_deg: 25 ", "  max_tilt_deg: 100 ", r"safety.max_tilt_deg: Input should be less than or equal to 90, got 100"),
])
def test_bad_config_is_named(tmp_path, old, new, match):
    assert old in EXAMPLE
    with pytest.raises(ConfigError, match=match):
        _load(tmp_path, EXAMPLE.replace(old, new, 1))
