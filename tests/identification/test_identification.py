"""Plant identification (hexapod_gym.identification): protocol, fits, loop prediction, backends."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hexapod_gym.identification import (
    IdentificationProtocol,
    IdentificationRecord,
    extract_features,
    force_loop_spectral_radius,
    max_stable_gain,
)
from hexapod_gym.identification.__main__ import loop_prediction, main, simulate
from hexapod_gym.identification.fit import fit_first_order_step
from hexapod_gym.identification.protocol import tripod_signs
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import forward_kinematics
from hexapod_gym.robot.servo_map import ticks_to_radians


@pytest.fixture(scope="module")
def factory():
    """The experiment on the simulated factory AX-12A at the 10 ms loop, and its features."""
    rec = simulate(0.01)
    return rec, extract_features(rec)


def test_protocol_rejects_unsafe_or_unusable_offsets():
    with pytest.raises(ValueError, match="within"):
        IdentificationProtocol(offsets_m=(0.0, 0.006, -0.002))
    with pytest.raises(ValueError, match="finite"):
        IdentificationProtocol(offsets_m=(0.0, float("nan"), -0.002))
    with pytest.raises(ValueError, match="distinct"):
        IdentificationProtocol(offsets_m=(0.0, 0.001, 0.001, 0.0))
    with pytest.raises(ValueError, match="static_window_s"):
        IdentificationProtocol(hold_s=0.3, static_window_s=0.4)


def test_protocol_pushes_tripod_a_down_and_b_up():
    p = IdentificationProtocol()
    assert p.offset_at(0.5) == 0.0 and p.offset_at(p.lead_s + p.hold_s + 0.01) == 0.001
    assert p.duration_s == pytest.approx(p.lead_s + 6 * p.hold_s)
    z0 = forward_kinematics(ticks_to_radians(p.goal_ticks(0.0)).reshape(6, 3))[:, 2]
    z2 = forward_kinematics(ticks_to_radians(p.goal_ticks(0.002)).reshape(6, 3))[:, 2]
    # tripod A's feet 2 mm lower in {B}, B's 2 mm higher (within a tick's resolution)
    np.testing.assert_allclose(z2 - z0, -0.002 * tripod_signs(), atol=4e-4)


def test_record_rejects_bad_force_readings():
    rec = IdentificationRecord(IdentificationProtocol(), 0.01)
    goal = np.full(18, 512)
    with pytest.raises(ValueError, match="finite"):
        rec.append(0.0, 0.0, goal, goal, np.full((6, 3), np.nan))
    with pytest.raises(ValueError, match="shape"):
        rec.append(0.0, 0.0, goal, goal, np.zeros((6, 2)))


def test_first_order_fit_recovers_a_known_response():
    period, t0 = 0.01, 0.1
    t = np.arange(0.0, 0.6, period)
    dead, tau, gain = 0.02, 0.035, -2.5
    y = 1.0 + gain * np.where(t > t0 + dead, -np.expm1(-(t - t0 - dead) / tau), 0.0)
    y += np.random.default_rng(0).normal(0, 0.005, t.size)
    fit = fit_first_order_step(t, y, t0, period)
    assert fit.dead_time_s == pytest.approx(dead)
    assert fit.tau_s == pytest.approx(tau, rel=0.1)
    assert fit.gain == pytest.approx(gain, rel=0.02) and fit.y0 == pytest.approx(1.0, abs=0.01)
    with pytest.raises(ValueError):
        fit_first_order_step(t, y[:-1], t0, period)


def test_loop_spectral_radius_matches_the_closed_form():
    period, tau = 0.01, 0.03
    a = math.exp(-period / tau)
    for gain in (0.5, 3.0):  # no dead time: the one root is a - (1 - a) g
        assert force_loop_spectral_radius(gain, tau, 0.0, period) == pytest.approx(
            abs(a - (1 - a) * gain))
    # ... so the largest stable gain is (1 + a) / (1 - a); a dead time lowers it
    assert max_stable_gain(tau, 0.0, period) == pytest.approx((1 + a) / (1 - a), rel=1e-6)
    assert max_stable_gain(tau, 2 * period, period) < max_stable_gain(tau, 0.0, period)
    with pytest.raises(ValueError):
        force_loop_spectral_radius(1.0, 0.0, 0.0, period)


def test_features_follow_the_plant_knobs(factory):
    _, f32 = factory
    soft = extract_features(simulate(0.01, compliance_slope_ticks=128.0))
    late = extract_features(simulate(0.01, latency_steps=2))
    slow = extract_features(simulate(0.01, response_s=0.05))
    assert soft.tripod_stiffness_n_per_m < f32.tripod_stiffness_n_per_m / 3
    femur_sag = lambda f: np.mean(np.abs(f.sag_ticks[1::3]))
    assert femur_sag(soft) > 3.5 * femur_sag(f32)  # sag ~ compliance slope
    assert late.dead_time_s == pytest.approx(f32.dead_time_s + 0.02)
    assert slow.tau_s > f32.tau_s + 0.015
    assert late.tripod_stiffness_n_per_m == pytest.approx(f32.tripod_stiffness_n_per_m, rel=0.02)


def test_compliance_fit_recovers_the_servos_slope(factory):
    """Servo error against the torque the measured 3-axis foot forces impose: the fit lands on
    the simulated servos' compliance slope register step (and within 25 % of it below 128)."""
    _, f32 = factory
    assert f32.compliance.snapped_compliance_slope_ticks == 32
    assert f32.compliance.compliance_slope_ticks == pytest.approx(32, rel=0.25)
    assert f32.compliance.n_servos >= 6 and f32.compliance.rms_ticks < 1.0
    f64 = extract_features(simulate(0.01, compliance_slope_ticks=64.0))
    assert f64.compliance.snapped_compliance_slope_ticks == 64
    assert f64.compliance.compliance_slope_ticks == pytest.approx(64, rel=0.25)


def test_compliance_fit_needs_loaded_servos():
    from hexapod_gym.identification.fit import StaticPoint, fit_compliance_slope

    idle = [StaticPoint(d, np.full(18, 512.0), np.full(18, 512.0), np.zeros((6, 3)))
            for d in (0.0, 0.001, -0.001)]
    with pytest.raises(ValueError, match="loaded servos"):
        fit_compliance_slope(idle)


def test_prediction_agrees_with_the_standing_controller_on_the_sim(factory):
    """The factory plant predicts an unstable force loop with the Table 6.2 K_P and the standing
    controller does chatter on it; the slope-128 plant predicts a stable one and chatters far
    less (raw foot-force spread over the second half of 2 s of compensated standing)."""
    from hexapod_gym.tools.servo_sensitivity import stand

    k_p = 5e-3
    _, f32 = factory
    soft = extract_features(simulate(0.01, compliance_slope_ticks=128.0))
    assert loop_prediction(f32, k_p)["spectral_radius"] > 1.5
    assert loop_prediction(soft, k_p)["spectral_radius"] < 1.0
    assert loop_prediction(f32, k_p)["max_stable_k_p_m_per_n"] < k_p
    chatter_32 = stand(32.0, 2.0)["force_std_n"]
    chatter_128 = stand(128.0, 2.0)["force_std_n"]
    assert chatter_32 > 1.5 and chatter_128 < 0.5 * chatter_32


def test_record_round_trip_and_cli(factory, tmp_path, capsys):
    rec, f = factory
    path = tmp_path / "id.npz"
    rec.save(path)
    again = extract_features(IdentificationRecord.load(path))
    assert again.tripod_stiffness_n_per_m == pytest.approx(f.tripod_stiffness_n_per_m)
    out_json = tmp_path / "f.json"
    assert main(["--from-record", str(path), "--json", str(out_json)]) == 0
    text = capsys.readouterr().out
    assert "tripod-mode stiffness k [N/m]" in text and "sim, factory AX-12A" in text
    data = json.loads(out_json.read_text())
    assert data["sim, factory AX-12A"]["spectral_radius"] > 1.0
    from hexapod_gym.cli import main as cli_main

    assert cli_main(["identify", "--from-record", str(path)]) == 0
    assert "largest stable K_P" in capsys.readouterr().out
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a record")
    assert main(["--from-record", str(bad)]) == 2
    assert "error" in capsys.readouterr().err
    assert main(["--offsets-mm", "0", "9", "-1"]) == 2  # beyond the 5 mm the protocol allows
    assert "within" in capsys.readouterr().err


def test_emulated_robot_rollout_measures_what_the_sim_does(factory):
    """The real-robot path (rollout pre-flight, stand-up, dynamixel-sdk over the pty emulators,
    lockstep with the simulator) gives the simulator's features."""
    pytest.importorskip("dynamixel_sdk")
    from hexapod_gym.identification.__main__ import on_hardware

    _, f = factory
    rec = on_hardware("emulated", None, IdentificationProtocol())
    got = extract_features(rec)
    assert rec.source == "emulated" and rec.t_s.size == round(IdentificationProtocol().duration_s / 0.01)
    assert got.tripod_stiffness_n_per_m == pytest.approx(f.tripod_stiffness_n_per_m, rel=0.02)
    assert got.dead_time_s == pytest.approx(f.dead_time_s)
    assert geometry.N_LEGS == rec.foot_forces_n.shape[1]
