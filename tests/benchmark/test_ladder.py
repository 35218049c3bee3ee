"""``hexapod-gym ladder``: the ladder evaluation end to end on a tiny budget, its headline and
its refusals."""

import json

import numpy as np
import pytest

from hexapod_gym.benchmark import ladder
from hexapod_gym.benchmark.stats import Estimate
from hexapod_gym.cli import main as cli_main


def test_ladder_cli_end_to_end_on_a_tiny_budget(tmp_path, capsys):
    out = tmp_path / "ladder"
    assert cli_main(["ladder", "--policies", "uncompensated", "classical", "--levels", "0,11",
                     "--seeds", "20000", "--walk-seconds", "2.5", "--out", str(out),
                     "--workers", "1", "--no-progress"]) == 0
    text = (out / "ladder.md").read_text()
    assert "Highest level crossed without a fall" in text and "test pool" in text
    assert (out / "ladder.png").stat().st_size > 1000
    data = json.loads((out / "ladder.json").read_text())
    assert data["levels"] == [0, 11] and data["seeds"] == [20000]
    runs = data["runs"]
    assert len(runs) == 2 * 2
    assert {r["scenario"] for r in runs} == {"level0", "level11"}
    # 2.5 s is too short to cross: no level counts as crossed
    assert data["summary"]["classical"]["highest_level_crossed"] == -1
    s = data["summary"]
    for pol in ("uncompensated", "classical"):
        for lv in ("0", "11"):
            e = s[pol]["levels"][lv]["rms_pitch_deg"]
            assert e["n"] == 1 and np.isfinite(e["mean"]) and e["mean"] > 0
    assert "| 11 | 20.0 | classical |" in " ".join(text.split())  # the padding squeezed
    assert s["uncompensated"]["vs_baseline"]["11"]["rms_roll_deg"]["n"] == 1
    assert "highest level crossed without a fall" in capsys.readouterr().out


def test_highest_level_is_the_top_of_the_unbroken_run_of_clean_crossings():
    ok = {"falls": 0, "crossed": 3, "runs": 3}
    fell = {"falls": 1, "crossed": 2, "runs": 3}
    stuck = {"falls": 0, "crossed": 2, "runs": 3}
    assert ladder.highest_level_crossed({0: ok, 1: ok, 2: fell, 3: ok}) == 1
    assert ladder.highest_level_crossed({0: ok, 1: stuck}) == 0
    assert ladder.highest_level_crossed({0: fell}) == -1
    assert ladder.highest_level_crossed({2: ok, 3: ok}) == 3


def test_level_summary_and_paired_change():
    rows = [{"policy": p, "scenario": "level2", "variant": f"seed{s}", "fell": 0.0,
             "crossed": 1.0, "max_abs_roll_deg": 2.0 * k, "max_abs_pitch_deg": 1.0,
             "rms_roll_deg": k * (1 + 0.1 * s), "rms_pitch_deg": 0.5, "walked_m": 1.3}
            for p, k in (("a", 2.0), ("b", 1.0)) for s in range(4)]
    results = [{"row": r} for r in rows]
    summ = ladder.level_summary([r for r in rows if r["policy"] == "a"])
    assert summ["runs"] == 4 and summ["falls"] == 0 and summ["crossed"] == 4
    assert isinstance(summ["rms_roll_deg"], Estimate)
    change = ladder.paired_change(results, "a", "b", 2, "rms_roll_deg")
    assert change.mean == pytest.approx(1.0) and change.low == pytest.approx(1.0)
    with pytest.raises(ValueError, match="no runs"):
        ladder.level_summary([])
    assert np.isfinite(change.high)


@pytest.mark.parametrize("argv, message", [
    (["--levels", "0-12"], "ladder level must be in 0..11"),
    (["--levels", "x"], "not a level"),
    (["--seeds", "0-2"], "train pool"),
    (["--seeds", "10000"], "validation pool"),
    (["--seeds-per-level", "0"], "--seeds-per-level must be in"),
    (["--walk-seconds", "0"], "--walk-seconds must be > 0"),
    (["--policies", "no_such_model"], "no_such_model"),
])
def test_ladder_refuses_bad_inputs(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        ladder.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_intervals_over_too_few_seeds_are_not_given_or_judged():
    """Over 3 seeds (fewer than stats.MIN_INTERVAL_N) a 'significant' change was starred from
    an interval too narrow for its level; now no interval is printed and nothing starred."""
    from hexapod_gym.benchmark.stats import MIN_INTERVAL_N, bootstrap_mean

    few = bootstrap_mean([-0.30, -0.28, -0.31])
    many = bootstrap_mean([-0.30, -0.28, -0.31, -0.29, -0.32])
    assert few.n < MIN_INTERVAL_N <= many.n
    assert not ladder._significant(few) and ladder._significant(many)
    assert ladder._ci(few) == "-0.30 (n = 3, no CI)" and "[" in ladder._ci(many)
