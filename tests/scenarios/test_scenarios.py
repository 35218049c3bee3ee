"""Scenarios (issue 3): setpoint schedules, saturation oscillation, option checking, outputs,
and two short closed-loop runs (standing on rocks, a block-field walk) with loose bounds."""

import csv
import json

import numpy as np
import pytest

from hexapod_gym.episode.options import parse_assignments
from hexapod_gym.episode.schedules import (
    alternating_offsets,
    angle_step_schedule,
    height_step_schedule,
)
from hexapod_gym.episode.walking_operator import Stand, Walk, WalkingOperator
from hexapod_gym.metrics.saturation import detect_oscillation, saturation_sides
from hexapod_gym.metrics.steps import characterise_steps, summarise_steps
from hexapod_gym.scenarios import experiment_names, get_experiment, plan_runs, run_scenario
from hexapod_gym.scenarios import runner as runner_mod
from hexapod_gym.scenarios.__main__ import main as cli_main
from hexapod_gym.scenarios.dissertation import comparison_rows, rows_markdown
from hexapod_gym.scenarios.output import write_outputs
from hexapod_gym.scenarios.plot import plot_results


# ---------------------------------------------------------------------------- schedules
def test_height_schedule_is_the_dissertation_sequence():
    s = height_step_schedule(hold_s=5.0, lead_s=2.0)
    cm = np.round(100 * np.array(s.values), 6)
    # §6.2.1: 16.8 / 7.8 cm extremes, step magnitudes growing by 1 cm, alternating.
    np.testing.assert_allclose(cm, [12.8, 11.8, 13.8, 10.8, 14.8, 9.8, 15.8, 8.8, 16.8, 7.8, 12.3])
    sizes = np.abs(np.diff([12.3, *cm[:-1]]))
    np.testing.assert_allclose(sizes, [0.5, 1, 2, 3, 4, 5, 6, 7, 8, 9])
    assert s.times_s[0] == 2.0 and np.allclose(np.diff(s.times_s), 5.0)
    assert s.duration_s == pytest.approx(2.0 + 11 * 5.0)
    assert s.value_at(0.0) == pytest.approx(0.123)
    assert s.value_at(1.99) == pytest.approx(0.123)
    assert s.value_at(2.0) == pytest.approx(0.128)
    assert s.value_at(s.duration_s - 0.01) == pytest.approx(0.123)
    steps = s.steps()
    assert steps[1].before == pytest.approx(0.128) and steps[1].size == pytest.approx(-0.01)
    assert steps[-1].t_end_s == s.duration_s


def test_angle_schedules():
    s = angle_step_schedule("roll", hold_s=4.0, lead_s=1.0)
    np.testing.assert_allclose(
        s.values, [0.03, -0.03, 0.06, -0.06, 0.09, -0.09, 0.12, -0.12, 0.15, -0.15, 0.0])
    assert s.axis == "roll" and max(np.abs(s.values)) <= 0.15 + 1e-12
    assert angle_step_schedule("pitch").axis == "pitch"
    with pytest.raises(ValueError, match="axis"):
        angle_step_schedule("yaw")  # type: ignore[arg-type]
    np.testing.assert_allclose(alternating_offsets(0.005, 0.01, 0.015),
                               [0.005, -0.005, 0.015, -0.015])  # rocks: steps up to 3 cm
    for bad in [(0, 0.01, 0.04), (0.01, -1, 0.04), (0.05, 0.01, 0.04)]:
        with pytest.raises(ValueError):
            alternating_offsets(*bad)
    with pytest.raises(ValueError, match="hold_s"):
        height_step_schedule(hold_s=0.0)


def test_step_characterisation_on_a_first_order_response():
    s = height_step_schedule(hold_s=5.0, lead_s=1.0, max_offset_m=0.005)  # +0.5, -0.5, 0 cm
    t = np.arange(0, s.duration_s, 0.01)
    sp = np.array([s.value_at(x) for x in t])
    tau = 0.4  # first order: 10-90 % rise = tau ln 9
    y = np.empty_like(t)
    y[0] = sp[0]
    for i in range(1, t.size):
        y[i] = y[i - 1] + (sp[i - 1] - y[i - 1]) * (1 - np.exp(-0.01 / tau))
    zero = np.zeros_like(t)
    steps = characterise_steps(s, t, {"height": y - 0.001, "roll": zero, "pitch": zero + 0.01},
                               {"height": sp, "roll": zero, "pitch": zero})
    assert len(steps) == 3
    for st in steps:
        assert st.rise_time_s == pytest.approx(tau * np.log(9), abs=0.03)
        assert st.steady_state_error == pytest.approx(-0.001, abs=1e-4)
        assert st.cross_axis_max["pitch"] == pytest.approx(0.01)
    m = summarise_steps(steps)
    assert m["sse_max_abs_mm"] == pytest.approx(1.0, abs=0.1)
    assert m["cross_pitch_max_deg"] == pytest.approx(np.degrees(0.01))
    assert m["overshoot_max_pct"] < 1.0


# ---------------------------------------------------------------------------- saturation
def test_saturation_sides():
    dz = np.array([[0.05, -0.05, 0.01, 0, 0, 0]])
    dp = np.array([[0.07, -0.06, 0.01, 0, 0, 0]])
    sat = np.array([[True, True, False, False, False, False]])
    np.testing.assert_array_equal(saturation_sides(dz, dp, sat), [[1, -1, 0, 0, 0, 0]])
    with pytest.raises(ValueError):
        saturation_sides(dz, dp, sat[:, :5])


def test_oscillation_detection():
    t = np.arange(0, 10, 0.01)
    sides = np.zeros((t.size, 6), dtype=np.int8)
    # leg 0: alternates every 0.3 s between the limits from t = 5 s (with gaps at 0)
    for k, t0 in enumerate(np.arange(5.0, 7.0, 0.3)):
        sides[(t >= t0) & (t < t0 + 0.1), 0] = 1 if k % 2 == 0 else -1
    # leg 1: upper in swing, lower in stance, once each per 1.6 s gait cycle (legitimate)
    for t0 in np.arange(0, 10, 1.6):
        sides[(t >= t0) & (t < t0 + 0.1), 1] = 1
        sides[(t >= t0 + 0.8) & (t < t0 + 0.9), 1] = -1
    # leg 2: saturated at one limit for a long time, repeatedly (no alternation)
    sides[(t > 1) & (t < 2), 2] = -1
    sides[(t > 3) & (t < 4), 2] = -1
    res = detect_oscillation(t, sides, window_s=2.0, max_alternations=3)
    assert [r.oscillating for r in res] == [True, False, False, False, False, False]
    assert res[0].max_alternations_in_window >= 6 and 5.0 < res[0].first_oscillation_s < 6.5
    assert res[1].max_alternations_in_window <= 3 and res[1].alternations > 5
    assert res[2].episodes == 1 and res[2].alternations == 0
    assert res[2].saturated_fraction == pytest.approx(0.2, abs=0.01)
    assert res[3].episodes == 0 and res[3].saturated_fraction == 0
    assert not any(r.oscillating for r in detect_oscillation(t, sides, 2.0, 10))
    with pytest.raises(ValueError):
        detect_oscillation(t[:-1], sides)


# ---------------------------------------------------------------------------- plumbing
@pytest.fixture
def no_sim(monkeypatch):
    """Fail the test if a simulator is started."""

    def boom(*a, **k):
        raise AssertionError("the simulator was started")

    monkeypatch.setattr(runner_mod, "make_sim_backend", boom)


def test_bad_names_and_options_raise_before_simulating(no_sim):
    with pytest.raises(ValueError, match="unknown experiment 'nope'.*height_step"):
        run_scenario("nope")
    with pytest.raises(ValueError, match="has no option.*'hold'"):
        run_scenario("height_step", hold=3)
    with pytest.raises(ValueError, match="hold_s.*> 0"):
        run_scenario("height_step", hold_s=-1)
    with pytest.raises(ValueError, match="hold_s.*could not convert"):
        run_scenario("roll_step", hold_s="fast")
    with pytest.raises(ValueError, match="expected a number"):
        run_scenario("roll_step", hold_s=[1])
    with pytest.raises(ValueError, match="mode"):
        run_scenario("rocks", "half")
    with pytest.raises(ValueError, match="speed_m_s"):
        run_scenario("walk_table_e1", speed_m_s=0.5)
    with pytest.raises(ValueError, match="directions"):
        run_scenario("walk_flat", directions="sideways")
    with pytest.raises(ValueError, match="seed"):
        run_scenario("rocks", seed=1.5)
    with pytest.raises(ValueError, match="may not be None"):
        run_scenario("rocks", duration_s=None)
    with pytest.raises(ValueError, match="control_period_s.*multiple of 0.002"):
        run_scenario("rocks", control_period_s=0.003)
    with pytest.raises(ValueError, match="start_dy_m"):
        plan_runs("walk_table_e1", "both", 0, {"start_dy_m": "0.4"})
    with pytest.raises(ValueError, match="mode"):
        plan_runs("walk_table_e1", "all")
    with pytest.raises(ValueError, match="jobs"):
        runner_mod.run_many([], jobs=3)
    with pytest.raises(ValueError, match="NAME=VALUE"):
        parse_assignments(["hold_s"])
    with pytest.raises(SystemExit):
        cli_main(["nope"])
    with pytest.raises(SystemExit):
        cli_main(["rocks", "-o", "duration_s=abc"])


def test_variants_and_string_options(no_sim):
    assert experiment_names(reproduced_only=True)[:3] == ["height_step", "roll_step", "pitch_step"]
    assert "stand" in experiment_names() and "stand" not in experiment_names(True)
    runs = plan_runs("walk_table_e1", "both", 0)
    assert len(runs) == 8  # four start positions x two modes (§7.3.2: three runs each)
    starts = {(r.options["start_dx_m"], r.options["start_dy_m"]) for r in runs}
    assert len(starts) == 4 and (0.0, 0.0) in starts
    assert [r.mode for r in runs[:2]] == ["compensated", "uncompensated"]
    # a user option overriding the variant's collapses the variants
    assert len(plan_runs("walk_table_e1", "compensated", 0, {"start_dx_m": "0.05",
                                                            "start_dy_m": "0"})) == 1
    assert len(plan_runs("rocks", "uncompensated", 4)) == 3
    spec = get_experiment("rocks")
    opts = spec.resolve({"control_period_s": 0.004})
    assert runner_mod.variant_label(spec, opts, 2) == "rocks2_loop4ms"
    assert {r.options["rock_seed"] for r in plan_runs("rocks", "compensated", 4)} == {4, 5, 6}


def test_walk_driver_segments():
    d = WalkingOperator([Stand(0.05), Walk(1, until_x_m=0.1, timeout_s=1.0), Stand(0.02),
                    Walk(-1, seconds=0.03)], speed_m_s=0.08, lane_y_m=0.0,
                   lateral_gain_1_s=1.0, max_lateral_m_s=0.01)
    cmds = []
    x = 0.0
    for k in range(30):
        c = d.command(0.01 * k, (x, 0.05))
        cmds.append(c)
        if c is not None:
            x += c.vx_m_s * 0.2
    assert cmds[0] is None and cmds[5] is not None and cmds[5].vx_m_s == pytest.approx(0.08)
    assert cmds[5].vy_m_s == pytest.approx(-0.01)  # lane keeping, bounded
    assert any(c is not None and c.vx_m_s < 0 for c in cmds)
    assert d.done and d.timeouts == 0
    with pytest.raises(ValueError):
        Walk(2, seconds=1.0)
    with pytest.raises(ValueError):
        Walk(1)


# ---------------------------------------------------------------------------- closed loop
@pytest.fixture(scope="module")
def rocks_runs():
    """4 s standing on seeded rocks (span 7 cm), both modes."""
    return {m: run_scenario("rocks", m, seed=0, duration_s=4.0, steady_window_s=1.0)
            for m in ("compensated", "uncompensated")}


def test_standing_on_rocks_is_levelled(rocks_runs):
    c, u = rocks_runs["compensated"], rocks_runs["uncompensated"]
    tilt = {m: max(r.metrics["ss_max_abs_roll_deg"], r.metrics["ss_max_abs_pitch_deg"])
            for m, r in rocks_runs.items()}
    assert tilt["uncompensated"] > 3.0  # several degrees without posture control
    assert tilt["compensated"] < 1.5  # (the full run reaches < 1 deg; loose bound at 4 s)
    # all six feet carry load; at 4 s the 100 Hz loop's tripod chatter may still lift one
    # sensor under 0.5 N for a sample (the report's 10 s run: 6 at every sample)
    assert c.metrics["ss_feet_loaded"] == 6
    assert c.metrics["ss_est_feet_in_contact_min"] >= 5
    assert c.metrics["fell"] == 0 and u.metrics["fell"] == 0
    assert u.metrics["saturated_fraction_max"] == 0  # uncompensated: Δz = 0, never saturated
    assert c.saturation_side.shape == (len(c.trace), 6)
    # ground truth and the controller's estimate agree on a level body
    assert abs(c.metrics["ss_max_abs_roll_deg"] - c.metrics["ss_est_max_abs_roll_deg"]) < 0.3
    assert c.trace.t_s[0] == 0.0 and c.trace.t_s[-1] == pytest.approx(3.99)


def test_block_field_walk_short():
    r = {m: run_scenario("walk_table_e1", m, seed=0, directions="forward", lead_s=0.5,
                         approach_m=0.25, max_duration_s=5.0)
         for m in ("compensated", "uncompensated")}
    for m, res in r.items():
        assert res.metrics["fell"] == 0, m
        assert res.metrics["x_max_m"] - res.metrics["x_min_m"] > 0.3, m  # it walked onto the field
        assert res.metrics["max_abs_roll_deg"] < 15 and res.metrics["max_abs_pitch_deg"] < 15
        assert res.metrics["oscillating_legs"] == 0, m
    assert r["compensated"].metrics["max_abs_roll_deg"] > 0.2  # the field is felt
    for res in r.values():
        assert 0 <= res.metrics["shank_load_share"] < 0.5
        assert res.signals["feet_load_n"].shape == (len(res.trace),)
    assert np.all(r["uncompensated"].signals["delta_z_m"] == 0)
    assert np.any(r["compensated"].signals["delta_z_m"] != 0)


def test_outputs_written_and_parseable(rocks_runs, tmp_path):
    results = list(rocks_runs.values())
    paths = write_outputs(results, tmp_path, "rocks")
    data = json.loads(paths["json"].read_text())
    assert {d["mode"] for d in data} == {"compensated", "uncompensated"}
    assert "max_abs_roll_deg" in data[0]["metrics"] and len(data[0]["saturation"]) == 6
    with paths["csv"].open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 2 and float(rows[0]["max_abs_roll_deg"]) >= 0
    md = paths["md"].read_text()
    assert md.startswith("## Standing on rocks") and "| scenario | variant | mode |" in " ".join(md.split())
    npz = np.load(paths["npz"])
    assert npz["rocks/rocks0/compensated/truth_roll_rad"].shape == (len(results[0].trace),)
    pngs = plot_results(results, tmp_path)
    assert len(pngs) == 1 and pngs[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    table = rows_markdown(comparison_rows(results))
    assert "| rocks |" in " ".join(table.split()) and ("PASS" in table or "FAIL" in table)


def test_cli_writes_outputs(tmp_path, capsys):
    assert cli_main(["balance_board", "--mode", "compensated", "-o", "max_duration_s=0.5",
                     "--out", str(tmp_path), "--jobs", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "| balance_board |" in " ".join(out.split())
    for suffix in (".md", ".csv", ".json", "_traces.npz", ".png"):
        assert (tmp_path / f"balance_board{suffix}").exists()
    assert cli_main(["--list"]) == 0
    assert "walk_table_e1" in capsys.readouterr().out


def test_plant_options_reach_the_servo_model():
    from hexapod_gym.episode.experiments import plan

    _, _, run_plan = plan("rocks", 0, compliance_slope_ticks=64)
    assert run_plan.sim_config.actuator.compliance_slope_ticks == 64
    _, _, default = plan("rocks", 0)
    assert default.sim_config.actuator.compliance_slope_ticks == 32  # factory default
    with pytest.raises(ValueError, match="compliance_slope_ticks"):
        plan("rocks", 0, compliance_slope_ticks=0)
    _, _, lagged = plan("rocks", 0, servo_response_s=0.05)
    assert lagged.sim_config.actuator.setpoint_time_constant_s == 0.05
    assert default.sim_config.actuator.setpoint_time_constant_s == 0.0  # immediate by default
    with pytest.raises(ValueError, match="servo_response_s"):
        plan("rocks", 0, servo_response_s=-0.1)


def test_plant_option_overrides_any_sim_config_field():
    """``plant``: a JSON object of SimConfig fields (a__b nested) applied to the scenario's
    world after its own options (issue 29's identification knob); each bad input is named."""
    from hexapod_gym.episode.experiments import plan

    _, _, p = plan("height_step", 0, compliance_slope_ticks=64,
                      plant='{"command_latency_steps": 3, "actuator__punch": 16, '
                            '"foot_force__noise_std_n": 0.0}')
    cfg = p.sim_config
    assert (cfg.command_latency_steps, cfg.actuator.punch) == (3, 16)
    assert cfg.foot_force.noise_std_n == 0.0
    assert cfg.actuator.compliance_slope_ticks == 64  # the other plant options still apply
    _, _, nominal = plan("height_step", 0)
    assert nominal.sim_config.command_latency_steps == 0 and nominal.sim_config.actuator.punch == 32
    for bad, says in (('{"latency": 3}', "unexpected keyword argument 'latency'"),
                      ('{"actuator__punch": 5000}', "punch"),
                      ("[1, 2]", "JSON object"), ("nope", "not JSON"),
                      ('{"actuator__punch__x": 1}', "plant")):
        with pytest.raises(ValueError, match=says):
            plan("height_step", 0, plant=bad)


def test_force_loop_scales_option_scales_the_run_params_force_gains():
    """``force_loop_scales`` (issue 29's controller-side term): the run's parameter set, the
    standing or the walking one, with its force controllers' K_P / K_I scaled; the rest of the
    plan unchanged; every bad input named."""
    from hexapod_gym.backends.config import IDENTIFIED_FORCE_LOOP
    from hexapod_gym.control.params import params_for
    from hexapod_gym.episode.experiments import plan

    text = '{"standing_k_p": 0.25, "standing_k_i": 1.5, "walking_k_i": 2}'
    _, _, stand = plan("height_step", 0, force_loop_scales=text)
    base = params_for("standing")
    assert stand.params.leg.k_p == base.leg.k_p * 0.25 and stand.params.leg.k_i == base.leg.k_i * 1.5
    assert stand.params.vmc == base.vmc
    _, _, walk = plan("walk_flat", 0, force_loop_scales=text)
    wbase = params_for("walking")
    assert walk.params.leg.k_p == wbase.leg.k_p and walk.params.leg.k_i == wbase.leg.k_i * 2
    _, _, default = plan("height_step", 0)  # no option: the simulator's calibration
    assert default.sim_config.force_loop == IDENTIFIED_FORCE_LOOP
    assert default.params.leg.k_p == base.leg.k_p * IDENTIFIED_FORCE_LOOP.standing_k_p
    _, _, tables = plan("height_step", 0, force_loop_scales='{"standing_k_p": 1, "standing_k_i": 1}')
    assert tables.params == "standing"  # the tables' gains: the named set itself
    for bad, says in (('{"k_p": 2}', "unknown force-loop gain"), ('{"walking_k_p": -1}', "> 0"),
                      ("[1]", "JSON object"), ("nope", "not JSON")):
        with pytest.raises(ValueError, match=says):
            plan("height_step", 0, force_loop_scales=bad)


def test_force_loop_calibration_is_the_plants_and_the_option_replaces_it():
    """The simulator's force-loop calibration (``SimConfig.force_loop``) scales every simulated
    run's controller gains; the ``plant`` option sets it (``force_loop__<gain>``) and the
    ``force_loop_scales`` option replaces the scales it names; at 1 the run keeps the named
    parameter set itself; bad scales are refused by name."""
    from hexapod_gym.backends.config import ForceLoopCalibration, SimConfig
    from hexapod_gym.control.params import FORCE_LOOP_GAINS, params_for
    from hexapod_gym.episode.experiments import calibrated_params, plan

    assert tuple(ForceLoopCalibration().__dict__) == FORCE_LOOP_GAINS
    base = params_for("standing")
    _, _, run = plan("height_step", 0, plant='{"force_loop__standing_k_p": 0.5}',
                     force_loop_scales='{"standing_k_i": 2}')
    assert run.sim_config.force_loop == ForceLoopCalibration(standing_k_p=0.5, standing_k_i=2.0)
    assert run.params.leg.k_p == base.leg.k_p * 0.5 and run.params.leg.k_i == base.leg.k_i * 2
    _, _, back = plan("height_step", 0, plant='{"force_loop__standing_k_p": 0.5}',
                      force_loop_scales='{"standing_k_p": 1, "standing_k_i": 1}')
    assert back.params == "standing"  # the option put the tables' gains back
    assert calibrated_params("walking", SimConfig()) == "walking"  # walking's scales are 1
    assert calibrated_params("standing", SimConfig(force_loop=ForceLoopCalibration())) \
        == "standing"
    scaled = calibrated_params("walking", SimConfig(force_loop=ForceLoopCalibration(walking_k_p=3)))
    assert scaled.leg.k_p == params_for("walking").leg.k_p * 3
    for bad in (0.0, -1.0, float("nan"), True):
        with pytest.raises(ValueError, match="force_loop.standing_k_i must be a finite scale"):
            ForceLoopCalibration(standing_k_i=bad)
    with pytest.raises(ValueError, match="force_loop.walking_k_p"):
        plan("height_step", 0, plant='{"force_loop__walking_k_p": 0}')
    with pytest.raises(TypeError, match="ForceLoopCalibration"):
        SimConfig(force_loop={"standing_k_p": 0.5})  # type: ignore[arg-type]


def test_block_walks_are_on_foam_unless_blocks_rigid():
    """Issue 29: the block fields are the dissertation's SPX 45 foam by default; ``blocks=rigid``
    is the rigid boxes of earlier results, on the same heights."""
    from hexapod_gym.episode.experiments import plan
    from hexapod_gym.terrain.compliance import spx45_contact

    for name in ("walk_table_e1", "walk_random_blocks"):
        _, opts, foam = plan(name, 3)
        _, _, rigid = plan(name, 3, blocks="rigid")
        assert opts["blocks"] == "foam"
        assert foam.terrain.contact_stiffness_n_m == spx45_contact()["contact_stiffness_n_m"]
        assert rigid.terrain.contact_stiffness_n_m is None
        assert np.array_equal(foam.terrain.heights_cm, rigid.terrain.heights_cm)
        with pytest.raises(ValueError, match="blocks"):
            plan(name, 3, blocks="wood")


def test_softer_servos_stop_the_standing_force_chatter():
    """The plant-sensitivity finding: at the factory slope (32) the standing force loop of
    Table 6.2's gains chatters (feet unloading), at slope 128 it does not."""
    from hexapod_gym.tools.servo_sensitivity import stand

    stiff, soft = stand(32.0, 2.0), stand(128.0, 2.0)
    assert stiff["unloaded_pct"] > 5.0 and soft["unloaded_pct"] == 0.0
    assert soft["force_std_n"] < 0.5 * stiff["force_std_n"]
    # the simulator's force-loop calibration (standing K_P x0.2, issue 29) lessens it at the
    # factory slope (2 s: 3 % of the samples unloaded against 16.5 %, tilt 0.03 against
    # 0.23 deg) without stopping it: the proportional path's share of the loop gain is gone,
    # the integrators' (x1.35) is not
    calibrated = stand(32.0, 2.0, calibrated=True)
    assert calibrated["unloaded_pct"] < 0.5 * stiff["unloaded_pct"]
    assert calibrated["force_std_n"] < 0.8 * stiff["force_std_n"]
    assert calibrated["max_tilt_deg"] < 0.5 * stiff["max_tilt_deg"]


def test_tripod_mode_stiffness_falls_with_the_compliance_slope():
    """The standing force loop's plant gain: at the factory slope K_P k is well above 1 (the
    chatter), four times softer servos bring it near 2."""
    from hexapod_gym.tools.servo_sensitivity import tripod_stiffness_n_per_m

    k32, k128 = tripod_stiffness_n_per_m(32.0), tripod_stiffness_n_per_m(128.0)
    assert 1000.0 < k32 < 2500.0
    assert k128 < 0.4 * k32
    with pytest.raises(ValueError, match="delta_z_m"):
        tripod_stiffness_n_per_m(32.0, delta_z_m=0.0)


def test_height_error_budget_locked_in_friction_forces():
    """The height-step error budget (tools.force_sum) at a low setpoint: the tilted axes lose
    ~1 N of the weight; with foot friction the locked-in horizontal forces project onto them and
    add more than 1 N back (the sensors then read more than the weight), which a frictionless
    foot does not; without friction the error follows eq 6.14 (with friction the 100 Hz loop's
    chatter makes the time mean depart from the static law)."""
    from hexapod_gym.scenarios.force_budget import hold_height

    rough = hold_height(0.078, 0.01, 1.0, pre_s=1.0, hold_s=4.5, window_s=0.5)
    slick = hold_height(0.078, 0.01, 0.0, pre_s=1.0, hold_s=4.5, window_s=0.5)
    for m in (rough, slick):
        # the feet carry the weight (20.9 N) whatever the sensors read
        assert m["vertical_sum_n"] == pytest.approx(20.9, abs=0.5)
        # the axes are ~18 deg off vertical at 78 mm: cos loss of ~1 N
        assert 12.0 < m["tilt_max_deg"] < 25.0 and 0.5 < m["tilt_loss_n"] < 1.6
        assert m["sensor_sum_n"] == pytest.approx(
            m["vertical_sum_n"] - m["tilt_loss_n"] - m["horizontal_loss_n"], abs=0.6)
    assert slick["horizontal_per_foot_n"] < 0.05 and abs(slick["horizontal_loss_n"]) < 0.05
    assert rough["horizontal_per_foot_n"] > 1.0 and rough["horizontal_loss_n"] < -1.0
    assert rough["sensor_sum_n"] > rough["vertical_sum_n"]
    assert rough["est_error_mm"] < slick["est_error_mm"] - 1.0
    assert slick["est_error_mm"] == pytest.approx(slick["predicted_error_mm"], abs=0.8)
    with pytest.raises(ValueError, match="control_period_s"):
        hold_height(0.078, 0.0)
    with pytest.raises(ValueError, match="foot_friction"):
        hold_height(0.078, 0.01, float("nan"))


def test_hexapod_ros_loop_option_plans_and_labels():
    from hexapod_gym.episode.experiments import plan

    _, opts, rp = plan("walk_flat", 0, servo_loop="hexapod_ros")
    assert rp.servo_loop == "hexapod_ros"
    assert rp.sim_config.control_period_s == pytest.approx(0.002)  # the goal-write period
    assert plan("walk_flat", 0)[2].servo_loop == "fixed"
    assert runner_mod.variant_label(get_experiment("walk_flat"), opts, 0) == "hexapod_ros_loop"
    with pytest.raises(ValueError, match="servo_loop"):
        plan("walk_flat", 0, servo_loop="ros2")
    with pytest.raises(ValueError, match="goal-write period"):
        plan("walk_flat", 0, servo_loop="hexapod_ros", control_period_s=0.02)
    assert plan("walk_flat", 0, servo_loop="hexapod_ros",
                control_period_s=0.004)[2].sim_config.control_period_s == pytest.approx(0.004)


def test_hexapod_ros_loop_walk_short():
    """The hexapod_ros main loop in a scenario: the loop slows to tens of ms while the legs
    move (§6.1.4.2), the trace stays sampled at the write period, the robot walks."""
    res = run_scenario("walk_flat", "compensated", seed=0, servo_loop="hexapod_ros",
                       lead_s=0.5, walk_s=2.0, pause_s=0.2, tail_s=0.2, directions="forward")
    m = res.metrics
    assert m["fell"] == 0 and m["oscillating_legs"] == 0
    assert m["x_max_m"] - m["x_min_m"] > 0.08
    assert 10.0 < m["loop_period_median_ms"] < 40.0  # walking iterations only
    assert m["loop_period_max_ms"] >= m["loop_period_p90_ms"] >= m["loop_period_median_ms"]
    np.testing.assert_allclose(np.diff(res.trace.t_s), 0.002, atol=1e-9)
    fixed = run_scenario("walk_flat", "compensated", seed=0, lead_s=0.5, walk_s=2.0,
                         pause_s=0.2, tail_s=0.2, directions="forward")
    assert "loop_period_median_ms" not in fixed.metrics


def test_standing_gains_limit_cycle_on_the_hexapod_ros_loop():
    """tools.standing_loop: with the AX-12A model's defaults the dissertation's standing gains
    (Table 6.2's, without the simulator's calibration) cannot hold still on hexapod_ros'
    blocking loop even from a perfect start; a 20 ms
    first-order servo response (a plant hypothesis) holds the still case at the 2 ms rate."""
    from hexapod_gym.tools.standing_loop import hypothesis_config, run

    default = run("default", "still", seconds=3.0)
    lagged = run("lag20ms", "still", seconds=3.0)
    assert default["max_tilt_deg"] > 3.0 and default["period_median_ms"] > 50.0
    assert lagged["max_tilt_deg"] < 0.2 and lagged["period_median_ms"] == pytest.approx(2.0)
    assert hypothesis_config("lag20ms", True).actuator.setpoint_time_constant_s == 0.02
    with pytest.raises(ValueError, match="unknown hypothesis"):
        hypothesis_config("backlash", True)
    with pytest.raises(ValueError, match="kind"):
        run("default", "wobble")
    # a quarter of the dissertation's K_P (K_P k = 2) holds still from the same start
    assert run("default", "still", seconds=3.0, kp_scale=0.25)["max_tilt_deg"] < 0.2
    # so does the simulator's force-loop calibration (standing K_P x0.2, K_I x1.35, issue 29),
    # chosen on the fixed 100 Hz loop: the robot's blocking loop holds still with it too
    assert run("default", "still", seconds=3.0, calibrated=True)["max_tilt_deg"] < 0.2
    with pytest.raises(ValueError, match="kp_scale"):
        run("default", "still", kp_scale=0.0)
