"""The plant search fed from see-saw records (issue 29): a robot's ``hexapod-gym identify``
record as the objective, and the recovery of a known plant from an emulated robot's record."""

from __future__ import annotations

import json
import math

import pytest

from hexapod_gym.identification import plant_search as ps
from hexapod_gym.identification import protocol as P
from hexapod_gym.identification.__main__ import on_hardware, simulate
from hexapod_gym.identification.record_objective import (
    FEATURES,
    record_features,
    record_targets,
    simulate_seesaw,
)

#: A short see-saw (the default holds 1.25 s): 0.5 s holds fit the same features.
SHORT = P.IdentificationProtocol(hold_s=0.5)


@pytest.fixture(scope="module")
def slow_servo_record() -> P.IdentificationRecord:
    """A simulated robot with 2 periods of command latency and compliance slope 64."""
    return simulate(0.01, 64.0, latency_steps=2, protocol=SHORT)


def test_record_targets_are_the_records_features_with_stated_tolerances(slow_servo_record):
    rec = slow_servo_record
    feats = record_features(rec)
    assert set(feats) == {f.name for f in FEATURES}
    assert feats["seesaw_dead_time_s"] == pytest.approx(0.02)  # 2 periods of latency
    targets = record_targets([rec])
    assert targets.protocol == SHORT and targets.period_s == 0.01
    by_name = {f.name: f for f in targets.figures}
    for name, v in feats.items():
        assert by_name[name].value == v and by_name[name].kind == "target"
    assert by_name["seesaw_dead_time_s"].tolerance == pytest.approx(0.01)  # one period
    assert by_name["seesaw_stiffness_n_per_m"].tolerance == pytest.approx(
        0.05 * feats["seesaw_stiffness_n_per_m"])
    assert by_name["seesaw_femur_sag_ticks"].tolerance == 0.5
    # two records: the mean
    other = simulate(0.01, 64.0, latency_steps=3, protocol=SHORT)
    both = record_targets([rec, other])
    dead = {f.name: f for f in both.figures}["seesaw_dead_time_s"].value
    assert dead == pytest.approx(0.025)
    # the simulated see-saw of the record's own plant is within every tolerance
    sim = targets.simulate({"command_latency_steps": 2,
                            "actuator__compliance_slope_ticks": 64.0}, "pybullet")
    from hexapod_gym.identification import figures as fig

    assert max(fig.terms(sim, None, targets.figures).values()) <= 0.2
    nominal = targets.simulate({}, "pybullet")
    assert fig.distance(nominal, None, figures=targets.figures) > 2.0


def test_records_must_agree_and_be_fittable(slow_servo_record, tmp_path):
    with pytest.raises(ValueError, match="at least one"):
        record_targets([])
    other = simulate(0.02, protocol=SHORT)
    with pytest.raises(ValueError, match="another protocol or control period"):
        record_targets([slow_servo_record, other])
    path = tmp_path / "rec.npz"
    slow_servo_record.save(path)
    assert record_targets([str(path)]).figures == record_targets([slow_servo_record]).figures
    # a see-saw that unloads the raised tripod at every hold cannot give a stiffness
    unloading = P.IdentificationProtocol(offsets_m=(0.0, 0.005, -0.005, 0.0), hold_s=0.5)
    feats = simulate_seesaw({}, unloading, 0.01)
    assert set(feats) == {f.name for f in FEATURES} and all(math.isnan(v) for v in feats.values())
    with pytest.raises(ValueError, match="cannot be fitted"):
        record_targets([simulate(0.01, protocol=unloading)])


def test_identify_plant_on_a_record_searches_the_named_knobs(slow_servo_record, tmp_path,
                                                             capsys):
    pytest.importorskip("optuna")
    from hexapod_gym import cli

    path = tmp_path / "rec.npz"
    slow_servo_record.save(path)
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    argv = ["identify-plant", "--record", str(path), "--engine", "pybullet", "--knobs",
            "command_latency_steps", "actuator__compliance_slope_ticks", "--trials", "2",
            "--storage", storage, "--out", str(tmp_path), "--no-progress"]
    assert cli.main(argv) == 0
    report = json.loads((tmp_path / "plant_identification.json").read_text())
    assert report["trials"] == 2 and report["held_out"] == []
    assert report["fit"] == [f.name for f in FEATURES]
    study = __import__("optuna").load_study(study_name="plant", storage=storage)
    first = min(study.trials, key=lambda t: t.number)
    assert first.user_attrs["nominal"] and first.params == {
        "command_latency_steps": 0, "actuator__compliance_slope_ticks": 32}
    assert set(first.user_attrs["figures"]) == {f.name for f in FEATURES}
    md = (tmp_path / "plant_identification.md").read_text()
    assert "against see-saw records" in md and "not searched" in md
    assert "seesaw_dead_time_s" in md
    # the same study on another record is refused
    other = tmp_path / "other.npz"
    simulate(0.01, protocol=SHORT).save(other)
    capsys.readouterr()
    with pytest.raises(SystemExit):
        cli.main([*argv[:2], str(other), *argv[3:]])
    assert "other figures, knobs, records" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        cli.main([*argv[:2], str(tmp_path / "missing.npz"), *argv[3:]])
    assert "no see-saw record" in capsys.readouterr().err
    with pytest.raises(ValueError, match="unknown plant knobs"):
        ps.run_search(storage, "x", 1, "pybullet", None, (), targets=record_targets([path]),
                      knobs=["latency"], progress=False)
    # the see-saw runs no force controller: the controller-side knobs are refused with it
    with pytest.raises(ValueError, match="run no force controller"):
        ps.run_search(storage, "y", 1, "pybullet", None, (), targets=record_targets([path]),
                      knobs=["command_latency_steps", "force_loop__standing_k_p"],
                      progress=False)


def test_emulated_robot_record_recovers_its_plant(tmp_path):
    """The recovery test: an emulated robot (the real robot's stack over the pty emulators)
    with a known plant runs the see-saw as a rollout; the search over latency, compliance
    slope and setpoint lag on its record (60 trials) finds the latency exactly, the slope and
    lag within 10 % of their searched ranges and a plant within every tolerance, and the
    truth's own see-saw is within every tolerance of the record."""
    pytest.importorskip("optuna")
    truth = {"command_latency_steps": 2, "actuator__compliance_slope_ticks": 64.0,
             "actuator__setpoint_time_constant_s": 0.02}
    rec = on_hardware("emulated", None, SHORT, seed=0, plant=truth)
    assert rec.meta["plant"] == truth
    targets = record_targets([rec])
    from hexapod_gym.identification import figures as fig

    assert max(fig.terms(targets.simulate(truth, "pybullet"), None,
                         targets.figures).values()) <= 1.0
    study = ps.run_search(f"sqlite:///{tmp_path / 's.db'}", "recover", 60, "pybullet", None,
                          (), progress=False, targets=targets, knobs=list(truth))
    best = study.best_trial.params
    knob = {k.name: k for k in ps.KNOBS}
    assert best["command_latency_steps"] == truth["command_latency_steps"]
    for name in ("actuator__compliance_slope_ticks", "actuator__setpoint_time_constant_s"):
        k = knob[name]
        assert abs(best[name] - truth[name]) <= 0.1 * (k.high - k.low), (name, best[name])
    consistent = ps.consistent_plants(study)
    assert consistent and study.best_trial.number == consistent[0].number
