"""The SB3 adapter of the vector env: the same data as SB3's own VecEnvs of single envs, in one
process or several, and the training pipeline on it."""

from dataclasses import replace

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import hexapod_gym
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.rl.vec_env import (
    MultiProcessVecEnv,
    SB3VectorEnv,
    make_robot_vec_env,
    split_robots,
)
from hexapod_gym.rl.wrappers import ActionRepeat

KW = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.06}


def _reference(n, repeat=1):
    def make():
        env = PhantomXPostureEnv(**KW)
        return ActionRepeat(env, repeat) if repeat > 1 else env
    return DummyVecEnv([make] * n)


def _run(venv, n, steps, seed=4):
    venv.seed(seed)
    out = [venv.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        venv.step_async(rng.uniform(-1, 1, (n, 6)).astype(np.float32))
        out.append(venv.step_wait())
    return out


def _compare(got, ref):
    np.testing.assert_array_equal(got[0], ref[0])
    dones_seen = 0
    for (obs, rew, done, infos), (obs_r, rew_r, done_r, infos_r) in zip(got[1:], ref[1:],
                                                                      strict=True):
        np.testing.assert_array_equal(obs, obs_r)
        # DummyVecEnv keeps float32 rewards, SubprocVecEnv and the adapter float64
        np.testing.assert_array_equal(rew.astype(np.float32), rew_r.astype(np.float32))
        np.testing.assert_array_equal(done, done_r)
        for info, info_r in zip(infos, infos_r, strict=True):
            assert info["TimeLimit.truncated"] == info_r["TimeLimit.truncated"]
            assert ("terminal_observation" in info) == ("terminal_observation" in info_r)
            if "terminal_observation" in info:
                dones_seen += 1
                np.testing.assert_array_equal(info["terminal_observation"],
                                              info_r["terminal_observation"])
                assert info["TimeLimit.truncated"]  # time limit, not a fall
                assert info["episode"]["l"] == 6 and "episode_metrics" in info
            assert info["time_s"] == info_r["time_s"]
    return dones_seen


def test_sb3_vector_env_matches_dummy_vec_env_of_single_envs():
    n = 3
    venv = SB3VectorEnv(n, **KW)
    ref = _reference(n)
    try:
        assert venv.observation_space == ref.observation_space
        assert venv.action_space == ref.action_space
        assert _compare(_run(venv, n, 14), _run(ref, n, 14)) == 2 * n
        assert venv.get_attr("episode_steps") == [6] * n
        assert venv.env_method("ticks_to_action", np.full(18, 512), indices=[0])[0].shape == (18,)
    finally:
        venv.close()
        ref.close()


def test_processes_of_robots_match_one_process_with_action_repeat():
    assert split_robots(10, 4) == [4, 3, 3] and split_robots(4, 4) == [4]
    with pytest.raises(ValueError):
        split_robots(0, 1)
    n = 4
    venv = make_robot_vec_env(n, None, KW, robots_per_process=2, action_repeat=2)
    ref = _reference(n, repeat=2)
    try:
        assert isinstance(venv, MultiProcessVecEnv) and venv.counts == [2, 2]
        assert venv.num_envs == n
        assert _compare(_run(venv, n, 7), _run(ref, n, 7)) == 2 * n
        assert venv.get_attr("episode_steps", indices=[1, 2]) == [6, 6]
        with pytest.raises(AttributeError):
            venv.get_attr("no_such_attribute")  # a worker's error comes back here
        assert venv.get_attr("episode_steps") == [6] * n  # and the workers go on
    finally:
        venv.close()
        ref.close()
    with pytest.raises(ValueError, match="task="):  # a worker's constructor error too
        MultiProcessVecEnv([1, 1], task="fly", **KW)


def test_training_on_the_vector_env(tmp_path):
    from hexapod_gym.rl.hyperparams import ExperimentConfig
    from hexapod_gym.rl.training import make_vec_env, train

    env = make_vec_env(hexapod_gym.ENV_ID, 2, 0, KW, subprocess=False, robots_per_process=2)
    try:
        assert isinstance(env, SB3VectorEnv) and env.num_envs == 2
    finally:
        env.close()
    env = make_vec_env(hexapod_gym.ENV_ID, 2, 0, KW)  # the default layout: a robot a process
    try:
        assert isinstance(env, MultiProcessVecEnv) and env.counts == [1, 1]
    finally:
        env.close()
    cfg = ExperimentConfig(algo="ppo", env_id=hexapod_gym.ENV_ID, n_envs=2,
                           robots_per_process=2, n_timesteps=64, env_kwargs=KW,
                           eval_freq=64, n_eval_episodes=1, checkpoint_freq=64,
                           algo_kwargs={"n_steps": 32, "batch_size": 32, "n_epochs": 1,
                                        "policy_kwargs": {"net_arch": [8]}})
    model = train(cfg, tmp_path / "run", seed=1, progress_bar=False, subprocess=False)
    assert model.num_timesteps >= 64 and (tmp_path / "run" / "model.zip").is_file()
    assert len(model.ep_info_buffer) > 0  # the adapter's Monitor statistics reach SB3


def test_robots_per_process_config_key(tmp_path):
    from hexapod_gym.rl.hyperparams import load_config

    p = tmp_path / "ppo.yml"
    p.write_text("PhantomXPosture-v0:\n  n_envs: 8\n  robots_per_process: 4\n")
    cfg = load_config(p, "PhantomXPosture-v0")
    assert cfg.robots_per_process == 4 and "robots_per_process" not in cfg.algo_kwargs
    assert load_config(tmp_path / "ppo.yml", "PhantomXPosture-v0").as_dict()[
        "robots_per_process"] == 4
    p.write_text("PhantomXPosture-v0:\n  n_envs: 8\n  robots_per_process: 0\n")
    with pytest.raises(ValueError, match="robots_per_process must be an integer >= 1"):
        load_config(p, "PhantomXPosture-v0")


def test_learner_threads_config_key_sets_torchs_threads(tmp_path, monkeypatch):
    """``learner_threads`` (default 1) is the learner process's torch thread count: train()
    sets it before building the model (torch's one-per-core default spins against the env
    workers)."""
    import torch

    from hexapod_gym.rl import training
    from hexapod_gym.rl.hyperparams import load_config

    p = tmp_path / "ppo.yml"
    p.write_text("PhantomXPosture-v0:\n  n_envs: 2\n")
    assert load_config(p, "PhantomXPosture-v0").learner_threads == 1
    p.write_text("PhantomXPosture-v0:\n  n_envs: 2\nhexapod_gym:\n  PhantomXPosture-v0:\n"
                 "    learner_threads: 2\n")
    cfg = load_config(p, "PhantomXPosture-v0")
    assert cfg.learner_threads == 2 and "learner_threads" not in cfg.algo_kwargs
    for bad in ("0", "1.5", "true"):
        p.write_text(f"PhantomXPosture-v0:\n  learner_threads: {bad}\n")
        with pytest.raises(ValueError, match="learner_threads must be an integer >= 1"):
            load_config(p, "PhantomXPosture-v0")
    seen = []
    monkeypatch.setattr(training, "make_vec_env", lambda *a, **k: seen.append(
        torch.get_num_threads()) or (_ for _ in ()).throw(RuntimeError("stop here")))
    before = torch.get_num_threads()
    try:
        with pytest.raises(RuntimeError, match="stop here"):
            training.train(replace(cfg, learner_threads=1), tmp_path / "run", progress_bar=False)
        assert seen == [1]
    finally:
        torch.set_num_threads(before)


def test_training_on_the_batched_mujoco_env_from_the_yaml(tmp_path):
    """``env_kwargs: {backend: mujoco}`` in the training YAML trains PPO on MuJoCo robots in the
    batched vector env (issue 17): the learner's env steps MujocoBackend robots, the run folder
    records the engine, and the saved model evaluates in MuJoCo."""
    import json

    import mujoco  # noqa: F401 - the mujoco extra (make test installs it): no silent skip

    from hexapod_gym.benchmark.runner import Job, run_jobs
    from hexapod_gym.benchmark.suites import Variant
    from hexapod_gym.policies import resolve
    from hexapod_gym.rl.hyperparams import load_config
    from hexapod_gym.rl.training import train

    (tmp_path / "ppo.yml").write_text(
        "PhantomXPosture-v0:\n  n_envs: 2\n  n_timesteps: 64\n  policy: MlpPolicy\n"
        "  normalize: true\n  eval_freq: 64\n  n_eval_episodes: 1\n  checkpoint_freq: 64\n"
        "  env_kwargs: {backend: mujoco, task: stand, episode_seconds: 0.2}\n"
        "  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
        "  policy_kwargs: \"dict(net_arch=[8])\"\n"
        "hexapod_gym:\n  PhantomXPosture-v0:\n    robots_per_process: 2\n")
    cfg = load_config(tmp_path / "ppo.yml", "PhantomXPosture-v0")
    model = train(cfg, tmp_path / "run", seed=0, progress_bar=False, subprocess=False)
    venv = model.get_env()
    while not isinstance(venv, SB3VectorEnv):
        venv = venv.venv  # VecNormalize (and friends) around the batched env
    assert {e.backend_name for e in venv.vec.envs} == {"mujoco"}  # (closed after training)
    assert venv.reset_infos[0]["backend"] == "mujoco"
    assert model.num_timesteps >= 64
    prov = json.loads((tmp_path / "run" / "provenance.json").read_text())
    assert prov["config"]["env_kwargs"]["backend"] == "mujoco"
    spec = resolve(str(tmp_path / "run"))
    variant = Variant("stand", "mujoco", {"task": "stand", "episode_seconds": 0.2,
                                          "backend": "mujoco"}, 0)
    row = run_jobs([Job(spec, variant)], progress=False)[0]["row"]
    assert row["steps"] == 20 and row["fell"] == 0.0
