"""Model selection on the validation pool (hexapod_gym.benchmark.selection): pair 7's rule,
checked against the choices the training-pilot report made by hand."""
import json
from pathlib import Path

import pytest

from hexapod_gym.benchmark import selection

REPORTS = Path(__file__).resolve().parents[2] / "docs" / "reports" / "training_pilots"


def _evaluation(changes: dict[str, dict[str, tuple[float, float]]]) -> dict:
    """An evaluation.json's against_best section: policy -> group -> (roll, pitch) change."""
    return {"against_best": {
        policy: {group: {"estimates": {"rms_roll_deg": {"mean": roll}, "rms_pitch_deg": {"mean": pitch}}}
                 for group, (roll, pitch) in groups.items()}
        for policy, groups in changes.items()}}


def test_the_score_is_the_mean_of_four_changes_and_ignores_other_groups():
    ev = _evaluation({"a": {"random_fields": (-0.1, -0.3), "table_e1": (-0.2, 0.2),
                            "random_fields_dr": (5.0, 5.0)}})
    assert selection.selection_score(ev, "a") == pytest.approx(-0.1)
    assert selection.selection_score(ev, "a", groups=["random_fields_dr"]) == pytest.approx(5.0)


def test_each_seed_keeps_its_lowest_score_and_the_top_seed_is_the_lowest_kept():
    ev = _evaluation({"s0_best": {"random_fields": (-0.1, -0.1), "table_e1": (-0.1, -0.1)},
                      "s0_final": {"random_fields": (-0.2, -0.2), "table_e1": (-0.2, -0.2)},
                      "s1_best": {"random_fields": (-0.3, -0.3), "table_e1": (-0.3, -0.3)},
                      "s1_final": {"random_fields": (0.0, 0.0), "table_e1": (0.0, 0.0)}})
    kept = selection.select(ev, {"0": ["s0_best", "s0_final"], "1": ["s1_best", "s1_final"]})
    assert [k.kept for k in kept] == ["s0_final", "s1_best"]
    assert selection.top_seed(kept).seed == "1"


def test_a_tie_keeps_the_candidate_listed_first():
    same = {"random_fields": (-0.1, -0.1), "table_e1": (-0.1, -0.1)}
    ev = _evaluation({"x": same, "y": same})
    assert selection.select(ev, {"0": ["y", "x"]})[0].kept == "y"


@pytest.mark.parametrize("pair, expected, top", [
    ("pair7", ["p7_s0_final", "p7_s1_best", "p7_s2_best"], "2"),
    ("pair8", ["p8_s0_final", "p8_s1_best", "p8_s2_final"], "2"),
])
def test_the_rule_reproduces_the_committed_pilots_choices(pair, expected, top):
    """The choices the report made by hand (its tables: pair 7 -7.3/-9.9, -11.2/-8.7,
    -13.5/-9.2 %; pair 8 -10.5/-11.2, -10.4/-10.4, -3.7/-15.1 %), from the committed run."""
    ev = json.loads((REPORTS / pair / "validation" / "evaluation.json").read_text())
    p = pair[-1]
    kept = selection.select(ev, {s: [f"p{p}_s{s}_best", f"p{p}_s{s}_final"] for s in "012"})
    assert [k.kept for k in kept] == expected
    assert selection.top_seed(kept).seed == top
    if pair == "pair8":
        assert 100 * kept[2].scores["p8_s2_final"] == pytest.approx(-15.05, abs=0.01)


def test_missing_pieces_are_named():
    ev = _evaluation({"a": {"random_fields": (-0.1, -0.1)}})
    with pytest.raises(ValueError, match="against_best"):
        selection.selection_score({"comparisons": {}}, "a")
    with pytest.raises(ValueError, match="'b' is not in the evaluation"):
        selection.selection_score(ev, "b")
    with pytest.raises(ValueError, match="group 'table_e1'"):
        selection.selection_score(ev, "a")
    nan = _evaluation({"a": {"random_fields": (float("nan"), 0.0), "table_e1": (0.0, 0.0)}})
    with pytest.raises(ValueError, match="no finite rms_roll_deg"):
        selection.selection_score(nan, "a")
    with pytest.raises(ValueError, match="listed more than once"):
        selection.select(_evaluation({"a": {"random_fields": (0, 0), "table_e1": (0, 0)}}),
                         {"0": ["a"], "1": ["a"]})
    with pytest.raises(ValueError, match="no candidates"):
        selection.select(ev, {"0": []})


def test_the_command_prints_the_table_and_writes_the_choice(tmp_path, capsys):
    ev = REPORTS / "pair8" / "validation" / "evaluation.json"
    out = tmp_path / "selection.json"
    rc = selection.main([str(ev), "--seed", "0=p8_s0_best,p8_s0_final",
                         "--seed", "2=p8_s2_best,p8_s2_final", "--json", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "| 2 | p8_s2_best -3.75 %, p8_s2_final -15.05 % | p8_s2_final |" in text
    assert "Top seed: 2" in text
    written = json.loads(out.read_text())
    assert written["top_seed"] == "2" and written["seeds"][0]["kept"] == "p8_s0_final"
    with pytest.raises(SystemExit):
        selection.main([str(ev), "--seed", "0"])
    assert "expected SEED=NAME" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        selection.main([str(tmp_path / "none.json"), "--seed", "0=a"])
    assert "no evaluation file" in capsys.readouterr().err
