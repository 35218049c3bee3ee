"""``--ray-address`` past the benchmark: evaluate, ladder, sim2sim and training seeds
(``train --seeds``) on a local Ray give what local workers give, and the usage errors come
before any job. One Ray session for the whole module (starting Ray takes seconds)."""

import importlib.util
import json
import sys

import pytest

from hexapod_gym import cli

ray = pytest.importorskip("ray", reason="needs the cluster extra (make setup-cluster)")

#: Row fields that measure the machine, not the run.
TIMING = {"wall_s", "sim_s_per_wall_s"}


@pytest.fixture(scope="module")
def ray_address():
    from hexapod_gym._cluster import RUNTIME_ENV

    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, runtime_env=RUNTIME_ENV,
                 log_to_driver=False)
    yield "local"  # the commands find this process connected and use that session
    if started:
        ray.shutdown()


def _untimed(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


def _both(argv, tmp_path, ray_address):
    """Run ``argv`` (a hexapod-gym command line) with local workers and on Ray; the two
    output folders."""
    local, on_ray = tmp_path / "local", tmp_path / "ray"
    assert cli.main([*argv, "--out", str(local)]) == 0
    assert cli.main([*argv, "--out", str(on_ray), "--ray-address", ray_address]) == 0
    return local, on_ray


def test_evaluate_on_ray_gives_the_rows_of_local_workers(tmp_path, ray_address):
    local, on_ray = _both(
        ["evaluate", "--policies", "classical", "--baseline", "uncompensated",
         "--terrain-seeds", "20007", "--no-table-e1", "--no-regressions", "--walk-seconds", "1.0",
         "--randomized-plants", "1", "--workers", "1", "--no-progress"],
        tmp_path, ray_address)
    a = json.loads((local / "runs.json").read_text())
    b = json.loads((on_ray / "runs.json").read_text())
    assert len(a) == 4 and _untimed(a) == _untimed(b)  # 2 policies x (field, its _dr plant)
    ea, eb = (json.loads((d / "evaluation.json").read_text()) for d in (local, on_ray))
    assert ea["comparisons"] == eb["comparisons"]
    assert "Ray tasks (cluster local)" in (on_ray / "report.md").read_text()


def test_ladder_on_ray_gives_the_rows_of_local_workers(tmp_path, ray_address, capsys):
    local, on_ray = _both(
        ["ladder", "--policies", "uncompensated", "classical", "--levels", "0,5",
         "--seeds", "20000", "--walk-seconds", "1.0", "--no-plot", "--workers", "1",
         "--no-progress"], tmp_path, ray_address)
    assert "walks on Ray tasks (cluster local)" in capsys.readouterr().out
    a, b = (json.loads((d / "ladder.json").read_text()) for d in (local, on_ray))
    assert len(a["runs"]) == 4 and _untimed(a["runs"]) == _untimed(b["runs"])
    assert a["summary"] == b["summary"]


@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="needs the mujoco extra")
def test_sim2sim_on_ray_gives_the_agreement_of_local_workers(tmp_path, ray_address):
    local, on_ray = _both(
        ["sim2sim", "--quick", "--single", "--names", "height_step", "--mode", "compensated",
         "--jobs", "1", "--quiet"], tmp_path, ray_address)
    a, b = (json.loads((d / "sim2sim.json").read_text()) for d in (local, on_ray))
    assert a and a == b
    assert "Ray tasks (cluster local)" in (on_ray / "sim2sim.md").read_text()


#: A tiny training (Pendulum-v1 stands in for the robot, as in tests/rl): 256 steps a seed.
TINY_PPO = """
Pendulum-v1:
  n_envs: 1
  n_timesteps: 256
  policy: MlpPolicy
  normalize: true
  eval_freq: 128
  n_eval_episodes: 1
  checkpoint_freq: 256
  env_kwargs: {}
  eval_env_kwargs: {}
  n_steps: 128
  batch_size: 64
  n_epochs: 1
  policy_kwargs: "dict(net_arch=[8, 8])"
"""


@pytest.fixture
def tiny_config(tmp_path):
    pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    path = tmp_path / "tiny_ppo.yml"
    path.write_text(TINY_PPO)
    return path


def _train_seeds(config, out, *more):
    return cli.main(["train", "--env", "Pendulum-v1", "--config", str(config), "--seeds", "0-1",
                     "--no-progress", "--out", str(out), *more])


def _check_seed_group(out):
    records = json.loads((out / "seeds.json").read_text())["runs"]
    assert [r["seed"] for r in records] == [0, 1]
    for r, k in zip(records, (0, 1)):
        folder = out / f"seed{k}"
        assert r["folder"].endswith(f"seed{k}")
        for name in ("model.zip", "vecnormalize.pkl", "provenance.json", "eval/evaluations.npz"):
            assert (folder / name).is_file(), (folder, name)
        prov = json.loads((folder / "provenance.json").read_text())
        assert prov["seed"] == k and prov["command"].startswith("hexapod-gym train ")
        assert r["steps"] == prov["total_timesteps"] >= 256
        assert r["wall_time_s"] == prov["wall_time_s"] > 0
        assert isinstance(r["final_eval_reward"], float)
    text = " ".join((out / "seeds.md").read_text().split())  # the table's padding squeezed
    assert "| seed | folder | steps | wall [s] | final eval reward |" in text
    assert "seed0" in text and "seed1" in text
    return records


def test_train_seeds_here_and_as_ray_tasks_write_a_folder_per_seed(tmp_path, tiny_config,
                                                                   ray_address, capsys):
    assert _train_seeds(tiny_config, tmp_path / "here") == 0
    here = _check_seed_group(tmp_path / "here")
    assert _train_seeds(tiny_config, tmp_path / "ray", "--ray-address", ray_address) == 0
    there = _check_seed_group(tmp_path / "ray")
    assert [r["steps"] for r in here] == [r["steps"] for r in there]
    # the same seeded runs wherever they ran (tasks get 1 torch thread: a tolerance, not ==)
    for a, b in zip(here, there):
        assert b["final_eval_reward"] == pytest.approx(a["final_eval_reward"], rel=1e-2)
    out = capsys.readouterr().out
    assert "one after another here" in out and "Ray tasks (cluster local)" in out
    assert out.count("summary: ") == 2


def test_cpus_per_run_follow_the_vector_env():
    pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    from hexapod_gym.rl.hyperparams import ExperimentConfig
    from hexapod_gym.rl.seeds import cpus_per_run

    assert cpus_per_run(ExperimentConfig("ppo", "Pendulum-v1", n_envs=3)) == 3
    assert cpus_per_run(ExperimentConfig("ppo", "PhantomXPosture-v0", n_envs=8,
                                         robots_per_process=4)) == 2
    assert cpus_per_run(ExperimentConfig("ppo", "PhantomXPosture-v0", n_envs=1)) == 1


def _no_jobs(*args, **kwargs):
    raise AssertionError("a job ran before the bad input was reported")


def test_ray_address_without_ray_names_the_cluster_extra_before_any_job(capsys, monkeypatch,
                                                                        tmp_path):
    from hexapod_gym.benchmark import evaluate, ladder, sim2sim
    from hexapod_gym.rl import seeds, training

    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    for module, name in ((evaluate, "run_jobs"), (ladder, "run_jobs"), (sim2sim, "run_many"),
                         (seeds, "train_seeds"), (training, "train")):
        monkeypatch.setattr(module, name, _no_jobs)
    commands = [
        ["evaluate", "--terrain-seeds", "20000", "--no-table-e1", "--no-regressions"],
        ["ladder", "--levels", "0", "--seeds-per-level", "1", "--no-plot"],
        ["train", "--seeds", "0-1"],
        ["train", "--seed", "3"],
    ]
    if importlib.util.find_spec("mujoco") is not None:  # sim2sim names the mujoco extra first
        commands.append(["sim2sim", "--quick", "--single", "--names", "height_step"])
    for i, argv in enumerate(commands):
        assert cli.main([*argv, "--ray-address", "auto", "--out", str(tmp_path / str(i))]) == 2
        assert capsys.readouterr().err == (f"error: hexapod-gym {argv[0]} needs the cluster "
                                           f"extra: pip install 'hexapod_gym[cluster]'\n")


@pytest.mark.parametrize("argv, message", [
    (["--seed", "0", "--seeds", "0-1"], "--seed and --seeds"),
    (["--seeds", "3-1"], "--seeds: range '3-1'"),
    (["--seeds", "0,0"], "--seeds: "),
    (["--seeds", "0-1", "--resume", "ckpt.zip"], "--resume continues one run"),
])
def test_train_seed_list_usage_errors(argv, message, capsys, monkeypatch, tmp_path):
    pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    from hexapod_gym.rl import seeds, training

    monkeypatch.setattr(seeds, "train_seeds", _no_jobs)
    monkeypatch.setattr(training, "train", _no_jobs)
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", *argv, "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "hexapod-gym train: error: " in err and message in err, err
