"""The evaluation protocol: disjoint pools, the test set, paired statistics, the CLI on custom
seeds and files, and a zero residual equal to the classical controller through it."""

import copy
import json
import shutil

import numpy as np
import pytest

from hexapod_gym import resources
from hexapod_gym.benchmark import evaluate
from hexapod_gym.benchmark.stats import bootstrap_mean, iqm, relative_paired_differences
from hexapod_gym.policies import resolve
from hexapod_gym.terrain.seeds import POOLS, TEST_SEEDS, TRAIN_SEEDS, VALIDATION_SEEDS


def test_the_three_pools_are_disjoint_and_training_uses_its_own():
    from pathlib import Path

    from hexapod_gym.benchmark.suites import expand
    from hexapod_gym.rl.hyperparams import load_config
    from hexapod_gym.terrain.seeds import parse_seeds

    sets = {k: set(v) for k, v in POOLS.items()}
    assert not (sets["train"] & sets["validation"] or sets["train"] & sets["test"]
                or sets["validation"] & sets["test"])
    root = Path(__file__).resolve().parents[2]
    for algo in ("ppo", "sac"):
        cfg = load_config(root / "train" / f"{algo}.yml", "PhantomXPosture-v0")
        assert set(parse_seeds(cfg.env_kwargs["terrain_seeds"])) <= sets["train"]
        assert set(parse_seeds(cfg.eval_env_kwargs["terrain_seeds"])) <= sets["validation"]
    bench = [v.env_kwargs["terrain_seed"] for v in expand("full")
             if v.scenario == "walk_random_blocks"]
    assert bench and set(bench) <= sets["test"]  # the benchmark reports on test fields only
    default = [v.env_kwargs["terrain_seed"] for v in evaluate.test_variants(
        list(TEST_SEEDS[:evaluate.DEFAULT_TEST_FIELDS]))
        if v.scenario == "random_fields"]
    assert len(default) == 50 and set(default) <= sets["test"]


def test_test_variants_cover_table_e1_and_its_variants_and_the_regressions():
    vs = evaluate.test_variants([20000, 20001])
    groups = {}
    for v in vs:
        groups.setdefault(v.scenario, []).append(v)
    assert len(groups["random_fields"]) == 2
    e1 = groups["table_e1"]
    assert len(e1) == 6 + 3 * 3  # fwd/back x 3 starts, and 3 variants forward from 3 starts
    assert {v.env_kwargs.get("terrain", "table_e1") for v in e1} == {
        "table_e1", "table_e1_mirrored", "table_e1_reversed", "table_e1_transposed"}
    assert {"flat_walk", "stand", "height_step"} <= set(groups)
    assert len({(v.scenario, v.label) for v in vs}) == len(vs)  # every variant pairs uniquely


def test_bootstrap_iqm_and_paired_differences():
    d = relative_paired_differences([0.8, 0.9, 0.7, 0.85], [1.0, 1.0, 1.0, 1.0])
    e = bootstrap_mean(d)
    assert e.mean == pytest.approx(-0.1875) and e.low <= e.mean <= e.high < 0 and e.below_zero
    assert bootstrap_mean(d) == e  # seeded: reproducible
    noisy = bootstrap_mean([-0.3, 0.4, -0.2, 0.3])
    assert noisy.low < 0 < noisy.high and not noisy.below_zero
    assert iqm([1, 2, 3, 100]) == 2.5 and iqm([1.0, 2.0]) == 1.5
    with pytest.raises(ValueError, match="non-finite"):
        bootstrap_mean([0.1, float("nan")])
    with pytest.raises(ValueError, match="> 0"):
        relative_paired_differences([1.0], [0.0])


def test_goal_needs_both_axes_significant_no_falls_distance_and_no_regression():
    def est(mean, lo, hi):
        from hexapod_gym.benchmark.stats import Estimate

        return Estimate(mean, lo, hi, 10)

    good = {"random_fields": {"estimates": {"rms_roll_deg": est(-0.3, -0.4, -0.2),
                                            "rms_pitch_deg": est(-0.25, -0.3, -0.2)},
                              "falls": 0, "baseline_falls": 0, "distance_fraction": 0.99},
            "flat_walk": {"estimates": {"rms_roll_deg": est(0.02, -0.1, 0.1)},
                          "falls": 0, "baseline_falls": 0, "distance_fraction": 1.0}}
    assert evaluate.goal_met(good)[0]
    for group, key, value in (("random_fields", "rms_pitch_deg", est(-0.25, -0.5, 0.01)),
                              ("random_fields", "rms_roll_deg", est(-0.1, -0.2, -0.05)),
                              ("flat_walk", "rms_roll_deg", est(0.08, 0.0, 0.2))):
        bad = copy.deepcopy(good)
        bad[group]["estimates"][key] = value
        ok, why = evaluate.goal_met(bad)
        assert not ok and any(key in w for w in why)
    falls = {**good, "random_fields": {**good["random_fields"], "falls": 1}}
    assert not evaluate.goal_met(falls)[0]


def test_evaluate_refuses_training_and_validation_seeds(capsys):
    for seeds in (f"{TRAIN_SEEDS[5]}", f"{VALIDATION_SEEDS[0]}-{VALIDATION_SEEDS[2]}"):
        with pytest.raises(SystemExit):
            evaluate.main(["--policies", "classical", "--terrain-seeds", seeds])
        assert "pool" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        evaluate.main(["--terrain-seeds", "5-2"])
    assert "ends before" in capsys.readouterr().err


def test_evaluate_cli_on_custom_seeds_and_a_terrain_file(tmp_path, capsys):
    field = tmp_path / "field.csv"
    np.savetxt(field, np.full((4, 4), 3.0), delimiter=",", fmt="%.0f")
    out = tmp_path / "eval"
    assert evaluate.main(["--policies", "classical", "--baseline", "uncompensated",
                          "--terrain-seeds", "20007", "--terrain-files", str(field),
                          "--no-table-e1", "--no-regressions", "--walk-seconds", "1.0",
                          "--randomized-plants", "1",
                          "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    data = json.loads((out / "evaluation.json").read_text())
    assert data["terrain_seeds"] == [20007] and data["baseline"] == "uncompensated"
    rows = json.loads((out / "runs.json").read_text())
    assert {r["variant"] for r in rows} == {"field20007", "field20007_dr", "file_field"}
    by = {(r["policy"], r["variant"]): r for r in rows}
    # the randomised plant is another plant on the same field
    assert by["classical", "field20007_dr"]["rms_roll_deg"] != by["classical", "field20007"]["rms_roll_deg"]
    assert "random_fields_dr" in data["comparisons"]["classical"]
    assert "### classical vs uncompensated" in (out / "report.md").read_text()


@pytest.mark.parametrize("history", [0, 4])
def test_a_zero_residual_model_is_the_classical_controller_through_the_evaluation(tmp_path,
                                                                                  history):
    """A trained-model folder whose policy outputs exactly 0 gives paired differences of
    exactly 0 against classical on every variant - with an observation history too (the
    evaluation builds the model's env with the history it was trained with)."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    import hexapod_gym  # noqa: F401
    from hexapod_gym.rl.residual_init import ResidualPPOPolicy

    kwargs = {"observation_history": history} if history else {}
    env = gym.make("PhantomXPosture-v0", episode_seconds=0.1, **kwargs)
    model = PPO(ResidualPPOPolicy, env, n_steps=8, batch_size=8, device="cpu")
    folder = tmp_path / "zero"
    folder.mkdir()
    model.save(folder / "model.zip")
    (folder / "provenance.json").write_text(json.dumps({"config": {
        "action_repeat": 1, "env_kwargs": kwargs}}))
    env.close()
    out = tmp_path / "eval"
    assert evaluate.main(["--policies", str(folder), "--terrain-seeds", "20003",
                          "--no-table-e1", "--walk-seconds", "1.0", "--workers", "1",
                          "--no-progress", "--out", str(out)]) == 0
    comp = json.loads((out / "evaluation.json").read_text())["comparisons"]["zero"]
    for group in ("random_fields", "flat_walk", "stand", "height_step"):
        for m, e in comp[group]["estimates"].items():
            assert e["mean"] == 0.0 and e["low"] == 0.0 and e["high"] == 0.0, (group, m)


def test_randomized_plant_variants_pair_every_policy_on_one_plant():
    """The domain-randomised runs: the first N fields once more, seeded by the field (so every
    policy meets the same draw), with the training family's plant and the field kept."""
    vs = evaluate.test_variants([20001, 20002, 20003], table_e1=False, regressions=False,
                                randomized_plants=2)
    dr = [v for v in vs if v.scenario == "random_fields_dr"]
    assert [v.label for v in dr] == ["field20001_dr", "field20002_dr"]
    assert [v.seed for v in dr] == [20001, 20002]
    assert all(v.env_kwargs["domain_randomization"]["terrain_seed"] is False for v in dr)
    assert dr[0].env_kwargs["terrain_seed"] == 20001
    with pytest.raises(ValueError, match="randomized_plants"):
        evaluate.test_variants([20001], randomized_plants=-1)


def test_the_randomised_plants_family_is_chosen_and_checked(capsys):
    """``--plant-family``: the random_fields_dr runs draw from the given family (the rest of
    DomainRandomization's defaults), the field kept the variant's; a bad family is named."""
    from hexapod_gym.envs.randomization import RANDOMIZED_PLANT_FAMILY, DomainRandomization

    family = {"command_latency_steps": [0, 3], "compliance_slope_ticks": [32, 128]}
    vs = evaluate.test_variants([20001], table_e1=False, regressions=False,
                                randomized_plants=1, plant_family=family)
    dr = next(v for v in vs if v.scenario == "random_fields_dr").env_kwargs
    assert dr["domain_randomization"] == {**family, "terrain_seed": False}
    assert DomainRandomization.coerce(dr["domain_randomization"]).command_latency_steps == [0, 3]
    default = evaluate.test_variants([20001], table_e1=False, regressions=False,
                                     randomized_plants=1)
    assert default[-1].env_kwargs["domain_randomization"] == RANDOMIZED_PLANT_FAMILY
    for bad, says in (({"latency": [0, 1]}, "unknown domain randomisation terms"),
                      ({"command_latency_steps": [3, 0]}, "command_latency_steps"),
                      ({"terrain_seed": True}, "terrain_seed must be false")):
        with pytest.raises(ValueError, match=says):
            evaluate.check_plant_family(bad)
    for text, says in (("{nope", "--plant-family"), ("[1, 2]", "mapping")):
        with pytest.raises(SystemExit):
            evaluate.main(["--policies", "classical", "--plant-family", text])
        assert says in capsys.readouterr().err


def test_a_zero_residual_on_tuned_gains_is_classical_tuned_through_the_evaluation(tmp_path):
    """A model folder that carries params.json (a residual trained on tuned gains) runs on those
    gains: with a zero policy it is classical_tuned exactly, and not classical."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    import hexapod_gym  # noqa: F401
    from hexapod_gym.rl.residual_init import ResidualPPOPolicy, zero_action_layer

    env = gym.make("PhantomXPosture-v0", episode_seconds=0.1)
    model = PPO(ResidualPPOPolicy, env, n_steps=8, batch_size=8, device="cpu")
    zero_action_layer(model)
    folder = tmp_path / "zero_tuned"
    folder.mkdir()
    model.save(folder / "model.zip")
    (folder / "provenance.json").write_text(json.dumps({"config": {
        "action_repeat": 1, "env_kwargs": {"controller_params": "classical_tuned"}}}))
    shutil.copyfile(resources.baselines_dir() / "classical_tuned" / "params.json",
                    folder / "params.json")
    env.close()
    spec = resolve(str(folder))
    assert spec.kind == "trained" and spec.params_file == folder / "params.json"
    out = tmp_path / "eval"
    assert evaluate.main(["--policies", str(folder), "--reference", "classical", "classical_tuned",
                          "--terrain-seeds", "20003", "--no-table-e1", "--no-regressions",
                          "--randomized-plants", "0", "--walk-seconds", "1.5", "--workers", "1",
                          "--no-progress", "--out", str(out)]) == 0
    data = json.loads((out / "evaluation.json").read_text())
    vs_tuned = data["references"]["classical_tuned"]["zero_tuned"]["random_fields"]["estimates"]
    assert all(e["mean"] == 0.0 for e in vs_tuned.values())
    vs_classical = data["comparisons"]["zero_tuned"]["random_fields"]["estimates"]
    assert any(e["mean"] != 0.0 for e in vs_classical.values())


def test_evaluate_in_the_other_engine(tmp_path):
    """--backend mujoco runs the same test set in MuJoCo (a policy trained in PyBullet tested in
    the other engine): other numbers than PyBullet's on the same field."""
    import mujoco  # noqa: F401 - the mujoco extra (make test installs it): no silent skip
    rows = {}
    for backend in ("sim", "mujoco"):
        out = tmp_path / backend
        assert evaluate.main(["--policies", "classical", "--baseline", "uncompensated",
                              "--terrain-seeds", "20004", "--no-table-e1", "--no-regressions",
                              "--randomized-plants", "0", "--walk-seconds", "1.0",
                              "--backend", backend, "--workers", "1", "--no-progress",
                              "--out", str(out)]) == 0
        assert json.loads((out / "evaluation.json").read_text())["backend"] == backend
        rows[backend] = {r["policy"]: r for r in json.loads((out / "runs.json").read_text())}
    assert rows["sim"]["classical"]["rms_roll_deg"] != rows["mujoco"]["classical"]["rms_roll_deg"]
    assert rows["mujoco"]["classical"]["distance_x_m"] > 0.03


def _row(policy, group, variant, roll, pitch, height=1.0, fell=0.0):
    return {"row": {"policy": policy, "scenario": group, "variant": variant,
                    "rms_roll_deg": roll, "rms_pitch_deg": pitch, "max_abs_roll_deg": 2 * roll,
                    "max_abs_pitch_deg": 2 * pitch, "rms_height_error_mm": height,
                    "fell": fell, "walked_m": 1.0, "seed": 0}}


def test_the_best_reference_is_chosen_per_group_and_every_other_policy_compared_to_it():
    """Reference a is better on the random fields, b on Table E.1 and the height step: the
    learned policy is compared to a on the first and to b on the others, paired by variant."""
    results = []
    for v in range(6):
        results += [_row("a", "random_fields", f"f{v}", 1.0, 1.0),
                    _row("b", "random_fields", f"f{v}", 2.0, 2.0),
                    _row("ppo", "random_fields", f"f{v}", 0.5, 0.5),
                    _row("a", "table_e1", f"t{v}", 3.0, 3.0),
                    _row("b", "table_e1", f"t{v}", 1.5, 1.5),
                    _row("ppo", "table_e1", f"t{v}", 3.0, 3.0)]
    results += [_row("a", "height_step", "h", 1.0, 1.0, height=5.0),
                _row("b", "height_step", "h", 9.0, 9.0, height=4.0),
                _row("ppo", "height_step", "h", 1.0, 1.0, height=4.2)]
    best = evaluate.best_references(results, ["a", "b"])
    assert best == {"random_fields": "a", "table_e1": "b", "height_step": "b"}
    comp = evaluate.compare_to_best(results, "ppo", best)
    assert comp["random_fields"]["reference"] == "a" and comp["table_e1"]["reference"] == "b"
    assert comp["random_fields"]["estimates"]["rms_roll_deg"].mean == pytest.approx(-0.5)
    assert comp["table_e1"]["estimates"]["rms_roll_deg"].mean == pytest.approx(1.0)
    assert comp["height_step"]["estimates"]["rms_height_error_mm"].mean == pytest.approx(0.05)
    assert "random_fields" not in evaluate.compare_to_best(results, "a", best)  # itself
    ok, why = evaluate.goal_met(comp)
    assert ok is False and any(w.startswith("table_e1 rms_roll_deg") for w in why)
    md = "\n".join(evaluate.comparison_markdown("ppo", "the best reference", comp))
    header, *table = [x for x in md.splitlines() if x.startswith("|")]
    assert [c.strip() for c in header.split("|")[1:3]] == ["group", "reference"]
    assert [c.strip() for c in table[1].split("|")[1:3]] == ["random_fields", "a"]
    # the seed table against the best per group (two "seeds" of one configuration)
    lines = evaluate.seed_group_markdown("ppo", ["ppo", "ppo"], best, results,
                                         "the best reference")
    assert lines[0] == "### ppo: 2 training seeds vs the best reference"
    assert any("-50.0 %" in x for x in lines) and any("+100.0 %" in x for x in lines)
