"""benchmark.compare: the refactor proof finds every changed number, ignores timings, applies
renames and prefix exclusions."""

import json

from hexapod_gym.benchmark.compare import compare, main


def _runs(path, rows):
    path.mkdir(parents=True, exist_ok=True)
    (path / "runs.json").write_text(json.dumps(rows))
    return path


ROW = {"scenario": "walk_blocks", "variant": "fwd", "policy": "classical", "rms_roll_deg": 0.5,
       "wall_s": 3.0, "step_rise_time_median_s": float("nan"),
       "step_responses": [{"rise_time_s": 0.5}]}


def test_identical_results_compare_equal_whatever_the_timings(tmp_path):
    a = _runs(tmp_path / "a", [ROW])
    b = _runs(tmp_path / "b", [{**ROW, "wall_s": 9.0}])  # NaN == NaN, timings left out
    assert compare(a, b) == []
    assert main([str(a), str(b)]) == 0


def test_a_changed_number_a_missing_row_and_renames(tmp_path, capsys):
    a = _runs(tmp_path / "a", [ROW])
    changed = {**ROW, "rms_roll_deg": 0.5000000001}
    b = _runs(tmp_path / "b", [changed])
    diffs = compare(a, b)
    assert len(diffs) == 1 and "rms_roll_deg" in diffs[0]
    assert main([str(a), str(b)]) == 1 and "1 difference" in capsys.readouterr().out
    renamed = _runs(tmp_path / "c", [{**ROW, "scenario": "walk_table_e1"}])
    assert any("only in" in d for d in compare(a, renamed))
    assert compare(a, renamed, {"walk_blocks": "walk_table_e1"}) == []
    step_changed = _runs(tmp_path / "d", [{**ROW, "step_responses": [{"rise_time_s": 0.6}]}])
    assert compare(a, step_changed) and compare(a, step_changed, ignore=("step_",)) == []


def test_summary_tabulates_the_groups_that_moved(tmp_path, capsys):
    full = {**ROW, "max_abs_roll_deg": 2.0, "max_abs_pitch_deg": 1.0, "rms_pitch_deg": 0.4,
            "fell": False}
    still = {**full, "scenario": "height_step"}
    a = _runs(tmp_path / "a", [full, {**full, "variant": "back", "rms_roll_deg": 0.7}, still])
    b = _runs(tmp_path / "b", [{**full, "rms_roll_deg": 0.9},
                               {**full, "variant": "back", "rms_roll_deg": 0.7}, still])
    assert main([str(a), str(b), "--summary"]) == 1
    out = capsys.readouterr().out
    assert "0.60 -> 0.80" in out  # the mean RMS roll over the two runs
    assert "height_step" not in out.split("runs.json")[0]  # unchanged groups are left out
    from hexapod_gym.benchmark.compare import summary

    assert summary(a, a) == "no figure moved"
