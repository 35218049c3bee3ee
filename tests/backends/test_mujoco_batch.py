"""MujocoRobots: N MuJoCo robots stepped at once give the readings of the backends stepped one
by one - the recorded fixtures of the single backend (scripts/record_backend_fixtures.py), bit
for bit, with all seven cases (other terrains, configurations and noise) in one set of robots
stepped in lock step, and robots stepped alone or reset mid-run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from recorder_scripts import load_recorder

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "core" / "mujoco_backend.npz"


REC = load_recorder("record_backend_fixtures")
KEYS = ("present", "quat", "rate", "stamp", "forces", "q", "energy", "time", "qpos", "qvel")


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(FIXTURES) as f:
        return {k: f[k] for k in f.files}


def _readings(b) -> dict[str, np.ndarray]:
    imu = b.read_imu()
    return {"present": b.read_present_ticks(), "quat": imu.quaternion_wxyz,
            "rate": imu.angular_rate_rad_s, "stamp": imu.stamp_s,
            "forces": b.read_foot_forces_n(), "q": b.true_joint_angles_rad(),
            "energy": b.mechanical_energy_j(), "time": b.time_s,
            "qpos": np.array(b.data.qpos), "qvel": np.array(b.data.qvel)}


def _check(name: str, rows: dict[str, list], recorded) -> None:
    for key in KEYS:
        got, want = np.array(rows[key]), recorded[f"{name}/{key}"]
        assert got.shape == want.shape, (name, key)
        same = (got == want).reshape(len(got), -1).all(axis=1)
        assert same.all(), (f"{name}: {key} differs from the recording from period "
                            f"{np.flatnonzero(~same)[0]} on")


def _make(names, **kwargs):
    from hexapod_gym.backends.mujoco_batch import MujocoRobots
    from hexapod_gym.terrain.registry import make_terrain

    configs, terrains = zip(*(REC.config_for(n) for n in names))
    return MujocoRobots(len(names), list(configs), [make_terrain(t) for t in terrains],
                        seed=[5] * len(names), **kwargs)


@pytest.mark.parametrize("nthread", [1, 2])
def test_all_cases_in_lock_step_equal_the_single_backend(recorded, nthread):
    names = list(REC.CASES)
    with _make(names, nthread=nthread) as robots:
        assert len(robots._batches) >= 2  # the board's joints give another layout
        rows = {n: {k: [] for k in KEYS} for n in names}
        goal0 = [b.initial_goal_ticks.astype(float) for b in robots.robots]
        for k in range(REC.TICKS):
            for b, g0 in zip(robots.robots, goal0):
                b.write_goal_ticks(REC.goals(g0, k))
            robots.step()
            for n, b in zip(names, robots.robots):
                for key, v in _readings(b).items():
                    rows[n][key].append(v)
    for n in names:
        _check(n, rows[n], recorded)


def test_a_robot_stepped_alone_and_one_reset_mid_run(recorded):
    """Robot 0 runs the fixture's case stepped on its own (backend.step), robot 1 is stepped
    and reset in between: robot 0 is untouched by it; robot 1 after its reset is the case
    again from the start."""
    with _make(["table_e1", "table_e1"]) as robots:
        b0, b1 = robots.robots
        rows0 = {k: [] for k in KEYS}
        rows1 = {k: [] for k in KEYS}
        g0 = b0.initial_goal_ticks.astype(float)
        for k in range(REC.TICKS):
            if k == 20:
                b1.reset(5)
            b0.write_goal_ticks(REC.goals(g0, k))
            b0.step()
            for key, v in _readings(b0).items():
                rows0[key].append(v)
            if k < 20:
                b1.write_goal_ticks(REC.goals(g0, 3 * k))
                b1.step()
        for k in range(REC.TICKS):
            b1.write_goal_ticks(REC.goals(g0, k))
            robots.step([1])
            for key, v in _readings(b1).items():
                rows1[key].append(v)
    _check("table_e1", rows0, recorded)
    _check("table_e1", rows1, recorded)


def test_ground_truth_of_a_batched_robot_equals_the_single_backend():
    """Contacts, loads and velocities read through the batch copy equal a single backend's."""
    from hexapod_gym.backends.mujoco_backend import MujocoBackend
    from hexapod_gym.terrain.registry import make_terrain

    cfg, terrain = REC.config_for("table_e1")
    single = MujocoBackend(cfg, make_terrain(terrain), seed=5)
    with _make(["table_e1", "table_e1"]) as robots:
        b = robots.robots[1]
        g0 = b.initial_goal_ticks.astype(float)
        for k in range(30):
            for x in (single, b):
                x.write_goal_ticks(REC.goals(g0, k))
            single.step()
            robots.step()
            assert b.body_contacts() == single.body_contacts()
            assert b.leg_contact_loads_n() == single.leg_contact_loads_n()
            for f in ("true_base_velocity", "true_base_pose"):
                for got, want in zip(getattr(b, f)(), getattr(single, f)()):
                    np.testing.assert_array_equal(got, want)
            np.testing.assert_array_equal(b.true_sensor_axes_world(),
                                          single.true_sensor_axes_world())
            np.testing.assert_array_equal(b.true_foot_forces_world_n(),
                                          single.true_foot_forces_world_n())
            np.testing.assert_array_equal(b.read_present_load(), single.read_present_load())
    single.close()


def test_bad_arguments_are_named():
    from hexapod_gym.backends.mujoco_batch import MujocoRobots

    with pytest.raises(ValueError, match="n must be an integer >= 1"):
        MujocoRobots(0)
    with pytest.raises(ValueError, match="one per robot"):
        MujocoRobots(2, seed=[1, 2, 3])
    from hexapod_gym.backends.config import SimConfig

    with pytest.raises(ValueError, match="same physics steps per control period"):
        MujocoRobots(2, [SimConfig(settle_s=0.02), SimConfig(settle_s=0.02, physics_hz=1000.0)])


def test_vector_env_steps_its_mujoco_robots_at_once_with_the_same_trajectories():
    """PhantomXVectorEnv(backend="mujoco") runs its robots in one MujocoRobots; with random
    actions, autoresets and per-robot seeds it gives exactly the observations, rewards and
    flags of one MujocoBackend per robot (batched_physics=False)."""
    from hexapod_gym.envs.vector import PhantomXVectorEnv

    out = {}
    for batched in (True, False):
        env = PhantomXVectorEnv(3, backend="mujoco", batched_physics=batched,
                                autoreset_mode="SameStep", max_episode_steps=15)
        assert (env.mujoco_robots is not None) == batched
        if batched:
            assert all(e.backend is None or e.backend._group is env.mujoco_robots
                       for e in env.envs)
        rng = np.random.default_rng(1)
        obs, _ = env.reset(seed=4)
        rows = [obs]
        for _ in range(35):  # two autoresets per robot
            obs, rew, term, trunc, _ = env.step(rng.uniform(-0.5, 0.5, env.action_space.shape))
            rows += [obs, rew, term, trunc]
        env.close()
        out[batched] = rows
    assert len(out[True]) == len(out[False])
    for a, b in zip(out[True], out[False]):
        np.testing.assert_array_equal(a, b)


def test_block_fields_of_one_grid_share_one_batch_and_the_pad_changes_nothing(monkeypatch):
    """Random fields differ in their non-zero cells, so in geom count and BVH size; the layout
    pad (mujoco_terrain.layout_pad_mjcf) evens both out, so 16 training fields run as one
    mujoco.batch (they ran as 4-7 batches), and a robot's trajectory with the pad equals the
    one without it bit for bit (rigid and foam blocks)."""
    from hexapod_gym.backends import mujoco_backend, mujoco_terrain
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.backends.mujoco_batch import MujocoRobots
    from hexapod_gym.terrain.blocks import BlockField
    from hexapod_gym.terrain.compliance import spx45_contact

    for material in ("rigid", "foam"):
        fields = [BlockField.random(s, material=material) for s in range(16)]
        zeros = {int(np.count_nonzero(f.heights_cm <= 0)) for f in fields}
        assert len(zeros) > 1  # the fields do differ in their block counts
        with MujocoRobots(16, SimConfig(), fields, seed=list(range(16))) as robots:
            assert [len(b.members) for b in robots._batches] == [16], material
            models = [r.model for r in robots.robots]
            assert len({(m.ngeom, m.nbvh, m.nbody) for m in models}) == 1
    fields = [BlockField.random(s, material="rigid") for s in range(2)]

    def trajectory(terrain) -> np.ndarray:
        b = mujoco_backend.MujocoBackend(SimConfig(), terrain, seed=3)
        goal0 = b.initial_goal_ticks.astype(float)
        rows = []
        for k in range(60):
            b.write_goal_ticks(np.rint(goal0 + 30 * np.sin(0.2 * k + np.arange(18)))
                               .astype(np.int64))
            b.step()
            rows.append(np.concatenate([b.data.qpos, b.read_foot_forces_n().ravel()]))
        b.close()
        return np.array(rows)

    for terrain in (fields[1], BlockField.table_e1(**spx45_contact())):
        with_pad = trajectory(terrain)
        with monkeypatch.context() as m:
            m.setattr(mujoco_backend, "layout_pad_mjcf", lambda t: "")
            without = trajectory(terrain)
        assert np.array_equal(with_pad, without)
        assert mujoco_terrain.layout_pad_mjcf(terrain).count("<geom") == 1 + int(
            np.count_nonzero(terrain.heights_cm <= 0)) * (
            2 if terrain.contact_stiffness_n_m is not None else 1)
