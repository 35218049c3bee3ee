"""SPEC §5 metrics and the step-response characterisation."""

import numpy as np
import pytest

from hexapod_gym.metrics import PostureTrace, roll_pitch_from_quaternion, step_response


def test_summary_of_a_known_trace():
    tr = PostureTrace()
    t = np.arange(0, 10, 0.01)
    roll = np.deg2rad(3.0) * np.sin(2 * np.pi * t)  # RMS 3/sqrt(2) deg, max 3 deg
    for ti, r in zip(t, roll):
        tr.append(ti, r, 0.0, 0.125, setpoints=(0.123, 0.0, 0.0), feet_in_contact=6,
                  xy_m=(0.01 * ti, 0.0))
    s = tr.summary()
    assert s["max_abs_roll_deg"] == pytest.approx(3.0, abs=1e-3)
    assert s["rms_roll_deg"] == pytest.approx(3.0 / np.sqrt(2), rel=1e-3)
    assert s["max_abs_pitch_deg"] == 0.0
    # |3 sin| <= 2 for asin(2/3)/(pi/2) of the time.
    assert s["fraction_within_2deg"] == pytest.approx(np.arcsin(2 / 3) / (np.pi / 2), abs=0.01)
    assert s["rms_height_error_mm"] == pytest.approx(2.0)
    assert s["distance_x_m"] == pytest.approx(0.0999, abs=1e-3)
    assert s["fell"] == 0.0
    assert tr.summary(start_s=5.0)["duration_s"] == pytest.approx(4.99)


def test_falls_are_detected():
    tr = PostureTrace()
    tr.append(0.0, 0.0, 0.0, 0.12)
    tr.append(0.01, np.deg2rad(31), 0.0, 0.12)
    assert tr.fell()
    tr2 = PostureTrace()
    tr2.append(0.0, 0.0, 0.0, 0.12, body_on_ground=True)
    assert tr2.summary()["fell"] == 1.0


def test_empty_trace_raises():
    with pytest.raises(ValueError, match="empty"):
        PostureTrace().summary()


def test_step_response_of_a_first_order_lag():
    tau = 0.4
    t = np.arange(0, 6, 0.001)
    y = np.where(t < 1.0, 0.0, 0.01 * (1 - np.exp(-(t - 1.0) / tau)))
    r = step_response(t, y, 1.0, 6.0, 0.0, 0.01)
    assert r.rise_time_s == pytest.approx(tau * np.log(9), rel=1e-2)  # 10-90 % of a lag
    assert r.overshoot == 0.0
    assert abs(r.steady_state_error) < 1e-6
    down = step_response(t, -y, 1.0, 6.0, 0.0, -0.01)  # a negative step is normalised too
    assert down.rise_time_s == pytest.approx(r.rise_time_s)


def test_roll_pitch_signs():
    a = np.deg2rad(5.0)
    about_x = np.array([np.cos(a / 2), np.sin(a / 2), 0, 0])  # left side up
    about_y = np.array([np.cos(a / 2), 0, np.sin(a / 2), 0])  # right-handed +y: nose down
    assert roll_pitch_from_quaternion(about_x)[0] == pytest.approx(a)
    assert roll_pitch_from_quaternion(about_y)[1] == pytest.approx(a)
