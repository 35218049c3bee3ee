"""Plant identification against the dissertation's figures (issue 29): the measured figures,
their terms and distance, the plant knobs, and a two-trial study through the command."""

from __future__ import annotations

import functools
import json
import math
from types import SimpleNamespace

import pytest

from hexapod_gym.identification import figures as fig
from hexapod_gym.identification import plant_search as ps


def _run(name, mode, **metrics):
    return SimpleNamespace(name=name, mode=mode, metrics=metrics)


def test_figures_cover_the_experiments_and_split_into_fit_and_held_out():
    from hexapod_gym.episode.experiments import experiment_names

    known = set(experiment_names())
    for f in fig.FIGURES:
        assert f.scenario in known and f.mode in ("compensated", "uncompensated"), f.name
        assert f.source.startswith("§"), f.name
    assert set(fig.FIT) | set(fig.HELD_OUT) == {f.name for f in fig.FIGURES}
    assert not set(fig.FIT) & set(fig.HELD_OUT) and fig.HELD_OUT
    assert fig.scenarios_of(["table_e1_roll_deg", "table_e1_uncompensated_roll_deg"]) == {
        "walk_table_e1": {"compensated", "uncompensated"}}
    with pytest.raises(ValueError, match="unknown figure 'nope'"):
        fig.scenarios_of(["nope"])


def test_simulated_figures_terms_and_distance():
    runs = [_run("walk_table_e1", "compensated", max_abs_roll_deg=5.0),
            _run("walk_table_e1", "compensated", max_abs_roll_deg=7.5),  # the worst run counts
            _run("height_step", "compensated", rise_time_median_s=1.2, sse_max_abs_mm=1.0),
            _run("height_step", "uncompensated", rise_time_median_s=9.0)]
    names = ["table_e1_roll_deg", "height_step_rise_s", "height_step_sse_mm",
             "board_roll_deg"]
    sim = fig.simulated_figures(runs, names)
    assert sim["table_e1_roll_deg"] == 7.5 and sim["height_step_rise_s"] == 1.2
    assert math.isnan(sim["board_roll_deg"])  # no run of the board
    t = fig.terms(sim, names)
    assert t["table_e1_roll_deg"] == pytest.approx((7.5 - 6.0) / 1.5)  # target: |sim - 6| / tol
    assert t["height_step_rise_s"] == pytest.approx(0.3 / 0.15)
    assert t["height_step_sse_mm"] == 0.0  # an upper bound the run stayed under
    assert math.isinf(t["board_roll_deg"])
    two = names[:3]
    assert fig.distance(sim, two) == pytest.approx(math.sqrt((1.0 + 4.0 + 0.0) / 3))
    assert fig.distance(sim, two, {"height_step_rise_s": 0.0}) == pytest.approx(
        math.sqrt(0.5))
    assert math.isinf(fig.distance(sim, names))
    with pytest.raises(ValueError, match="not in the objective"):
        fig.distance(sim, two, {"board_roll_deg": 1.0})
    with pytest.raises(ValueError, match="kind"):
        fig.Figure("x", "rocks", "compensated", "m", "max", "lower", 1.0, 1.0, "§1", "-")


def test_knobs_nominal_is_todays_plant_and_requests_carry_the_plant():
    from hexapod_gym.backends.config import SimConfig

    cfg = SimConfig()
    for k in ps.KNOBS:  # every knob a SimConfig field, the controller-side ones too
        assert k.low <= k.nominal <= k.high
        assert functools.reduce(getattr, k.name.split("__"), cfg) == k.nominal, k.name
    reqs = ps.plant_requests({"command_latency_steps": 3, "actuator__punch": 16.0},
                             ["rocks_uncompensated_roll_deg", "rocks_compensated_roll_deg"])
    assert {(r.name, r.mode) for r in reqs} == {("rocks", "compensated"),
                                                ("rocks", "uncompensated")}
    plant = json.loads(reqs[0].options["plant"])
    assert plant == {"actuator__punch": 16.0, "command_latency_steps": 3}
    # the controller-side knobs are the plant's force-loop calibration: the run's controller
    # gets the scaled gains, and at 1 the tables' own parameter set
    from hexapod_gym.control.params import standing_params
    from hexapod_gym.episode.experiments import plan

    reqs = ps.plant_requests({"actuator__punch": 16.0, "force_loop__standing_k_p": 0.25,
                              "force_loop__standing_k_i": 1.0}, ["rocks_compensated_roll_deg"])
    run_plan = plan(reqs[0].name, 0, **reqs[0].options)[2]
    assert run_plan.params.leg.k_p == pytest.approx(0.25 * standing_params().leg.k_p)
    assert run_plan.params.leg.k_i == standing_params().leg.k_i
    assert run_plan.sim_config.actuator.punch == 16.0
    nominal = ps.plant_requests(ps.nominal_plant(), ["rocks_compensated_roll_deg"])
    nominal_params = plan(nominal[0].name, 0, **nominal[0].options)[2].params
    assert nominal_params.leg.k_p == pytest.approx(0.2 * standing_params().leg.k_p)
    assert nominal_params.leg.k_i == pytest.approx(1.35 * standing_params().leg.k_i)
    tables = ps.plant_requests({"force_loop__standing_k_p": 1.0, "force_loop__standing_k_i": 1.0},
                               ["rocks_compensated_roll_deg"])
    assert plan(tables[0].name, 0, **tables[0].options)[2].params == "standing"
    with pytest.raises(ValueError, match="outside the searched range"):
        ps.plant_requests({"command_latency_steps": 9})
    with pytest.raises(ValueError, match="unknown plant knob"):
        ps.plant_requests({"latency": 1})


def test_identify_plant_runs_a_resumable_study_and_reports(tmp_path, capsys):
    """Two trials on the rocks figures (fast) in MuJoCo: trial 0 is the nominal plant, the
    report names the best plant, the consistent set or the nearest, and every knob."""
    pytest.importorskip("optuna")
    pytest.importorskip("mujoco")
    from hexapod_gym import cli

    storage = f"sqlite:///{tmp_path / 'study.db'}"
    argv = ["identify-plant", "--trials", "1", "--storage", storage, "--out", str(tmp_path),
            "--fit", "rocks_uncompensated_roll_deg", "--held-out",
            "rocks_compensated_roll_deg", "--no-progress"]
    assert cli.main(argv) == 0
    assert cli.main(argv) == 0  # resumed: one more trial
    report = json.loads((tmp_path / "plant_identification.json").read_text())
    assert report["trials"] == 2 and report["fit"] == ["rocks_uncompensated_roll_deg"]
    md = (tmp_path / "plant_identification.md").read_text()
    assert "rocks_uncompensated_roll_deg" in md and "nominal plant" in md
    for k in ps.KNOBS:
        assert k.name in md
    study = __import__("optuna").load_study(study_name="plant", storage=storage)
    trials = sorted(study.trials, key=lambda t: t.number)
    assert trials[0].user_attrs.get("nominal") and trials[0].params == ps.nominal_plant()
    assert trials[1].params != trials[0].params
    assert cli.main([*argv[:2], "2", *argv[3:], "--workers", "2"]) == 0  # 2 processes, 1 each
    assert json.loads((tmp_path / "plant_identification.json").read_text())["trials"] == 4
    # a plant whose simulation diverges is a failed trial, and the search goes on
    from hexapod_gym.identification import plant_search

    def diverge(*a, **k):
        raise RuntimeError("the MuJoCo simulation diverged")

    real = plant_search.run_plant
    plant_search.run_plant = diverge
    try:
        study = ps.run_search(storage, "plant", 1, "mujoco", ["rocks_uncompensated_roll_deg"],
                              ["rocks_compensated_roll_deg"], progress=False)
    finally:
        plant_search.run_plant = real
    assert study.trials[-1].state.name == "FAIL" and len(ps._complete(study)) == 4
    # the report alone, with the sim-to-sim check of the nominal and the best plant
    calls = []

    def other_engine(plant, names, engine="mujoco", seed=0, attitude="true"):
        calls.append((dict(plant), engine))
        return dict.fromkeys(names, 9.5 if plant == ps.nominal_plant() else 8.0)

    plant_search.run_plant = other_engine
    try:
        assert cli.main([*argv[:-1], "--report-only", "--check-engine", "pybullet"]) == 0
    finally:
        plant_search.run_plant = real
    assert [e for _, e in calls] == ["pybullet", "pybullet"] and calls[0][0] == ps.nominal_plant()
    md = (tmp_path / "plant_identification.md").read_text()
    assert "best, pybullet" in md and "In pybullet (the sim-to-sim check): nominal plant 0.000" in md
    report = json.loads((tmp_path / "plant_identification.json").read_text())
    assert report["trials"] == 4 and report["check"]["engine"] == "pybullet"
    capsys.readouterr()
    with pytest.raises(SystemExit):
        cli.main([*argv[:-1], "--report-only", "--check-engine", "mujoco"])
    assert "the search's own engine" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main([*argv[:-1], "--report-only", "--study-name", "nope"])
    assert "no study 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # a held-out figure cannot be fitted too
        cli.main([*argv[:-4], "--fit", "rocks_compensated_roll_deg", "--held-out",
                  "rocks_compensated_roll_deg"])


def test_sensitivity_sweeps_each_knob_edge_and_names_what_moves(tmp_path, monkeypatch, capsys):
    """The one-at-a-time sweep: nominal, then each knob at each edge that differs from nominal;
    the report marks figures moved beyond their tolerance and names the unmoved figures and the
    silent knob edges (a fake simulation: only the latency moves the roll step's rise)."""
    from hexapod_gym import cli

    plants = ps.sensitivity_plants(["command_latency_steps", "actuator__punch"])
    assert [label for label, _ in plants] == [
        "nominal", "command_latency_steps=5", "actuator__punch=0", "actuator__punch=128"]
    assert plants[1][1] == {**ps.nominal_plant(), "command_latency_steps": 5}
    with pytest.raises(ValueError, match="unknown plant knobs"):
        ps.sensitivity_plants(["latency"])

    seen_attitudes = set()

    def fake(plant, names, engine="mujoco", seed=0, attitude="true"):
        seen_attitudes.add(attitude)
        if plant["actuator__punch"] == 128:
            raise RuntimeError("the MuJoCo simulation diverged")
        return {n: (0.5 + 0.1 * plant["command_latency_steps"] if n == "roll_step_rise_s"
                    else 1.0) for n in names}

    monkeypatch.setattr(ps, "run_plant", fake)
    argv = ["identify-plant", "--sensitivity", "--knobs", "command_latency_steps",
            "actuator__punch", "--fit", "roll_step_rise_s", "rocks_uncompensated_roll_deg",
            "--out", str(tmp_path), "--no-progress"]
    assert cli.main(argv) == 0
    md = (tmp_path / "plant_sensitivity.md").read_text()
    assert "| roll_step_rise_s" in md and "1 *" in md  # 0.5 -> 1.0: moved beyond 0.1
    report = json.loads((tmp_path / "plant_sensitivity.json").read_text())
    assert report["moved_by"]["roll_step_rise_s"] == ["command_latency_steps=5"]
    assert report["unmoved_figures"] == ["rocks_uncompensated_roll_deg"]
    assert report["silent_knob_edges"] == ["actuator__punch=0"]
    assert report["diverged"] == ["actuator__punch=128"] and "diverged" in md
    assert seen_attitudes == {"true"}  # measured as the dissertation's Vicon measured


def _trial(number, **terms):
    return SimpleNamespace(number=number, user_attrs={"terms": terms})


def test_reach_and_conflicts_name_what_no_plant_gives_at_once():
    """a and b are each met by some trial but never together; c by none; d by all."""
    trials = [_trial(0, a=0.5, b=3.0, c=2.0, d=0.1), _trial(1, a=2.0, b=0.9, c=1.5, d=0.2),
              _trial(2, a=1.2, b=1.1, c=4.0, d=0.3)]
    reached = ps.reach(trials, ["a", "b", "c", "d"])
    assert reached == {"a": (1, 0.5), "b": (1, 0.9), "c": (0, 1.5), "d": (3, 0.1)}
    pairs = ps.conflicts(trials, ["a", "b", "c", "d"])
    assert pairs == [("a", "b", 1, 1, 1.2)]  # trial 2's max(1.2, 1.1) is the best joint term
    trials.append(_trial(3, a=0.8, b=0.7, c=5.0, d=0.4))  # one plant meets both: no conflict
    assert ps.conflicts(trials, ["a", "b", "c", "d"]) == []
