"""Shipping the training seeds of one recipe as one policy (``rl.ship.ship_seeds``), and the
thinning of the training curves a shipped folder keeps."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hexapod_gym.policies import resolve
from hexapod_gym.rl.ship import MAX_CURVE_POINTS, main, ship_seeds, thin_curve

ROOT = Path(__file__).resolve().parents[2]


def _fake_run(folder: Path, seed: int) -> Path:
    """A finished run's files, each model's bytes naming its seed and kind."""
    (folder / "best").mkdir(parents=True)
    for f, text in (("best/best_model.zip", f"best{seed}"), ("best/vecnormalize.pkl", f"bn{seed}"),
                    ("model.zip", f"final{seed}"), ("vecnormalize.pkl", f"fn{seed}")):
        (folder / f).write_text(text)
    (folder / "provenance.json").write_text(json.dumps({"seed": seed, "config": {}}))
    return folder


def test_seeds_ship_under_their_training_seed_and_the_top_one_is_the_name(tmp_path):
    runs = [(_fake_run(tmp_path / f"r{s}", s), final) for s, final in ((3, True), (7, False))]
    root = tmp_path / "baselines"
    dest = ship_seeds(runs, "recipe", top_seed=7, seed_selection="seed 7: lower score",
                      dest_root=root, residual_modes=["walking"], selected="by validation")
    assert dest == root / "recipe"
    # each seed's own model (final for seed 3, best for seed 7), the top one is seed 7's best
    assert (dest / "seeds" / "seed3" / "model.zip").read_text() == "final3"
    assert (dest / "seeds" / "seed7" / "model.zip").read_text() == "best7"
    assert (dest / "model.zip").read_text() == "best7"
    assert (dest / "vecnormalize.pkl").read_text() == "bn7"
    prov = json.loads((dest / "provenance.json").read_text())["shipped"]
    assert prov["seeds"] == ["baselines/recipe/seeds/seed3", "baselines/recipe/seeds/seed7"]
    assert prov["seed_selection"] == "seed 7: lower score"
    assert prov["selected"].endswith(": by validation") and prov["source_run"].endswith("r7")
    seed3 = json.loads((dest / "seeds" / "seed3" / "provenance.json").read_text())["shipped"]
    assert seed3["selected"] == "final model: by validation" and "seeds" not in seed3
    # every copy carries the gate
    for folder in (dest, dest / "seeds" / "seed3", dest / "seeds" / "seed7"):
        assert json.loads((folder / "deploy.json").read_text()) == {"residual_modes": ["walking"]}


def test_bad_seed_sets_are_refused_before_anything_is_copied(tmp_path):
    a, b = _fake_run(tmp_path / "a", 0), _fake_run(tmp_path / "b", 0)
    root = tmp_path / "baselines"
    with pytest.raises(ValueError, match="repeat a training seed"):
        ship_seeds([(a, True), (b, True)], "x", 0, "why", dest_root=root)
    c = _fake_run(tmp_path / "c", 1)
    with pytest.raises(ValueError, match="top seed 5"):
        ship_seeds([(a, True), (c, True)], "x", 5, "why", dest_root=root)
    with pytest.raises(ValueError, match="residual_modes"):
        ship_seeds([(a, True), (c, True)], "x", 1, "why", dest_root=root, residual_modes=["fly"])
    assert not root.exists()
    (tmp_path / "d").mkdir()
    with pytest.raises(FileNotFoundError, match="provenance.json missing"):
        ship_seeds([(tmp_path / "d", True)], "x", 0, "why", dest_root=root)
    # a seed folder of an earlier ship that this one would leave behind
    ship_seeds([(a, True), (c, True)], "x", 1, "why", dest_root=root)
    with pytest.raises(ValueError, match="seed0"):
        ship_seeds([(c, True)], "x", 1, "why", dest_root=root)


def test_the_cli_ships_seeds_with_per_run_models(tmp_path, monkeypatch):
    import hexapod_gym.rl.ship as ship_module

    runs = [_fake_run(tmp_path / f"r{s}", s) for s in (0, 1)]
    monkeypatch.setattr(ship_module, "BASELINES_DIR", tmp_path / "baselines")
    assert main([f"{runs[0]}:final", f"{runs[1]}:best", "--name", "rec", "--top-seed", "0",
                 "--seed-selection", "s0"]) == 0
    dest = tmp_path / "baselines" / "rec"
    assert (dest / "model.zip").read_text() == "final0"
    assert (dest / "seeds" / "seed1" / "model.zip").read_text() == "best1"
    for argv in ([str(runs[0]), str(runs[1]), "--name", "rec"],                 # no top seed
                 [str(runs[0]), "--name", "one", "--top-seed", "0"]):           # one run
        with pytest.raises(SystemExit):
            main(argv)


def test_thin_curve_keeps_short_curves_and_averages_long_ones():
    short = [[float(i), float(i)] for i in range(MAX_CURVE_POINTS)]
    assert thin_curve(short) is short
    long = [[float(i), float(i % 2)] for i in range(1000)]
    out = thin_curve(long, max_points=300)
    assert len(out) <= 300 and out[-1][0] == 999.0
    # runs of 4 points: steps 3, 7, ...; each the mean of 0, 1, 0, 1
    assert out[0] == [3.0, 0.5] and out[1] == [7.0, 0.5]
    assert [s for s, _ in out] == sorted(s for s, _ in out)
    with pytest.raises(ValueError, match="max_points"):
        thin_curve(long, max_points=0)


def test_the_shipped_walking_residual_resolves_with_its_gate_and_seeds():
    spec = resolve("ppo_residual_walking")
    assert spec.kind == "trained" and spec.residual_modes == ("walking",)
    prov = json.loads((spec.path / "provenance.json").read_text())["shipped"]
    assert len(prov["seeds"]) == 3
    for seed in prov["seeds"]:
        s = resolve(ROOT / seed)
        assert s.residual_modes == ("walking",) and s.action_repeat == spec.action_repeat
    # the name's model is seed 2's, bit for bit
    top = ROOT / prov["seeds"][2]
    assert (spec.path / "model.zip").read_bytes() == (top / "model.zip").read_bytes()
