"""PhantomXPosture-v0: registration, API checks, determinism, the classical-controller identities,
bad actions, rendering, termination and metrics."""

import math
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest

import hexapod_gym
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.engines import make_sim_backend
from hexapod_gym.control.gait import GaitCommand
from hexapod_gym.control.posture import PostureEstimator
from hexapod_gym.control.posture_controller import PostureController
from hexapod_gym.envs import TASKS, PhantomXPostureEnv
from hexapod_gym.episode.backends import SIM_BACKENDS
from hexapod_gym.robot import geometry

ENV_ID = hexapod_gym.ENV_ID
#: Short settle and episodes keep the API checks fast (the physics is the same).
FAST = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.05}


def make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


def test_import_registers_the_env_without_pybullet():
    code = (
        "import sys, hexapod_gym, gymnasium\n"
        "assert 'PhantomXPosture-v0' in gymnasium.registry\n"
        "spec = gymnasium.spec('PhantomXPosture-v0')\n"
        "assert spec.max_episode_steps is None, spec  # the env owns its time limit\n"
        "assert isinstance(spec.entry_point, str)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'pybullet']\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_defaults_are_the_headline_experiment(backend):
    env = make(backend=backend)
    u = env.unwrapped
    assert isinstance(u, PhantomXPostureEnv)
    assert (u.task, u.terrain_name, u.control_mode, u.controller_mode) == (
        "walk_table_e1", "table_e1", "residual", "compensated")
    assert u.controller_params.mode == "walking"
    assert u.command == GaitCommand(0.082, 0.0, 0.0)
    assert u.start_xy_m == (-0.7, 0.0)
    assert u.episode_steps == 2000
    assert env.spec.max_episode_steps is None  # no TimeLimit: the env truncates itself
    assert u.sim_config.initial_body_height_gait_m == pytest.approx(0.072)
    assert env.action_space.shape == (6,) and env.action_space.dtype == np.float32
    assert env.observation_space.shape == (82,) and env.observation_space.dtype == np.float32
    assert u.domain_randomization is None
    sl = u.observation_slices
    assert sl["present_ticks"] == slice(0, 18) and sl["leg_swing"].stop == 82
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert info["domain_randomization"] == {} and info["backend_seed"] == 0
    env.close()


@pytest.mark.parametrize("mode", ["residual", "servo"])
@pytest.mark.parametrize("task", TASKS)
def test_check_env_gymnasium_and_sb3(task, mode, backend):
    from gymnasium.utils.env_checker import check_env as gym_check
    from stable_baselines3.common.env_checker import check_env as sb3_check

    env = make(task=task, control_mode=mode, backend=backend, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error", category=UserWarning)  # no checker warnings either
        gym_check(env.unwrapped, skip_render_check=True)
        sb3_check(env.unwrapped, warn=True, skip_render_check=True)
    env.close()


def test_servo_and_privileged_spaces(backend):
    env = make(backend=backend, control_mode="servo", privileged_observations=True, **FAST)
    assert env.action_space.shape == (18,)
    assert env.observation_space.shape == (61 + 11,)
    obs, _ = env.reset(seed=1)
    u = env.unwrapped
    pos = obs[u.observation_slices["base_position"]]
    assert pos[0] == pytest.approx(-0.7, abs=0.01)
    env.close()


def rollout(env, seed, steps, actions=None):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for k in range(steps):
        a = np.zeros(env.action_space.shape) if actions is None else actions[k]
        obs, r, term, trunc, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards)


def test_same_seed_same_trajectory_and_different_seeds_differ(backend):
    env = make(episode_seconds=1.0, backend=backend)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (60, 6))
    o1, r1 = rollout(env, 7, 60, actions)
    o2, r2 = rollout(env, 7, 60, actions)
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    o3, _ = rollout(env, 8, 60, actions)
    assert not np.array_equal(o1, o3)  # sensor noise differs
    # An unseeded reset after a seeded one continues the seeded stream deterministically.
    env.reset(seed=7)
    a = env.reset()[0]
    env.reset(seed=7)
    b = env.reset()[0]
    assert np.array_equal(a, b)
    env.close()


def direct_run(env, seed, steps, schedule=()):
    """PostureController on a fresh backend (the env's engine) with its configuration and seed."""
    u = env.unwrapped
    backend = make_sim_backend(SIM_BACKENDS[u.backend_name], u.sim_config, u.terrain, seed)
    ctrl = PostureController(u.controller_params, u.controller_mode, backend.control_period_s)
    sched = list(schedule)
    log = []
    for k in range(steps):
        while sched and k * backend.control_period_s >= sched[0][0] - 1e-9:
            ctrl.set_setpoints(*sched.pop(0)[1:])
        goal = ctrl.step(backend.read_present_ticks(), backend.read_imu(),
                         backend.read_foot_forces_n(), u.command)
        backend.write_goal_ticks(goal)
        backend.step()
        log.append(snapshot(backend, goal))
    backend.close()
    return log


def snapshot(backend, goal):
    pos, quat = backend.true_base_pose()
    return np.concatenate([goal, backend.read_present_ticks(), backend.read_imu().quaternion_wxyz,
                           backend.read_foot_forces_n().ravel(), pos, quat,
                           backend.true_joint_angles_rad()])


def env_run(env, seed, steps, policy=None):
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    log, obs_log, infos = [], [obs], []
    for _ in range(steps):
        a = np.zeros(env.action_space.shape, np.float32) if policy is None else policy(obs)
        obs, _, term, trunc, info = env.step(a)
        goal = (u.controller.diagnostics.goal_ticks if u.controller is not None
                else u.action_to_ticks(a))
        log.append(snapshot(u.backend, goal))
        obs_log.append(obs)
        infos.append(info)
        assert not (term or trunc)
    return log, obs_log, infos


@pytest.mark.parametrize("kwargs", [
    {},  # the headline walk across Table E.1
    {"task": "height_step", "setpoint_schedule": [(0.1, 0.133, 0.0, 0.0), (0.5, 0.113, 0, 0)]},
    {"controller_mode": "uncompensated", "terrain": "random_blocks", "terrain_seed": 3},
])
def test_zero_residual_equals_the_direct_controller_bit_for_bit(kwargs, backend):
    steps = 120
    env = make(backend=backend, **kwargs)
    env_run(env, 99, 10)  # a reused env (reconfigure + reset) equals a fresh backend too
    log, _, _ = env_run(env, 11, steps)
    schedule = env.unwrapped.setpoint_schedule
    ref = direct_run(env, 11, steps, schedule)
    for k, (a, b) in enumerate(zip(log, ref)):
        assert np.array_equal(a, b), f"step {k} differs"
    env.close()


def common_obs(env, obs):
    sl = env.unwrapped.observation_slices
    return np.concatenate([obs[s] for name, s in sl.items() if name in (
        "present_ticks", "imu_quaternion", "imu_roll_pitch", "imu_angular_rate", "foot_forces",
        "command", "setpoints", "height_estimate", "gait_phase", "gait_swing")])


@pytest.mark.parametrize("kwargs", [
    {},
    {"task": "roll_step", "setpoint_schedule": [(0.2, 0.123, 0.06, 0.0)]},
])
def test_servo_classical_policy_equals_zero_residual(kwargs, backend):
    steps = 120
    res = make(backend=backend, **kwargs)
    servo = make(backend=backend, control_mode="servo", **kwargs)
    policy = servo.unwrapped.classical_policy()
    log_r, obs_r, info_r = env_run(res, 4, steps)
    log_s, obs_s, info_s = env_run(servo, 4, steps, policy)
    for k in range(steps):
        assert np.array_equal(log_r[k], log_s[k]), f"trajectory differs at step {k}"
        assert np.array_equal(common_obs(res, obs_r[k + 1]), common_obs(servo, obs_s[k + 1]))
        for term in ("reward_progress", "reward_posture", "reward_height", "reward_energy"):
            assert info_r[k][term] == info_s[k][term]
    # Second episode: the policy resets its controller with the env.
    log_r2, _, _ = env_run(res, 5, 20)
    log_s2, _, _ = env_run(servo, 5, 20, policy)
    assert all(np.array_equal(a, b) for a, b in zip(log_r2, log_s2))
    res.close()
    servo.close()


def test_classical_policy_misuse_raises(backend):
    env = make(backend=backend, control_mode="servo", **FAST)
    policy = env.unwrapped.classical_policy()
    obs, _ = env.reset(seed=0)
    with pytest.raises(ValueError, match="latest observation"):
        policy(obs + 1.0)
    a = policy(obs)
    with pytest.raises(RuntimeError, match="once per env step"):
        policy(obs)
    env.step(a)
    residual = make(backend=backend, **FAST)
    assert np.array_equal(residual.unwrapped.classical_policy()(obs), np.zeros(6, np.float32))
    env.close()
    residual.close()


def test_servo_action_round_trips_every_tick():
    ticks = np.arange(1024)
    a = PhantomXPostureEnv.ticks_to_action(ticks)
    assert a.dtype == np.float32 and a.min() == -1.0 and a.max() == 1.0
    assert np.array_equal(PhantomXPostureEnv.action_to_ticks(a), ticks)


@pytest.mark.parametrize("mode,good", [("residual", 6), ("servo", 18)])
def test_bad_actions_raise_clear_errors(mode, good, backend):
    env = make(backend=backend, control_mode=mode, **FAST)
    env.reset(seed=0)
    u = env.unwrapped
    with pytest.raises(ValueError, match="shape"):
        u.step(np.zeros(good - 1))
    with pytest.raises(ValueError, match="shape"):
        u.step(np.zeros((1, good)))
    bad = np.zeros(good)
    bad[2] = np.nan
    with pytest.raises(ValueError, match="NaN or inf"):
        u.step(bad)
    bad[2] = np.inf
    with pytest.raises(ValueError, match="NaN or inf"):
        u.step(bad)
    with pytest.raises(ValueError, match="numeric"):
        u.step(["a"] * good)
    obs, *_ = u.step(np.full(good, 3.0) if mode == "residual" else np.zeros(good))  # clipped
    assert obs in env.observation_space
    env.close()


def test_step_before_reset_close_twice_and_step_after_close(backend):
    env = PhantomXPostureEnv(backend=backend, **FAST)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6))
    env.close()  # before any reset: nothing to release
    env.close()
    env = make(backend=backend, **FAST)
    env.reset(seed=0)
    env.close()
    env.close()
    with pytest.raises(RuntimeError):
        env.unwrapped.reset(seed=0)


def test_rgb_array_render_headless():
    env = make(render_mode="rgb_array", render_width=96, render_height=64, **FAST)
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (64, 96, 3) and img.dtype == np.uint8
    assert img.std() > 5  # a scene, not a blank frame
    env.step(np.zeros(6))
    assert env.render().shape == (64, 96, 3)
    env.close()
    plain = PhantomXPostureEnv(**FAST)
    plain.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert plain.render() is None
    plain.close()


def test_human_render_without_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform.startswith("linux"):
        with pytest.raises(RuntimeError, match="display"):
            PhantomXPostureEnv(render_mode="human")


def test_bad_configuration_raises(backend):
    with pytest.raises(ValueError, match="task"):
        PhantomXPostureEnv(backend=backend, task="swim")
    with pytest.raises(ValueError, match="terrain"):
        PhantomXPostureEnv(backend=backend, terrain="ice")
    with pytest.raises(ValueError, match="control_mode"):
        PhantomXPostureEnv(backend=backend, control_mode="torque")
    with pytest.raises(ValueError, match="vx"):
        PhantomXPostureEnv(backend=backend, command=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="schedule"):
        PhantomXPostureEnv(backend=backend, setpoint_schedule=[(1.0, 0.1, 0, 0), (0.5, 0.1, 0, 0)])
    with pytest.raises(ValueError, match="episode_seconds"):
        PhantomXPostureEnv(backend=backend, episode_seconds=-1)
    with pytest.raises(ValueError, match="unknown reset options"):
        e = PhantomXPostureEnv(backend=backend, **FAST)
        e.reset(seed=0, options={"terain_seed": 1})


def test_observation_holds_the_sensor_readings(backend):
    env = make(backend=backend, task="stand", sensor_noise=False, **FAST)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    sl = u.observation_slices
    ticks, imu, forces = u.last_sensor_reading
    assert np.allclose(obs[sl["present_ticks"]], ticks / 511.5 - 1, atol=1e-6)
    assert np.allclose(obs[sl["imu_quaternion"]], imu.quaternion_wxyz, atol=1e-6)
    assert np.allclose(obs[sl["foot_forces"]], forces.ravel(), atol=1e-5)
    est = PostureEstimator(u.controller_params.posture).update(ticks, imu.quaternion_wxyz, forces)
    assert obs[sl["height_estimate"]][0] == pytest.approx(est.height_m, abs=1e-6)
    assert obs[sl["setpoints"]][0] == pytest.approx(0.123)
    assert obs[sl["height_estimate"]][0] == pytest.approx(0.123, abs=0.005)
    env.close()


def test_gait_phase_observation_cycles_through_both_tripods(backend):
    env = make(backend=backend, task="walk_flat", episode_seconds=2.0)
    obs, _ = env.reset(seed=0)
    sl = env.unwrapped.observation_slices["gait_phase"]
    angles, swing_sets = [], set()
    for _ in range(199):
        obs, *_ = env.step(np.zeros(6))
        s, c, active = obs[sl]
        if active:
            angles.append(math.atan2(s, c) % (2 * math.pi))
        sw = tuple(np.flatnonzero(obs[env.unwrapped.observation_slices["gait_swing"]] > 0.5))
        if sw:
            swing_sets.add(sw)
    assert swing_sets == {geometry.TRIPOD_A, geometry.TRIPOD_B}
    assert max(angles) > 1.5 * math.pi and min(angles) < 0.5 * math.pi  # full cycle covered
    env.close()


def test_fall_terminates_with_the_fall_penalty(backend):
    # Servo mode, every servo at its centre tick but the femurs, swung to action 0.6: the
    # body drops onto the ground within ~0.4 s in both engines. (With the femurs centred
    # too there is no fall in MuJoCo: its robot stands on that pose; PyBullet's leaves the
    # ground and drifts with no contact reported until it tips, an engine artefact.)
    env = make(backend=backend, control_mode="servo", task="stand", episode_seconds=3.0)
    env.reset(seed=0)
    action = np.zeros(18, np.float32)
    action[1::3] = 0.6  # femurs
    for _ in range(300):
        _, _, term, trunc, info = env.step(action)
        if term or trunc:
            break
    assert term and not trunc and info["fell"]
    assert info["reward_fall"] == -env.unwrapped.reward_weights.fall
    assert info["episode_metrics"]["fell"] == 1.0
    with pytest.raises(RuntimeError, match="reset"):
        env.step(action)
    env.close()


def test_crossing_truncates_and_rewards_add_up(backend):
    env = make(backend=backend, finish_x_m=-0.62, episode_seconds=10.0)  # 8 cm of walking
    env.reset(seed=0)
    total_terms = 0.0
    total = 0.0
    for _ in range(1000):
        _, r, term, trunc, info = env.step(np.zeros(6))
        terms = sum(v for k, v in info.items() if k.startswith("reward_"))
        assert r == pytest.approx(terms, abs=1e-12)
        total += r
        total_terms += terms
        if term or trunc:
            break
    assert trunc and not term and info["crossed"]
    m = info["episode_metrics"]
    assert m["crossed"] and m["distance_x_m"] > 0.07
    assert info["reward_progress"] > 0
    # Running metrics equal the PostureTrace summary.
    for k, v in info["metrics"].items():
        assert v == pytest.approx(m[k], rel=1e-9, abs=1e-12), k
    env.close()


def test_step_test_metrics(backend):
    schedule = [(0.3, 0.133, 0.0, 0.0), (1.8, 0.123, 0.0, 0.0)]
    env = make(task="height_step", setpoint_schedule=schedule, episode_seconds=3.3,
               backend=backend)
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(np.zeros(6))
        if term or trunc:
            break
    m = info["episode_metrics"]
    assert len(m["step_responses"]) == 2
    assert 0.05 < m["step_rise_time_median_s"] < 1.5  # on the FK height estimate
    assert m["step_sse_max_abs_mm"] < 5.0
    env.close()


@pytest.mark.parametrize("task", TASKS)
def test_task_defaults_come_from_the_experiment_registry(task, backend):
    from hexapod_gym.episode.experiments import get_experiment

    e = get_experiment(task)
    env = make(backend=backend, task=task)
    u = env.unwrapped
    assert u.episode_seconds == pytest.approx(e.episode_seconds(e.resolve({})), abs=0.006)
    assert u.controller_params.mode == e.episodic.params
    assert u.terrain_name == e.episodic.terrain
    sched = e.step_schedule(e.resolve({}))
    if sched is None:
        assert u.setpoint_schedule == []
    else:  # one schedule implementation: the experiment's, held 5 s after 2 s by default
        assert [s[0] for s in u.setpoint_schedule] == list(sched.times_s)
        assert u.setpoint_schedule[0][0] == 2.0 and sched.times_s[1] - sched.times_s[0] == 5.0
    env.close()


def test_episode_length_is_the_env_time_limit(backend):
    """The last step of an episode of any length is truncated by the env itself and carries
    the episode metrics (no TimeLimit cuts it short)."""
    env = make(backend=backend, task="stand", episode_seconds=25.0, sim_config=SimConfig(settle_s=0.1))
    env.reset(seed=0)
    n, done = 0, False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(6))
        n += 1
        done = term or trunc
    assert n == 2500 and trunc and not term and "episode_metrics" in info
    env.close()


def test_task_options_shape_the_schedule_and_are_checked(backend):
    env = make(backend=backend, task="height_step", task_options={"hold_s": 1.75, "lead_s": 0.75})
    u = env.unwrapped
    assert u.episode_seconds == pytest.approx(20.0)  # 0.75 + 11 x 1.75
    assert [round(s[0], 6) for s in u.setpoint_schedule[:3]] == [0.75, 2.5, 4.25]
    env.close()
    with pytest.raises(ValueError, match="hold_s"):
        make(backend=backend, task="height_step", task_options={"hold_s": -1})
    with pytest.raises(ValueError, match="servo_loop"):
        make(backend=backend, task="height_step", task_options={"servo_loop": "hexapod_ros"})
    with pytest.raises(ValueError, match="unknown experiment"):
        make(backend=backend, task="jump")


def test_the_old_task_names_are_gone(backend):
    for old in ("walk", "walk_blocks"):  # the old names of walk_table_e1, no longer aliases
        with pytest.raises(ValueError, match="unknown experiment .*walk_table_e1"):
            make(backend=backend, task=old)


def test_residual_action_moves_the_foot_z_references_within_the_bound(backend):
    env = make(backend=backend, residual_limit_m=0.005, **FAST)
    env.reset(seed=0)
    a = np.array([1.0, -1.0, 0.5, 0.0, 0.0, 2.0], np.float32)  # the last one is clipped to 1
    _, _, _, _, info = env.step(a)
    d = env.unwrapped.controller.diagnostics
    expected = 0.005 * np.clip(a, -1, 1)
    assert np.allclose(d.delta_z_residual_m, expected)
    assert np.allclose(d.foot_targets_m[:, 2], d.gait_foot_positions_m[:, 2] + d.delta_z_m + expected)
    assert info["reward_action"] == pytest.approx(-0.1 * np.mean(np.clip(a, -1, 1) ** 2))
    # every term with a non-zero weight, and only those (alive weighs 0 by default)
    keys = {"reward_" + t for t in ("progress", "posture", "height", "action", "energy", "fall")}
    assert keys == {k for k in info if k.startswith("reward_")}
    assert {"time_s", "roll_rad", "pitch_rad", "height_m", "setpoints", "base_position_m",
            "feet_in_contact", "body_contacts", "energy_j", "fell", "crossed", "metrics"} <= set(info)
    env.close()


def test_long_episodes_keep_flat_memory_without_the_trace(backend):
    """keep_trace=False: no per-period sample is kept, the episode metrics are the running
    ones (equal to the trace's to rounding), and memory does not grow with the episode."""
    import tracemalloc

    kw = {"task": "walk_flat", "episode_seconds": 12.0, "sim_config": SimConfig(settle_s=0.1),
          "backend": backend}
    runs = {}
    for keep in (True, False):
        env = make(keep_trace=keep, **kw)
        env.reset(seed=0)
        tracemalloc.start()
        n, done = 0, False
        while not done:
            _, _, term, trunc, info = env.step(np.zeros(6))
            n += 1
            if n == 200:
                base = tracemalloc.get_traced_memory()[0]
            done = term or trunc
        grown = tracemalloc.get_traced_memory()[0] - base
        tracemalloc.stop()
        runs[keep] = (grown, info["episode_metrics"])
        env.close()
    assert runs[True][0] > 150 * 1000  # ~240 B per period with the trace, 1000 periods
    assert runs[False][0] < 30 * 1000  # flat without it
    for k in ("max_abs_roll_deg", "rms_pitch_deg", "rms_height_error_mm", "distance_x_m"):
        assert runs[False][1][k] == pytest.approx(runs[True][1][k], rel=1e-9, abs=1e-12)
    assert not make(task="walk_flat", episode_seconds=700.0).unwrapped._task.keep_trace
    with pytest.raises(ValueError, match="needs the trace"):
        make(task="height_step", keep_trace=False)


@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"sensor_noise": "False"}, TypeError, "sensor_noise must be True or False"),
    ({"privileged_observations": "False"}, TypeError, "privileged_observations"),
    ({"task": "walk_random_blocks", "terrain_seed": 3.9}, TypeError, "terrain_seed"),
    ({"task": "walk_flat", "terrain_seed": 3}, ValueError, "terrain_seed applies"),
    ({"episode_seconds": 0.001}, ValueError, "shorter than one control period"),
    ({"episode_seconds": "20"}, TypeError, "episode_seconds must be a number"),
    ({"residual_limit_m": "0.01"}, TypeError, "residual_limit_m"),
    ({"render_width": 0}, ValueError, "render_width"),
    ({"start_xy_m": (0.0, float("nan"))}, ValueError, "start_xy_m"),
    ({"reward_weights": {"postur": 1.0}}, ValueError, "unknown reward weight"),
    ({"terrain_seeds": "5-2"}, ValueError, "ends before"),
])
def test_bad_keywords_name_the_keyword(kwargs, error, match, backend):
    with pytest.raises(error, match=match):
        make(backend=backend, **kwargs)


def test_step_after_close_is_a_clear_error(backend):
    env = make(backend=backend, **FAST)
    env.reset(seed=0)
    env.close()
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros(6))


def test_out_of_range_actions_are_clipped_and_counted_complex_ones_refused(backend):
    env = make(backend=backend, **{**FAST, "episode_seconds": 0.1})
    env.reset(seed=0)
    with pytest.raises(ValueError, match="real numbers"):
        env.step(np.zeros(6, complex))  # numeric, but complex
    with pytest.warns(UserWarning, match="clipped"):
        _, _, _, _, info = env.step(np.full(6, 1e9))
    assert info["clipped_actions"] == 1
    _, _, _, _, info = env.step(np.zeros(6))
    assert info["clipped_actions"] == 1
    d = env.unwrapped.controller.diagnostics
    assert np.all(d.delta_z_residual_m == 0)  # the zero action passes no residual
    env.close()


def test_controller_params_names_a_tuned_policy(backend):
    """controller_params="classical_tuned" runs the task mode's set of baselines/classical_tuned
    (a residual can be trained on the tuned gains); a name that is nothing is a clear error."""
    from hexapod_gym.backends.config import IDENTIFIED_FORCE_LOOP
    from hexapod_gym.control.params import scale_force_loop
    from hexapod_gym.control.params_io import read_params_file
    from hexapod_gym.resources import baselines_dir

    sets = read_params_file(baselines_dir() / "classical_tuned" / "params.json")
    walk = PhantomXPostureEnv(backend=backend, controller_params="classical_tuned")
    assert walk.controller_params == sets["walking"] != PhantomXPostureEnv(backend=backend).controller_params
    walk.close()
    stand = PhantomXPostureEnv(backend=backend, task="stand", controller_params="classical_tuned")
    # the simulated controller: the set with the simulator's force-loop calibration
    assert stand.controller_params == scale_force_loop(sets["standing"],
                                                       IDENTIFIED_FORCE_LOOP.scales())
    stand.close()
    with pytest.raises(ValueError, match="no_such_gains.*params.json"):
        PhantomXPostureEnv(backend=backend, controller_params="no_such_gains")
    with pytest.raises(TypeError, match="controller_params"):
        PhantomXPostureEnv(backend=backend, controller_params=3)
