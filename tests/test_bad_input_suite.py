"""Issue 27, bad input: each of the 23 cases gives one clear error line naming the parameter
and the problem, or (out-of-range actions) a documented, counted and rate-limited acceptance.

Cases 1-4 are env keywords and actions, 5-10 the robot YAML, 11-15 env keywords and reset
options whose errors did not name them, 16 a corrupt ``vecnormalize.pkl`` and 17 ``hexapod-gym
plot -o`` at an unwritable path. Only case 1 opens a simulator (one short episode, twice).
"""

from __future__ import annotations

import copy
import shutil
import warnings

import numpy as np
import pytest
import yaml

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
from hexapod_gym.real.config import ConfigError, example_config_path, load_config

EXAMPLE = yaml.safe_load(example_config_path().read_text())


def _one_line(exc_type, match, fn):
    """``fn()`` raises ``exc_type`` whose one-line message matches ``match``."""
    with pytest.raises(exc_type, match=match) as info:
        fn()
    assert "\n" not in str(info.value), str(info.value)


def _yaml(tmp_path, edit):
    """load_config of the shipped example with ``edit`` applied to its dict."""
    d = copy.deepcopy(EXAMPLE)
    edit(d)
    p = tmp_path / "robot.yaml"
    p.write_text(yaml.safe_dump(d))
    return lambda: load_config(p)


# ---------------------------------------------------------------------- 1: clipped actions
def _clipped_actions_are_counted_and_warned_at_a_rate(tmp_path):
    from hexapod_gym.envs.phantomx_posture import CLIP_WARN_EVERY

    n_steps = 2 * CLIP_WARN_EVERY + 1
    env = PhantomXPostureEnv(task="stand", sim_config=SimConfig(settle_s=0.1),
                             max_episode_steps=n_steps)
    try:
        for episode in range(2):
            env.reset(seed=0)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                for k in range(n_steps):  # every other action out of range
                    *_, info = env.step(np.full(6, 3.0) if k % 2 == 0 else np.zeros(6))
            clipped = (n_steps + 1) // 2
            assert info["clipped_actions"] == clipped
            assert info["episode_metrics"]["clipped_actions"] == clipped
            msgs = [str(w.message) for w in caught if "clipped" in str(w.message)]
            # the first clipped step, then every CLIP_WARN_EVERY-th, with the count so far
            assert len(msgs) == 1 + clipped // CLIP_WARN_EVERY, msgs
            assert "1 clipped step(s)" in msgs[0] and f"in episode {episode}" in msgs[0]
            assert f"{CLIP_WARN_EVERY} clipped step(s)" in msgs[1]
        with pytest.raises(ValueError, match="NaN or inf"):  # non-finite actions raise
            env.reset(seed=0)
            env.step(np.full(6, np.nan))
    finally:
        env.close()


# ---------------------------------------------------------------------- 16: vecnormalize.pkl
def _corrupt_vecnormalize_pkl_is_named(tmp_path):
    from hexapod_gym.policies.trained import VecNormalizeLoadError, load_trained_policy
    from hexapod_gym.resources import baselines_dir

    shutil.copy(baselines_dir() / "ppo_residual" / "model.zip", tmp_path / "model.zip")
    (tmp_path / "vecnormalize.pkl").write_bytes(b"not a pickle")
    _one_line(VecNormalizeLoadError, r"vecnormalize\.pkl: cannot load the VecNormalize "
              r"statistics beside model\.zip", lambda: load_trained_policy(tmp_path))


# ---------------------------------------------------------------------- 17: plot -o
def _plot_to_an_unwritable_path_is_a_usage_error(tmp_path, capsys):
    from hexapod_gym import cli
    from hexapod_gym.rollout.log import McapLogger

    log = tmp_path / "run.mcap"
    with McapLogger(log, time_source="sim") as lg:
        for k in range(3):
            lg.tick({"tick": k, "t": 0.01 * k, "phase": "control", "roll_deg": 0.0,
                     "pitch_deg": 0.0, "height_m": 0.12, "foot_forces_n": [[0.0, 0.0, 3.5]] * 6})
    with pytest.raises(SystemExit) as exc:
        cli.main(["plot", str(log), "-o", "/proc/x.png"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == ("hexapod-gym plot: error: -o /proc/x.png: cannot write the PNG there "
                       "(No such file or directory)"), err
    assert "Traceback" not in "\n".join(err)


def _stand(**kw):
    return lambda: PhantomXPostureEnv(task="stand", **kw)


def _reset_with_terrain_seed(seed):
    env = PhantomXPostureEnv(terrain="random_blocks")
    try:
        env.reset(seed=0, options={"terrain_seed": seed})
    finally:
        env.close()


#: (case, check(tmp_path, capsys)).
CASES = [
    # accepted silently before
    ("01_out_of_range_action_counted", lambda tmp, cap: _clipped_actions_are_counted_and_warned_at_a_rate(tmp)),
    ("02_residual_limit_m", lambda tmp, cap: _one_line(
        ValueError, r"residual_limit_m must be <= 0\.05 m .*§6\.1\.4\.1\), got 1\.0",
        _stand(residual_limit_m=1.0))),
    ("03_start_xy_m_off_terrain", lambda tmp, cap: _one_line(
        ValueError, r"start_xy_m \(1000000\.0, 1000000\.0\) is off the terrain 'table_e1': it "
                    r"spans x in \[-1\.2, 1\.2\] m, y in \[-0\.6, 0\.6\] m",
        lambda: PhantomXPostureEnv(start_xy_m=(1e6, 1e6)))),
    ("04_max_episode_steps", lambda tmp, cap: _one_line(
        ValueError, r"max_episode_steps must be a positive integer \(control periods\) or None, "
                    r"got -1", _stand(max_episode_steps=-1))),
    ("05_yaml_no_imu_section", lambda tmp, cap: _one_line(
        ConfigError, r"missing section 'imu' .*not_fitted: \[imu\]",
        _yaml(tmp, lambda d: d.pop("imu")))),
    ("06_yaml_imu_null", lambda tmp, cap: _one_line(
        ConfigError, r"section 'imu' is null .*not_fitted: \[imu\]",
        _yaml(tmp, lambda d: d.__setitem__("imu", None)))),
    ("07_yaml_no_force_section", lambda tmp, cap: _one_line(
        ConfigError, r"missing section 'force' .*not_fitted: \[force\]",
        _yaml(tmp, lambda d: d.pop("force")))),
    ("08_yaml_sensitivity_booleans", lambda tmp, cap: _one_line(
        ConfigError, r"channels\[0\]\.sensitivity\[0\]: expected a number, got True .*a boolean "
                     r"is not a number",
        _yaml(tmp, lambda d: d["force"]["daqs"][0]["channels"][0].__setitem__(
            "sensitivity", [True, True, True])))),
    ("09_yaml_voltage_range_v", lambda tmp, cap: _one_line(
        ConfigError, r"safety\.voltage_range_v: \[-12\.0, -9\.0\] V must lie within the AX-12A's "
                     r"input voltage limits 6-14 V",
        _yaml(tmp, lambda d: d["safety"].__setitem__("voltage_range_v", [-12, -9])))),
    ("10_yaml_control_period_s", lambda tmp, cap: _one_line(
        ConfigError, r"control_period_s: 0\.5 s outside \[0\.005, 0\.02\] s",
        _yaml(tmp, lambda d: d.__setitem__("control_period_s", 0.5)))),
    # unclear errors before
    ("11_terrain_seeds_empty", lambda tmp, cap: _one_line(
        ValueError, r"terrain_seeds: the seed pool \[\] is empty",
        lambda: PhantomXPostureEnv(terrain="random_blocks", terrain_seeds=[]))),
    ("12_terrain_seeds_text", lambda tmp, cap: _one_line(
        ValueError, r"terrain_seeds: 'abc' in 'abc' is not a seed or a range A-B",
        lambda: PhantomXPostureEnv(terrain="random_blocks", terrain_seeds="abc"))),
    ("13_sim_config_type", lambda tmp, cap: _one_line(
        TypeError, r"sim_config must be a SimConfig \(hexapod_gym\.backends\.config\.SimConfig\) or "
                   r"None, got 'fast'", _stand(sim_config="fast"))),
    ("14_setpoint_schedule_text", lambda tmp, cap: _one_line(
        TypeError, r"setpoint_schedule: must be a list of \(t_s, h_m, roll_rad, pitch_rad\) "
                    r"entries from t on, got 'x'", _stand(setpoint_schedule="x"))),
    ("15_reset_options_terrain_seed", lambda tmp, cap: _one_line(
        TypeError, r"options\['terrain_seed'\] must be an integer, got 'abc'",
        lambda: _reset_with_terrain_seed("abc"))),
    ("16_corrupt_vecnormalize_pkl", lambda tmp, cap: _corrupt_vecnormalize_pkl_is_named(tmp)),
    # a traceback before
    ("17_plot_unwritable_out", lambda tmp, cap: _plot_to_an_unwritable_path_is_a_usage_error(tmp, cap)),
]
#: One case per item 1-17 of the issue (5-10: the six YAML cases; 11-12: the two terrain_seeds).
assert len(CASES) == 17


@pytest.mark.parametrize("check", [c for _, c in CASES], ids=[n for n, _ in CASES])
def test_bad_input(check, tmp_path, capsys):
    check(tmp_path, capsys)


def test_explicit_not_fitted_keeps_the_sensorless_config(tmp_path):
    """The documented way to run without a sensor: not_fitted lists it, its section is absent;
    the config then carries None, as RealBackend expects of a sensor that is not fitted."""
    def drop(d):
        d.pop("imu")
        d.pop("force")
        d["not_fitted"] = ["imu", "force"]
    cfg = _yaml(tmp_path, drop)()
    assert cfg.imu is None and cfg.force is None
    _one_line(ConfigError, r"'imu' is listed in not_fitted but has a section",
              _yaml(tmp_path, lambda d: d.__setitem__("not_fitted", ["imu"])))


def test_accepted_neighbours_of_the_bad_cases():
    """The limits sit where their sources put them: these are still accepted."""
    PhantomXPostureEnv(task="stand", residual_limit_m=0.05).close()
    PhantomXPostureEnv(start_xy_m=(1.2, 0.6)).close()  # the platform's corner
    env = PhantomXPostureEnv(task="stand", max_episode_steps=7)
    assert env.episode_steps == 7
    env.close()
    with pytest.raises(ValueError, match="episode_seconds .* or max_episode_steps"):
        PhantomXPostureEnv(task="stand", max_episode_steps=7, episode_seconds=1.0)
