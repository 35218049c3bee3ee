"""The benchmark: a tiny suite end to end, reproducibility, and errors before any simulation."""

import csv
import json
import re

import pytest

from hexapod_gym.benchmark import cli
from hexapod_gym.benchmark.runner import Job, run_jobs
from hexapod_gym.benchmark.suites import expand
from hexapod_gym.policies import resolve


def test_tiny_suite_end_to_end(tmp_path):
    out = tmp_path / "bm"
    assert cli.main(["--only", "rocks", "--policies", "uncompensated", "classical",
                     "--workers", "2", "--no-perf", "--no-progress", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "runs.csv").read_text().splitlines()))
    assert {r["policy"] for r in rows} == {"uncompensated", "classical"}
    data = json.loads((out / "runs.json").read_text())
    assert len(data) == 2 and all("rms_roll_deg" in d for d in data)
    report = " ".join((out / "report.md").read_text().split())  # the table's padding squeezed
    assert "| rocks | classical |" in report and "posture_rocks.png" in report
    assert (out / "posture_rocks.png").stat().st_size > 1000
    assert (out / "tilt_spread.png").is_file()
    by = {r["policy"]: r for r in rows}
    # On the rocks the posture controller levels the body the uncompensated gait cannot.
    assert float(by["classical"]["rms_roll_deg"]) < 0.5 * float(by["uncompensated"]["rms_roll_deg"])


def test_same_seed_same_results_regardless_of_workers():
    variants = [v for v in expand("quick", ["walk_flat"])]
    short = [type(v)(v.scenario, v.label, {**v.env_kwargs, "episode_seconds": 1.0}, v.seed)
             for v in variants]
    jobs = [Job(resolve("classical"), v) for v in short] * 1
    a = run_jobs(jobs, workers=1, progress=False)
    b = run_jobs(jobs, workers=2, progress=False)
    keys = ("max_abs_roll_deg", "rms_pitch_deg", "distance_x_m", "steps")
    assert [[r["row"][k] for k in keys] for r in a] == [[r["row"][k] for k in keys] for r in b]


def test_suites_expand_to_the_dissertation_variants():
    full = expand("full")
    e1 = [v for v in full if v.scenario == "walk_table_e1"]
    assert len(e1) == 6  # 3 start positions x forward and back
    assert {v.env_kwargs["command"][0] > 0 for v in e1} == {True, False}
    random_seeds = {v.env_kwargs["terrain_seed"] for v in full if v.scenario == "walk_random_blocks"}
    assert min(random_seeds) >= 10_000  # held-out evaluation seeds only
    assert {v.scenario for v in full} == {"height_step", "roll_step", "pitch_step", "rocks",
                                          "balance_board", "walk_flat", "walk_table_e1",
                                          "walk_random_blocks"}


def test_bad_names_fail_before_simulating(tmp_path, monkeypatch, capsys):
    from hexapod_gym.benchmark import runner

    monkeypatch.setattr(runner, "run_job", lambda job: pytest.fail("simulated"))
    for argv, message in [
        (["--only", "moon_walk"], "unknown experiment.*moon_walk"),
        (["--policies", "classical", str(tmp_path / "missing_model")], "no model.zip"),
        (["--suite", "huge"], "invalid choice: 'huge'"),
    ]:
        with pytest.raises(SystemExit) as exc:
            cli.main([*argv, "--no-perf", "--out", str(tmp_path)])
        assert exc.value.code == 2
        err = capsys.readouterr().err
        assert re.search(f"hexapod-gym benchmark: error: .*{message}", err), err


def test_ray_runs_the_same_jobs_with_the_same_results():
    ray = pytest.importorskip("ray", reason="needs the cluster extra (make setup-cluster)")

    variant = expand("quick", ["walk_flat"])[0]
    short = type(variant)(variant.scenario, variant.label,
                          {**variant.env_kwargs, "episode_seconds": 0.5}, variant.seed)
    jobs = [Job(resolve("classical"), short), Job(resolve("uncompensated"), short)]
    try:
        on_ray = run_jobs(jobs, ray_address="local", progress=False)
    finally:
        ray.shutdown()
    local = run_jobs(jobs, workers=1, progress=False)
    assert [r["row"]["policy"] for r in on_ray] == ["classical", "uncompensated"]
    for a, b in zip(on_ray, local):
        assert a["row"]["max_abs_roll_deg"] == b["row"]["max_abs_roll_deg"]
        assert a["row"]["distance_x_m"] == b["row"]["distance_x_m"]


def test_force_sources_suite_runs_every_source_through_the_benchmark_runner():
    from dataclasses import replace as dc_replace

    from hexapod_gym.episode.force_source import FORCE_SOURCES

    runs = expand("force_sources")
    assert {v.env_kwargs["force_source"] for v in runs} == set(FORCE_SOURCES)
    assert all(v.scenario.endswith(v.env_kwargs["force_source"]) for v in runs)
    assert all(20000 <= v.env_kwargs["terrain_seed"] < 21000
               for v in runs if "terrain_seed" in v.env_kwargs)  # test pool only
    short = [dc_replace(v, env_kwargs={**v.env_kwargs, "episode_seconds": 0.5})
             for v in runs if v.scenario.startswith("height_step_")]
    out = run_jobs([Job(resolve("classical"), v) for v in short], workers=1, progress=False)
    rows = {r["row"]["scenario"]: r["row"] for r in out}
    assert set(rows) == {f"height_step_{s}" for s in FORCE_SOURCES}
    # z-only: the controller reads only z, so the same run; the estimates are other runs
    assert rows["height_step_sensor_z"]["rms_height_error_mm"] == rows["height_step_sensor"]["rms_height_error_mm"]
    assert rows["height_step_estimated_load"]["rms_height_error_mm"] != rows["height_step_sensor"]["rms_height_error_mm"]
