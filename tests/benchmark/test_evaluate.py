"""The evaluation's goal check and variants (no simulation)."""

from hexapod_gym.benchmark.evaluate import goal_check, variants
from hexapod_gym.benchmark.policies import PolicySpec


def _row(policy, roll, pitch, dist, fell=0.0, scenario="walk_table_e1"):
    return {"row": {"scenario": scenario, "policy": policy, "rms_roll_deg": roll,
                    "rms_pitch_deg": pitch, "walked_m": dist, "fell": fell}}


def test_goal_check_needs_all_four_conditions():
    spec = PolicySpec("res", "trained")
    good = [_row("classical", 1.0, 1.0, 1.0), _row("res", 0.7, 0.75, 0.96)]
    assert goal_check(good, [spec]).splitlines()[-1].endswith("| yes |")
    for bad in ([_row("classical", 1.0, 1.0, 1.0), _row("res", 0.85, 0.7, 1.0)],      # roll -15 %
                [_row("classical", 1.0, 1.0, 1.0), _row("res", 0.7, 0.7, 0.9)],       # distance
                [_row("classical", 1.0, 1.0, 1.0), _row("res", 0.7, 0.7, 1.0, 1.0)]):  # a fall
        assert goal_check(bad, [spec]).splitlines()[-1].endswith("| no |")


def test_evaluation_terrains_are_table_e1_and_held_out_fields():
    vs = variants(4)
    e1 = [v for v in vs if v.scenario == "walk_table_e1"]
    rand = [v for v in vs if v.scenario == "walk_random_blocks"]
    assert len(e1) == 6 and len(rand) == 4
    assert all(v.env_kwargs["terrain_seed"] >= 10_000 for v in rand)
    assert len({v.env_kwargs["terrain_seed"] for v in rand}) == 4
