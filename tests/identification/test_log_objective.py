"""The plant search fed from rollout logs (issue 29, deliverable 4): a robot's ``hexapod-gym
rollout --log`` MCAP as the objective, and the recovery of a known plant from an emulated
robot's walking log."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hexapod_gym import cli
from hexapod_gym.identification import figures as fig
from hexapod_gym.identification import log_objective as L
from hexapod_gym.identification import plant_search as ps

pytest.importorskip("mcap")

#: A short walk: 1 s to settle, 2 s read.
WALK = ["--policy", "classical", "--command", "0.05", "--seconds", "3"]


def _rollout(path, *extra: str) -> str:
    assert cli.main(["rollout", *extra, "--log", str(path)]) == 0
    return str(path)


@pytest.fixture(scope="module")
def walk_logs(tmp_path_factory):
    """Simulated (PyBullet) walking logs: the nominal plant, and 2 periods of latency."""
    d = tmp_path_factory.mktemp("logs")
    return {"nominal": _rollout(d / "nominal.mcap", "--backend", "sim", *WALK),
            "latency2": _rollout(d / "latency2.mcap", "--backend", "sim", *WALK, "--plant",
                                 '{"command_latency_steps": 2}')}


def test_goal_delay_is_the_lag_that_best_matches_present_to_goal():
    t = np.arange(400)
    goal = np.stack([200 * np.sin(2 * np.pi * t / 100 + k) for k in range(6)], axis=1)
    for lag in (0, 3, 7):
        present = np.roll(goal, lag, axis=0) + 5.0  # a constant sag does not move it
        assert L.goal_delay_periods(goal[20:], present[20:]) == lag
    assert math.isnan(L.goal_delay_periods(np.full((400, 6), 512.0), np.full((400, 6), 510.0)))
    assert math.isnan(L.goal_delay_periods(goal[:20], goal[:20]))  # shorter than 2 x max lag


def test_log_features_follow_the_plant_and_a_replica_reproduces_its_log(walk_logs):
    run = L.read_run(walk_logs["nominal"])
    assert run.backend == "sim" and run.run["gains"] == "calibrated"
    assert run.run["command"] == 0.05 and run.run["seconds"] == 3.0
    nominal = L.log_features(run)
    assert all(math.isfinite(v) for v in nominal.values()), nominal
    latency = L.log_features(walk_logs["latency2"])
    # two periods of command latency: the goals' delay grows by two periods
    assert latency["log_goal_delay_s"] == pytest.approx(nominal["log_goal_delay_s"] + 0.02)
    assert latency["log_femur_following_error_ticks"] > 1.2 * nominal[
        "log_femur_following_error_ticks"]
    targets = L.log_targets([walk_logs["latency2"]])
    assert targets.names == tuple(f.name for f in L.FEATURES)
    assert targets.force_loop_knobs_refused is None  # a simulated log ran calibrated gains
    by_name = {f.name: f for f in targets.figures}
    assert by_name["log_goal_delay_s"].tolerance == pytest.approx(0.01)  # one period
    # the replica of the log's own plant gives its log's features (same seed: bit for bit)
    same = targets.simulate({"command_latency_steps": 2})
    assert max(fig.terms(same, None, targets.figures).values()) == 0.0
    assert fig.distance(targets.simulate({}), None, figures=targets.figures) > 2.0
    # two logs of the same run: the mean
    both = L.log_targets([walk_logs["nominal"], walk_logs["latency2"]])
    assert {f.name: f for f in both.figures}["log_goal_delay_s"].value == pytest.approx(
        nominal["log_goal_delay_s"] + 0.01)


def test_a_standing_log_defines_the_following_errors_only(tmp_path):
    path = _rollout(tmp_path / "stand.mcap", "--backend", "sim", "--seconds", "2.5")
    feats = L.log_features(path)
    assert math.isnan(feats["log_goal_delay_s"]) and math.isnan(feats["log_walk_roll_rms_deg"])
    targets = L.log_targets([path])
    assert targets.names == ("log_coxa_following_error_ticks", "log_femur_following_error_ticks",
                             "log_tibia_following_error_ticks")
    assert targets.run["params"] == "standing"


def test_logs_that_cannot_be_identified_are_refused_by_name(walk_logs, tmp_path, capsys):
    with pytest.raises(FileNotFoundError, match="no rollout log"):
        L.read_run(tmp_path / "missing.mcap")
    with pytest.raises(ValueError, match="at least one"):
        L.log_targets([])
    short = _rollout(tmp_path / "short.mcap", "--backend", "sim", *WALK[:4], "--seconds", "1.5")
    with pytest.raises(ValueError, match="at least 1 s"):
        L.read_run(short)
    dry = _rollout(tmp_path / "dry.mcap", "--backend", "sim", "--dry-run", "--seconds", "3")
    with pytest.raises(ValueError, match="dry run"):
        L.read_run(dry)
    other = _rollout(tmp_path / "other.mcap", "--backend", "sim", *WALK[:2], "--command", "0.03",
                     "--seconds", "3")
    with pytest.raises(ValueError, match=r"log 1 \(other.mcap\) is another run.*command"):
        L.log_targets([walk_logs["nominal"], other])
    # a run whose gait stopped, or that ended in a safety stop, is not its meta's run
    from hexapod_gym.rollout.log import McapLogger

    meta = {**L.read_run(walk_logs["nominal"]).run}
    meta.pop("gains")
    for event, detail, match in (("degraded_stand", "", "gait stopped.*degraded_stand"),
                                 ("stop", "tilt 31 deg", "stopped early.*tilt")):
        with McapLogger(tmp_path / f"{event}.mcap", time_source="sim") as log:
            log.meta(backend="real", dry_run=False, **meta)
            log.event(1.0, event, detail)
        with pytest.raises(ValueError, match=match):
            L.read_run(tmp_path / f"{event}.mcap")
    not_mcap = tmp_path / "x.mcap"
    not_mcap.write_bytes(b"not a log")
    with pytest.raises(Exception, match="not an MCAP file"):
        L.read_run(not_mcap)
    with pytest.raises(ValueError, match="engine must be"):
        L.simulate_run({}, L.read_run(walk_logs["nominal"]).run, engine="gazebo")
    # the rollout's --plant is a simulator's: a field it lacks, or the real robot, is refused
    assert cli.main(["rollout", "--backend", "sim", "--seconds", "1", "--plant",
                     '{"no_such_field": 1}']) == 2
    assert cli.main(["rollout", "--backend", "real", "--seconds", "1", "--plant",
                     '{"command_latency_steps": 1}']) == 2
    assert "a plant is a simulator's" in capsys.readouterr().err


def test_identify_plant_on_a_log_searches_the_named_knobs(walk_logs, tmp_path, capsys):
    pytest.importorskip("optuna")
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    argv = ["identify-plant", "--log", walk_logs["latency2"], "--engine", "pybullet",
            "--knobs", "command_latency_steps", "actuator__compliance_slope_ticks",
            "--trials", "2", "--storage", storage, "--out", str(tmp_path), "--no-progress"]
    assert cli.main(argv) == 0
    report = json.loads((tmp_path / "plant_identification.json").read_text())
    assert report["trials"] == 2 and report["held_out"] == []
    assert report["fit"] == [f.name for f in L.FEATURES]
    md = (tmp_path / "plant_identification.md").read_text()
    assert md.startswith("# Plant identification against rollout logs")
    assert "log_goal_delay_s" in md
    capsys.readouterr()
    # the same study on another run's log is refused
    with pytest.raises(SystemExit):
        cli.main([*argv[:2], walk_logs["nominal"], *argv[3:]])
    assert "other figures, knobs, records" in capsys.readouterr().err
    # a see-saw record and the log, fitted together: both experiments' figures
    from hexapod_gym.identification import protocol as P
    from hexapod_gym.identification.__main__ import simulate
    from hexapod_gym.identification.record_objective import FEATURES as SEESAW

    rec = tmp_path / "r.npz"
    simulate(0.01, latency_steps=2, protocol=P.IdentificationProtocol(hold_s=0.5)).save(rec)
    both = [*argv[:-7], "--trials", "1", "--storage", f"sqlite:///{tmp_path / 'both.db'}",
            "--out", str(tmp_path / "both"), "--no-progress", "--record", str(rec)]
    assert cli.main(both) == 0
    report = json.loads((tmp_path / "both" / "plant_identification.json").read_text())
    assert report["fit"] == [*(f.name for f in SEESAW), *(f.name for f in L.FEATURES)]
    md = (tmp_path / "both" / "plant_identification.md").read_text()
    assert md.startswith("# Plant identification against see-saw records and rollout logs")
    with pytest.raises(SystemExit):
        cli.main([*argv[:2], str(tmp_path / "missing.mcap"), *argv[3:]])
    assert "no rollout log" in capsys.readouterr().err


def test_joint_targets_fit_both_kinds_and_refuse_overlaps(walk_logs):
    from hexapod_gym.identification.targets import JointTargets, joint

    log = L.log_targets([walk_logs["nominal"]])
    assert joint([log]) is log
    with pytest.raises(ValueError, match="two or more"):
        JointTargets((log,))
    with pytest.raises(ValueError, match="share figures"):
        JointTargets((log, L.log_targets([walk_logs["latency2"]])))


def test_emulated_robot_walking_log_recovers_its_plant(tmp_path):
    """The recovery test: an emulated robot (the real robot's stack over the pty emulators,
    lockstep) with a known plant walks under the classical controller, logged; the search over
    latency and compliance slope on its log (40 trials) finds the latency exactly and the slope
    within 10 % of its searched range, the best plant is within every feature's tolerance, and
    the truth's replica is too; the consistent set, as a randomisation family
    (``DomainRandomization.from_identification``), lies within 10 % of the slope's range of the
    truth. The robot's stack ran the tables' gains: its log refuses the force-loop calibration
    knobs."""
    pytest.importorskip("optuna")
    truth = {"command_latency_steps": 2, "actuator__compliance_slope_ticks": 64.0}
    path = _rollout(tmp_path / "robot.mcap", "--backend", "emulated", "--lockstep",
                    *WALK[:4], "--seconds", "4", "--plant", json.dumps(truth))
    from hexapod_gym.rollout.log import META_TOPIC, read_log

    assert read_log(path)[META_TOPIC][0]["plant"] == truth
    targets = L.log_targets([path])
    assert targets.run["gains"] == "tables"
    assert "tables' gains" in targets.force_loop_knobs_refused
    assert max(fig.terms(targets.simulate(truth), None, targets.figures).values()) <= 1.0
    storage = f"sqlite:///{tmp_path / 's.db'}"
    with pytest.raises(ps.UsageError, match="tables' gains"):
        ps.run_search(storage, "refused", 1, "pybullet", None, (), progress=False,
                      targets=targets, knobs=["command_latency_steps", "force_loop__standing_k_p"])
    study = ps.run_search(storage, "recover", 40, "pybullet", None, (), progress=False,
                          targets=targets, knobs=list(truth))
    best = study.best_trial.params
    knob = {k.name: k for k in ps.KNOBS}
    assert best["command_latency_steps"] == truth["command_latency_steps"]
    k = knob["actuator__compliance_slope_ticks"]
    assert abs(best[k.name] - truth[k.name]) <= 0.1 * (k.high - k.low), best
    consistent = ps.consistent_plants(study)
    assert consistent and study.best_trial.number == consistent[0].number
    # the consistent set becomes a randomisation family around the truth
    from hexapod_gym.envs.randomization import DomainRandomization

    ps.write_report(study, tmp_path / "report")
    family = DomainRandomization.from_identification(
        str(tmp_path / "report" / "plant_identification.json"))
    assert family.command_latency_steps == (2.0, 2.0)
    lo, hi = family.compliance_slope_ticks
    assert truth[k.name] - 0.1 * (k.high - k.low) <= lo <= hi <= truth[k.name] + 0.1 * (
        k.high - k.low), (lo, hi)


def test_the_log_identification_study_runs_small_and_writes_its_report(tmp_path):
    """studies/log_identification.py, small: one drawn plant, 3 trials, no sensitivity or
    joint search; its report names the truth and the best plant, and --report-only rewrites
    the same report from the JSON."""
    pytest.importorskip("optuna")
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "studies"))
    import log_identification as study

    assert study.main(["--draws", "1", "--trials", "3", "--joint", "0", "--no-sensitivity",
                       "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "log_identification.json").read_text())
    (draw,) = result["recovery"]
    truth = draw["truth"]
    assert 0 <= truth["command_latency_steps"] <= 5
    assert 32 <= truth["actuator__compliance_slope_ticks"] <= 128
    assert draw["trials"] == 3 and math.isfinite(draw["truth_distance"])
    md = (tmp_path / "log_identification.md").read_text()
    assert f"| draw0 | {truth['command_latency_steps']} / " in md
    assert "Sensitivity" not in md and "Joint recovery" not in md
    assert study.main(["--report-only", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "log_identification.md").read_text() == md
