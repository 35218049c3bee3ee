"""A trained residual gated to the walking set (``deploy.json``, issue 32): in standing-set
tasks the policy is its base controller bit for bit, in the benchmark's runner and in the
rollout alike; in walking tasks the gate changes nothing."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from hexapod_gym import resources
from hexapod_gym.benchmark.runner import Job, run_job
from hexapod_gym.benchmark.suites import Variant
from hexapod_gym.policies import resolve
from hexapod_gym.policies.resolver import PolicyLoadError
from hexapod_gym.policies.robot import ControllerPolicy, ResidualModelPolicy

#: A shipped residual whose base is a tuned controller (its own params.json).
MODEL = "ppo_residual_tuned"
BASE = "classical_tuned"


@pytest.fixture()
def gated(tmp_path):
    folder = tmp_path / f"{MODEL}_gated"
    shutil.copytree(resources.baselines_dir() / MODEL, folder)
    (folder / "deploy.json").write_text(json.dumps({"residual_modes": ["walking"]}))
    return folder


def _row(policy, task: str, seconds: float) -> dict:
    variant = Variant(task, "gate", {"task": task, "episode_seconds": seconds}, 3)
    return run_job(Job(policy, variant))["row"]


def _metrics(row: dict) -> dict:
    return {k: v for k, v in row.items() if k not in ("policy", "wall_s", "sim_s_per_wall_s")}


def test_deploy_file_sets_the_modes_and_bad_files_are_named(gated, tmp_path):
    assert resolve(MODEL).residual_modes == ("standing", "walking")
    spec = resolve(gated)
    assert spec.residual_modes == ("walking",)
    assert spec.acts_in("walking") and not spec.acts_in("standing")
    assert resolve(BASE).acts_in("standing")  # a zero residual is never gated
    with pytest.raises(ValueError, match="controller mode"):
        spec.acts_in("trotting")
    for bad, match in (("{", "not JSON"), ('{"residual_modes": []}', "non-empty"),
                       ('{"residual_modes": ["flying"]}', "flying"),
                       ('{"residual_modes": ["walking"], "x": 1}', "one key")):
        (gated / "deploy.json").write_text(bad)
        with pytest.raises(PolicyLoadError, match=match):
            resolve(gated)


def test_gated_residual_stands_as_its_base_controller_and_walks_as_the_model(gated):
    stand_gated = _row(resolve(gated), "stand", 1.0)
    assert _metrics(stand_gated) == _metrics(_row(resolve(BASE), "stand", 1.0))
    assert _metrics(_row(resolve(MODEL), "stand", 1.0)) != _metrics(stand_gated)
    walk = _row(resolve(MODEL), "walk_table_e1", 1.0)
    walk_gated = _row(resolve(gated), "walk_table_e1", 1.0)
    assert _metrics(walk_gated) == _metrics(walk)
    assert _metrics(walk) != _metrics(_row(resolve(BASE), "walk_table_e1", 1.0))


def test_rollout_gated_residual_sends_the_base_controllers_goals_when_standing(gated):
    import gymnasium as gym

    import hexapod_gym

    policy = ResidualModelPolicy(resolve(gated), "standing")
    assert not policy.residual_on
    assert ResidualModelPolicy(resolve(gated), "walking").residual_on
    base = ControllerPolicy("compensated", resolve(BASE).params("standing"), 0.01)
    env = gym.make(hexapod_gym.ENV_ID, task="stand",
                   **resolve(gated).env_overrides({"task": "stand"}))
    u = env.unwrapped
    env.reset(seed=3)
    for _ in range(30):
        present, imu, forces = u.last_sensor_reading
        np.testing.assert_array_equal(policy.act(present, imu, forces, (0.0, 0.0, 0.0)),
                                      base.act(present, imu, forces, (0.0, 0.0, 0.0)))
        env.step(np.ones(6))  # any action: only the readings are used
    env.close()
    assert policy.last_observation is None  # the model was never asked


def test_evaluate_header_names_the_gated_models(gated):
    from hexapod_gym.benchmark.evaluate import gated_lines

    assert gated_lines([resolve(MODEL), resolve(BASE)]) == []
    (line, _) = gated_lines([resolve(gated), resolve(MODEL)])
    assert f"{MODEL}_gated (walking only)" in line and f"{MODEL} (" not in line


def test_ship_writes_the_gate_and_a_reship_without_it_removes_it(tmp_path):
    from hexapod_gym.rl.ship import main as ship_main
    from hexapod_gym.rl.ship import ship

    run = tmp_path / "run"
    (run / "best").mkdir(parents=True)
    src = resources.baselines_dir() / MODEL
    shutil.copyfile(src / "model.zip", run / "best" / "best_model.zip")
    shutil.copyfile(src / "vecnormalize.pkl", run / "best" / "vecnormalize.pkl")
    for f in ("provenance.json", "params.json"):
        shutil.copyfile(src / f, run / f)
    dest = ship(run, "gated", dest_root=tmp_path, residual_modes=["walking"])
    assert resolve(dest).residual_modes == ("walking",)
    ship(run, "gated", dest_root=tmp_path)
    assert not (dest / "deploy.json").exists() and resolve(dest).residual_modes == (
        "standing", "walking")
    with pytest.raises(ValueError, match="residual_modes"):
        ship(run, "gated", dest_root=tmp_path, residual_modes=["hopping"])
    with pytest.raises(SystemExit):
        ship_main([str(run), "--name", "x", "--residual-modes", "hopping"])
