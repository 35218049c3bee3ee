"""The training pipeline on a small stand-in env (Pendulum-v1): seconds, not minutes."""

import json

import gymnasium as gym
import numpy as np
import pytest

from hexapod_gym.policies.trained import load_trained_policy
from hexapod_gym.rl.hyperparams import load_config
from hexapod_gym.rl.residual_init import zero_action_layer
from hexapod_gym.rl.training import learning_curve, train

YAML = """
Pendulum-v1:
  n_envs: 2
  n_timesteps: 1024
  policy: MlpPolicy
  normalize: true
  eval_freq: 512
  n_eval_episodes: 1
  checkpoint_freq: 512
  env_kwargs: {}
  eval_env_kwargs: {}
  n_steps: 256
  batch_size: 128
  n_epochs: 2
  learning_rate: 3.0e-4
  policy_kwargs: "dict(net_arch=[16, 16], log_std_init=-1.0)"
"""


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rl")
    cfg_path = folder / "ppo.yml"
    cfg_path.write_text(YAML)
    cfg = load_config(cfg_path, "Pendulum-v1")
    model = train(cfg, folder / "run", seed=3, progress_bar=False, subprocess=True)
    return cfg, folder / "run", model


def test_config_parsing(tmp_path):
    p = tmp_path / "ppo.yml"
    p.write_text(YAML)
    cfg = load_config(p, "Pendulum-v1")
    assert cfg.algo == "ppo" and cfg.n_envs == 2 and cfg.normalize
    assert cfg.algo_kwargs["policy_kwargs"] == {"net_arch": [16, 16], "log_std_init": -1.0}
    with pytest.raises(KeyError, match="no entry"):
        load_config(p, "Nope-v0")
    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / "missing.yml", "Pendulum-v1")
    (tmp_path / "td3.yml").write_text(YAML)
    with pytest.raises(ValueError, match="unknown algorithm"):
        load_config(tmp_path / "td3.yml", "Pendulum-v1")


def test_zero_init_gives_zero_deterministic_actions():
    from stable_baselines3 import PPO, SAC

    env = gym.make("Pendulum-v1")
    for algo in (PPO, SAC):
        model = algo("MlpPolicy", env, seed=0, device="cpu")
        zero_action_layer(model)
        obs = np.random.default_rng(0).uniform(-1, 1, (32, 3)).astype(np.float32)
        actions, _ = model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(actions, 0.0)


def test_training_writes_checkpoints_provenance_and_curve(trained):
    _, run, model = trained
    for name in ("model.zip", "vecnormalize.pkl", "provenance.json", "best/best_model.zip"):
        assert (run / name).is_file(), name
    assert sorted(p.name for p in (run / "checkpoints").glob("*.zip"))
    prov = json.loads((run / "provenance.json").read_text())
    for key in ("git", "command", "config", "seed", "total_timesteps", "wall_time_s", "machine"):
        assert key in prov
    assert prov["seed"] == 3 and prov["total_timesteps"] >= 1024
    steps, mean, _ = learning_curve(run)
    assert len(steps) >= 1 and np.all(np.isfinite(mean))
    assert model.num_timesteps >= 1024


def test_reload_is_deterministic_and_resume_continues(trained):
    cfg, run, _ = trained
    policy = load_trained_policy(run)
    assert policy.vec_normalize is not None and not policy.vec_normalize.training
    obs = np.random.default_rng(1).uniform(-1, 1, (8, 3)).astype(np.float32)
    a1 = policy(obs)
    a2 = load_trained_policy(run)(obs)
    np.testing.assert_array_equal(a1, a2)
    # the statistics are applied: the model sees normalised observations
    raw, _ = policy.model.predict(policy.vec_normalize.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(a1, raw)
    assert policy.action_repeat == cfg.action_repeat == policy.config["action_repeat"]
    checkpoint = max((run / "checkpoints").glob("*.zip"),
                     key=lambda p: int(p.stem.split("_")[-2]))
    resumed = train(cfg, run.parent / "resumed", seed=3, total_timesteps=512,
                    resume_from=checkpoint, progress_bar=False, subprocess=False)
    assert checkpoint.stem == "rl_model_1024_steps"
    assert resumed.num_timesteps >= 1024 + 512
    # a run's final model.zip resumes too, with the vecnormalize.pkl beside it
    again = train(cfg, run.parent / "resumed_final", seed=3, total_timesteps=256,
                  resume_from=run / "model.zip", progress_bar=False, subprocess=False)
    assert again.num_timesteps >= resumed_from_final_steps(run) + 256
    with pytest.raises(FileNotFoundError):
        load_trained_policy(run / "nope")


def resumed_from_final_steps(run) -> int:
    return json.loads((run / "provenance.json").read_text())["total_timesteps"]


def test_checkpoint_vecnormalize_path_names_the_statistics_beside_a_model():
    from pathlib import Path

    from hexapod_gym.rl.training import checkpoint_vecnormalize_path

    assert checkpoint_vecnormalize_path(Path("c/rl_model_1000_steps.zip")) == \
        Path("c/rl_model_vecnormalize_1000_steps.pkl")
    for name in ("model.zip", "best_model.zip", "rl_model_x_steps.zip"):
        assert checkpoint_vecnormalize_path(Path("r") / name) == Path("r/vecnormalize.pkl")


class _TermsPendulum(gym.Wrapper):
    """Pendulum reporting its reward as two terms and episode metrics at the end, as the
    posture env does."""

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        info = {**info, "reward_upright": float(r), "reward_constant": 1.0}
        if term or trunc:
            info["episode_metrics"] = {"rms_roll_deg": 2.0, "fell": False, "label": "x",
                                       "nan_metric": float("nan")}
        return obs, r, term, trunc, info


def test_tensorboard_gets_every_reward_term_and_the_episode_metrics(tmp_path):
    import csv

    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from hexapod_gym.rl.training import EpisodeTermsLogger

    env = _TermsPendulum(gym.wrappers.TimeLimit(gym.make("Pendulum-v1").unwrapped, 50))
    model = PPO("MlpPolicy", env, n_steps=200, batch_size=100, n_epochs=1, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(400, callback=EpisodeTermsLogger())
    rows = list(csv.DictReader((tmp_path / "progress.csv").open()))
    last = rows[-1]
    # 50-step episodes: the constant term sums to 50 per episode, the metrics pass through
    assert float(last["reward_terms/constant"]) == 50.0
    assert float(last["reward_terms/upright"]) < 0.0
    assert float(last["posture/rms_roll_deg"]) == 2.0 and float(last["posture/fell"]) == 0.0
    assert "posture/label" not in last and "posture/nan_metric" not in last


def test_a_residual_on_tuned_gains_records_them_in_the_run_folder(tmp_path):
    from hexapod_gym import resources
    from hexapod_gym.rl.ship import ship
    from hexapod_gym.rl.training import copy_base_params

    assert copy_base_params({"controller_params": "walking"}, tmp_path) is None
    assert copy_base_params({}, tmp_path) is None
    assert not (tmp_path / "params.json").exists()
    src = copy_base_params({"controller_params": "classical_tuned"}, tmp_path)
    assert src == "baselines/classical_tuned"
    assert (tmp_path / "params.json").read_bytes() == (
        resources.baselines_dir() / "classical_tuned" / "params.json").read_bytes()
    with pytest.raises(FileNotFoundError, match="no_such_gains"):
        copy_base_params({"controller_params": "no_such_gains"}, tmp_path)
    # shipping keeps them beside the model
    run = tmp_path
    (run / "best").mkdir()
    for f in ("best/best_model.zip", "best/vecnormalize.pkl"):
        (run / f).write_bytes(b"x")
    (run / "provenance.json").write_text(json.dumps({"config": {}}))
    dest = ship(run, "tuned_residual", dest_root=tmp_path / "baselines")
    assert (dest / "params.json").read_bytes() == (run / "params.json").read_bytes()


def test_ship_keeps_the_training_curves_and_evaluate_plots_them(trained, tmp_path):
    from hexapod_gym.benchmark.evaluate import plot_training_curves
    from hexapod_gym.policies import PolicySpec
    from hexapod_gym.rl.ship import TRAINING_CURVES, ship, training_curves

    _, run, model = trained
    curves = training_curves(run)
    steps = [s for s, _ in curves["rollout/ep_rew_mean"]]
    assert steps == sorted(steps) and steps[-1] <= model.num_timesteps
    dest = ship(run, "pendulum", dest_root=tmp_path)
    assert json.loads((dest / "eval" / TRAINING_CURVES).read_text()) == curves
    assert training_curves(tmp_path / "no_run") == {}
    # the plot draws what the folder kept (here a posture curve written by hand)
    (dest / "eval" / TRAINING_CURVES).write_text(json.dumps(
        {"posture/rms_roll_deg": [[0, 2.0], [100, 1.5], [200, 1.0]]}))
    paths = plot_training_curves([PolicySpec("pendulum", "trained", dest)], tmp_path)
    assert [p.name for p in paths] == ["training_curves.png"] and paths[0].stat().st_size > 1000
    assert plot_training_curves([PolicySpec("classical", "classical")], tmp_path) == []
