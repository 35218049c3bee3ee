"""The training task mixture: robot groups with their own tasks, checked, laid out over worker
processes, each robot the single env of its group's keyword arguments, and TensorBoard per
group."""

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs import PhantomXPostureEnv
from hexapod_gym.rl.mixture import (
    RobotGroup,
    parse_task_mixture,
    process_segments,
    robot_group_names,
)
from hexapod_gym.rl.vec_env import GroupedVecEnv, MultiProcessVecEnv, make_robot_vec_env

KW = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.06,
      "task": "walk_random_blocks", "terrain_seeds": "0-99"}
MIX = [{"name": "blocks", "robots": 2},
       {"robots": 1, "env_kwargs": {"task": "walk_flat", "terrain_seeds": None}},
       {"name": "steps", "robots": 2,
        "env_kwargs": {"task": "roll_step", "terrain_seeds": None, "episode_seconds": 0.08}}]


def test_groups_merge_their_overrides_over_the_base_and_null_removes_a_key():
    groups = parse_task_mixture(MIX, 5, KW)
    assert [g.name for g in groups] == ["blocks", "walk_flat", "steps"]  # default: the task
    assert [g.robots for g in groups] == [2, 1, 2]
    assert groups[0].env_kwargs == KW
    assert groups[1].env_kwargs["task"] == "walk_flat" and "terrain_seeds" not in \
        groups[1].env_kwargs
    assert groups[2].env_kwargs["episode_seconds"] == 0.08
    assert groups[2].env_kwargs["sim_config"] is KW["sim_config"]
    assert robot_group_names(groups) == ["blocks", "blocks", "walk_flat", "steps", "steps"]


def test_a_group_may_walk_the_terrain_ladder_with_a_curriculum():
    mix = [{"robots": 3},
           {"name": "ladder", "robots": 2, "env_kwargs": {"terrain": "ladder_0"},
            "curriculum": {"max_init_level": 3, "seed": 1}}]
    blocks, lad = parse_task_mixture(mix, 5, KW)
    assert blocks.curriculum is None and blocks.vector_env_kwargs == KW
    assert lad.vector_env_kwargs == {**KW, "terrain": "ladder_0",
                                     "curriculum": {"max_init_level": 3, "seed": 1}}
    assert "curriculum" not in lad.env_kwargs
    venv = make_robot_vec_env(5, 0, None, subprocess=False, groups=[blocks, lad])
    try:
        venv.reset()
        ladder_vec = venv.groups[1].vec
        assert ladder_vec.curriculum is not None and venv.groups[0].vec.curriculum is None
        assert [r["terrain"] for r in ladder_vec.robot_infos] == [
            f"ladder_{k}" for k in ladder_vec.curriculum.level]
    finally:
        venv.close()
    with pytest.raises(ValueError, match="must be a ladder level"):
        parse_task_mixture([{"robots": 5, "curriculum": {}}], 5, KW)
    with pytest.raises(ValueError, match="curriculum: .*max_init_level"):
        parse_task_mixture([{"robots": 5, "env_kwargs": {"terrain": "ladder_0"},
                             "curriculum": {"max_init_level": 99}}], 5, KW)
    with pytest.raises(ValueError, match="curriculum: .*unexpected keyword"):
        parse_task_mixture([{"robots": 5, "env_kwargs": {"terrain": "ladder_0"},
                             "curriculum": {"levels": 3}}], 5, KW)


@pytest.mark.parametrize("mixture, match", [
    ([], "non-empty list"),
    ({"robots": 5}, "non-empty list"),
    ([{"robots": 2}, {"robots": 2, "name": "b"}], "4 robots in all, n_envs is 5"),
    ([{"robots": 0}], "robots must be an integer >= 1"),
    ([{"robots": 5, "tasks": "x"}], r"unknown keys \['tasks'\]"),
    ([{"robots": 5, "env_kwargs": {"observation_history": 3}}], "every group shares"),
    ([{"robots": 5, "env_kwargs": {"controller_params": "walking"}}], "base controller"),
    ([{"robots": 2}, {"robots": 3}], "names must be unique"),
    ([{"robots": 5, "name": "a/b"}], "without '/'"),
    ([{"robots": 5, "env_kwargs": {"task": "fly"}}], r"group 0 \(fly\): .*task"),
    ([{"robots": 5, "env_kwargs": {"episode_seconds": -1.0}}], "episode_seconds"),
])
def test_a_bad_mixture_is_refused_naming_the_problem(mixture, match):
    with pytest.raises(ValueError, match=match):
        parse_task_mixture(mixture, 5, KW)


def test_process_segments_split_the_numbered_robots_across_groups():
    a, b, c = ({"task": t} for t in "abc")
    groups = [RobotGroup("a", 3, a), RobotGroup("b", 2, b), RobotGroup("c", 3, c)]
    assert process_segments(groups, [4, 4]) == [[(3, a), (1, b)], [(1, b), (3, c)]]
    assert process_segments(groups, [8]) == [[(3, a), (2, b), (3, c)]]
    assert process_segments(groups, [3, 2, 3]) == [[(3, a)], [(2, b)], [(3, c)]]
    with pytest.raises(ValueError, match="does not add up"):
        process_segments(groups, [4, 3])


def _run(venv, steps, seed=7):
    venv.seed(seed)
    out = [venv.reset()]
    rng = np.random.default_rng(0)
    for _ in range(steps):
        venv.step_async(rng.uniform(-1, 1, (venv.num_envs, 6)).astype(np.float32))
        out.append(venv.step_wait())
    return out


def _reference(groups):
    """SB3's DummyVecEnv of single envs, robot j built from its group's kwargs."""
    makers = [(lambda kw=g.env_kwargs: PhantomXPostureEnv(**kw))
              for g in groups for _ in range(g.robots)]
    return DummyVecEnv(makers)


def _assert_same(got, ref):
    np.testing.assert_array_equal(got[0], ref[0])
    ends = 0
    for (obs, rew, done, infos), (obs_r, rew_r, done_r, infos_r) in zip(got[1:], ref[1:],
                                                                      strict=True):
        np.testing.assert_array_equal(obs, obs_r)
        np.testing.assert_array_equal(rew.astype(np.float32), rew_r.astype(np.float32))
        np.testing.assert_array_equal(done, done_r)
        for info, info_r in zip(infos, infos_r, strict=True):
            assert info["time_s"] == info_r["time_s"]
            if "terminal_observation" in info:
                ends += 1
                np.testing.assert_array_equal(info["terminal_observation"],
                                              info_r["terminal_observation"])
    return ends


def test_each_robot_of_a_mixture_runs_its_groups_single_env_in_one_process_or_several():
    groups = parse_task_mixture(MIX, 5, KW)
    ref = _reference(groups)
    ref_run = _run(ref, 9)
    ref.close()
    one = make_robot_vec_env(5, None, None, subprocess=False, groups=groups)
    try:
        assert isinstance(one, GroupedVecEnv) and one.num_envs == 5
        # the step group's 8-period episodes end on step 8, the others' 6-period ones on 6
        assert _assert_same(_run(one, 9), ref_run) == 3 + 2
        assert one.get_attr("episode_steps") == [6, 6, 6, 8, 8]
        assert [e.config.task for e in (one.groups[0].vec.envs[0], one.groups[2].vec.envs[1])] \
            == ["walk_random_blocks", "roll_step"]
    finally:
        one.close()
    several = make_robot_vec_env(5, None, None, robots_per_process=3, groups=groups)
    try:  # processes of 3 + 2 robots: the first holds blocks x2 + flat, the second the steps
        assert isinstance(several, MultiProcessVecEnv) and several.counts == [3, 2]
        assert _assert_same(_run(several, 9), ref_run) == 5
        assert several.get_attr("episode_steps", indices=[1, 2, 3]) == [6, 6, 8]
    finally:
        several.close()
    with pytest.raises(ValueError, match="5 robots, n_envs is 6"):
        make_robot_vec_env(6, None, None, groups=groups)
    with pytest.raises(ValueError, match="not both"):
        MultiProcessVecEnv([5], groups=groups, task="walk_flat")


def test_groups_with_different_observations_are_refused():
    with pytest.raises(ValueError, match="one policy acts on every group"):
        GroupedVecEnv([(1, {**KW}), (1, {**KW, "observation_history": 2})])


def test_the_config_reads_a_mixture_and_checks_it_against_n_envs(tmp_path):
    from hexapod_gym.rl.hyperparams import load_config

    p = tmp_path / "ppo.yml"
    head = ("PhantomXPosture-v0:\n  n_envs: 3\n  env_kwargs: {task: walk_random_blocks, "
            "terrain_seeds: '0-99'}\nhexapod_gym:\n  PhantomXPosture-v0:\n    task_mixture:\n")
    p.write_text(head + "      - {robots: 2}\n"
                 "      - {robots: 1, env_kwargs: {task: stand, terrain_seeds: null}}\n")
    cfg = load_config(p, "PhantomXPosture-v0")
    assert "task_mixture" not in cfg.algo_kwargs and cfg.as_dict()["task_mixture"] == \
        cfg.task_mixture
    assert [(g.name, g.robots) for g in cfg.robot_groups()] == [("walk_random_blocks", 2),
                                                                ("stand", 1)]
    p.write_text(head + "      - {robots: 2}\n")
    with pytest.raises(ValueError, match="2 robots in all, n_envs is 3"):
        load_config(p, "PhantomXPosture-v0")


def test_train_cli_refuses_an_n_envs_override_that_breaks_the_mixture(tmp_path):
    from hexapod_gym.cli import main

    p = tmp_path / "ppo.yml"
    p.write_text("PhantomXPosture-v0:\n  n_envs: 2\n  env_kwargs: {task: walk_flat}\n"
                 "hexapod_gym:\n  PhantomXPosture-v0:\n    task_mixture:\n"
                 "      - {robots: 1}\n      - {robots: 1, env_kwargs: {task: stand}}\n")
    with pytest.raises(SystemExit) as exc:
        main(["train", "--config", str(p), "--n-envs", "4", "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    assert not (tmp_path / "run").exists()


class _TwoTaskPendulum(gym.Wrapper):
    """Pendulum with made-up episode metrics: each robot's metric is its own index."""

    def __init__(self, env, index):
        super().__init__(env)
        self.index = index

    def step(self, action):
        obs, r, term, trunc, info = self.env.step(action)
        info = {**info, "reward_constant": 1.0}
        if term or trunc:
            info["episode_metrics"] = {"rms_roll_deg": float(self.index)}
            info["ladder_level"] = self.index + 1  # as a curriculum's ended episode
        return obs, r, term, trunc, info


def test_tensorboard_gets_each_groups_metrics_beside_the_pooled_ones(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.logger import configure

    from hexapod_gym.rl.training import EpisodeTermsLogger

    def make(i):
        return lambda: _TwoTaskPendulum(
            gym.wrappers.TimeLimit(gym.make("Pendulum-v1").unwrapped, 50), i)

    env = DummyVecEnv([make(0), make(2), make(4)])
    model = PPO("MlpPolicy", env, n_steps=100, batch_size=100, n_epochs=1, seed=0, device="cpu")
    model.set_logger(configure(str(tmp_path), ["csv"]))
    model.learn(300, callback=EpisodeTermsLogger(["a", "b", "b"]))
    last = list(csv.DictReader((tmp_path / "progress.csv").open()))[-1]
    assert float(last["posture/a/rms_roll_deg"]) == 0.0
    assert float(last["posture/b/rms_roll_deg"]) == 3.0  # robots 1 and 2: (2 + 4) / 2
    assert float(last["posture/rms_roll_deg"]) == 2.0  # pooled over all three
    assert float(last["reward_terms/b/constant"]) == 50.0
    assert float(last["curriculum/b/ladder_level"]) == 4.0
    assert float(last["curriculum/a/ladder_level"]) == 1.0
    with pytest.raises(ValueError, match="2 group names for 3 robots"):
        PPO("MlpPolicy", env, n_steps=100, seed=0, device="cpu").learn(
            100, callback=EpisodeTermsLogger(["a", "b"]))


def test_every_committed_training_config_loads_with_its_mixture():
    """Each YAML under train/ (the ablations' too) is read and checked as `hexapod-gym train`
    reads it; the mixture recipes' groups cover their robots and share one history."""
    from pathlib import Path

    from hexapod_gym.rl.hyperparams import ALGOS, load_config

    root = Path(__file__).resolve().parents[2] / "train"
    paths = sorted(root.rglob("*.yml"))
    assert len(paths) >= 8
    mixtures = 0
    for path in paths:
        algo = next((a for a in ALGOS if path.stem.startswith(a)), None)
        assert algo is not None, f"{path.name}: no algorithm prefix ({ALGOS})"
        cfg = load_config(path, "PhantomXPosture-v0", algo)
        groups = cfg.robot_groups()
        if groups is not None:
            mixtures += 1
            assert sum(g.robots for g in groups) == cfg.n_envs
            assert {g.env_kwargs.get("observation_history") for g in groups} == {
                cfg.env_kwargs.get("observation_history")}
    assert mixtures == 12  # PPO, SAC and the PPO ablations (ladder, asymmetric critic, KL,
    #                       half on the nominal plant, identified latency with and without the
    #                       standing groups' tilt weight, the walking groups with flat paid
    #                       more, the same with a 2 cm residual bound, and on both plant
    #                       families with a 10-period (0.1 s) history and the asymmetric critic,
    #                       and pair 8 deciding at 50 Hz)


def test_ship_keeps_each_groups_curves_and_the_curriculum():
    from hexapod_gym.rl.ship import kept_curve

    for tag in ("posture/rms_roll_deg", "posture/blocks/rms_roll_deg", "posture/stand/fell",
                "reward_terms/flat/tilt", "curriculum/ladder/ladder_level",
                "curriculum/ladder_level", "rollout/ep_rew_mean"):
        assert kept_curve(tag), tag
    for tag in ("posture/blocks/steps", "posture/steps", "train/loss", "posture/a/b/rms_x",
                "rollout/blocks/ep_rew_mean"):
        assert not kept_curve(tag), tag


def test_group_curves_split_the_pooled_and_per_group_posture_and_plot_them(tmp_path):
    from hexapod_gym.benchmark.evaluate import plot_training_curves
    from hexapod_gym.policies import PolicySpec
    from hexapod_gym.rl.curves import group_curves, plot_group_curves, tail_means
    from hexapod_gym.rl.ship import TRAINING_CURVES

    curves = {"posture/rms_roll_deg": [[0, 2.0], [10, 1.0]],
              "posture/flat/rms_roll_deg": [[0, 1.0], [10, 0.5], [20, 0.25], [30, 0.25],
                                            [40, 0.25]],
              "posture/blocks/fell": [[5, 0.0]], "reward_terms/flat/tilt": [[0, -1.0]],
              "posture/blocks/steps": [[0, 9.0]]}
    groups = group_curves(curves)
    assert list(groups) == ["all", "blocks", "flat"]
    assert set(groups["blocks"]) == {"fell"} and groups["flat"]["rms_roll_deg"].shape == (5, 2)
    assert tail_means(groups)["flat"]["rms_roll_deg"] == 0.25  # the last fifth: one point
    assert tail_means(groups)["all"]["rms_roll_deg"] == 1.0
    path = plot_group_curves({"a": groups, "b": {"all": groups["all"]}}, tmp_path / "g.png",
                             validation={"a": (np.array([0, 10]), np.array([-3.0, -2.0]))})
    assert path.stat().st_size > 1000
    # evaluate draws the groups' figure for a mixture's shipped model, not for a plain one
    for name, tags in (("mixture", curves), ("plain", {"posture/rms_roll_deg": [[0, 1.0]]})):
        (tmp_path / name / "eval").mkdir(parents=True)
        (tmp_path / name / "eval" / TRAINING_CURVES).write_text(json.dumps(tags))
    out = tmp_path / "out"
    out.mkdir()
    names = [p.name for p in plot_training_curves(
        [PolicySpec("mixture", "trained", tmp_path / "mixture")], out)]
    assert names == ["training_curves.png", "training_curves_groups.png"]
    names = [p.name for p in plot_training_curves(
        [PolicySpec("plain", "trained", tmp_path / "plain")], out)]
    assert names == ["training_curves.png"]
