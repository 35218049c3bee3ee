"""The shipped residual policy in baselines/ loads by name and runs an episode."""

import json

from hexapod_gym.benchmark.policies import BASELINES_DIR, resolve
from hexapod_gym.benchmark.runner import Job, run_jobs
from hexapod_gym.benchmark.suites import Variant
from hexapod_gym.rl.ship import MAX_SHIPPED_BYTES

NAME = "ppo_residual"


def test_shipped_policy_is_complete_and_small():
    folder = BASELINES_DIR / NAME
    for f in ("model.zip", "vecnormalize.pkl", "provenance.json"):
        assert (folder / f).is_file(), f
    assert sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()) <= MAX_SHIPPED_BYTES
    assert (folder / "eval" / "evaluations.npz").is_file()  # its learning curve
    prov = json.loads((folder / "provenance.json").read_text())
    for key in ("git", "command", "config", "seed", "total_timesteps", "wall_time_s", "machine",
                "shipped"):
        assert key in prov, key
    # Trained on random fields only, never on Table E.1 (issue 5).
    assert prov["config"]["env_kwargs"]["terrain"] == "random_blocks"


def test_shipped_policy_loads_by_name_and_walks():
    spec = resolve(NAME)
    assert spec.kind == "trained" and spec.action_repeat >= 1
    variant = Variant("walk_table_e1", "shipped", {"task": "walk_table_e1",
                                                   "episode_seconds": 2.0}, 0)
    row = run_jobs([Job(spec, variant)], progress=False)[0]["row"]
    assert row["steps"] == 200 and row["fell"] == 0.0 and row["distance_x_m"] > 0.1
