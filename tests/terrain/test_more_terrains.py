"""Slopes, steps, the smooth random heightfield and compliant blocks: each builds in PyBullet
where its description says, and the robot stands on it on its feet."""

import numpy as np
import pybullet as p
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.backends.sim_terrain import build_terrain
from hexapod_gym.robot.urdf import TOTAL_MASS_KG
from hexapod_gym.terrain.base import Heightfield
from hexapod_gym.terrain.compliance import SPX45_CONTACT_STIFFNESS_N_M, spx45_contact
from hexapod_gym.terrain.heightfield import HeightfieldTerrain
from hexapod_gym.terrain.registry import TERRAINS, make_terrain
from hexapod_gym.terrain.slopes import SlopeTerrain, StepTerrain

NEW = ("slope_up", "slope_down", "slope_side", "step_up", "step_down", "smooth_random",
       "table_e1_foam", "ladder_3")


def ray_height(client, x, y):
    return p.rayTest([x, y, 2.0], [x, y, -2.0], physicsClientId=client)[0][3][2]


@pytest.mark.parametrize("name", NEW)
def test_new_terrains_build_where_their_description_says(name):
    assert name in TERRAINS
    terrain = make_terrain(name, seed=5)
    c = p.connect(p.DIRECT)
    try:
        build_terrain(terrain, c)
        rng = np.random.default_rng(0)
        for x, y in rng.uniform([-0.3, -0.3], [1.2, 0.3], (25, 2)):
            assert ray_height(c, x, y) == pytest.approx(terrain.height_at(x, y), abs=2e-3), (x, y)
    finally:
        p.disconnect(c)


@pytest.mark.parametrize("name", ("slope_up", "slope_side", "step_down", "smooth_random",
                                  "table_e1_foam"))
def test_the_robot_stands_on_its_feet_on_the_new_terrains(name):
    terrain = make_terrain(name, seed=5)
    cfg = SimConfig().noiseless()
    start = (-0.7, 0.0) if name == "table_e1_foam" else (0.0, 0.0)
    from dataclasses import replace
    cfg = replace(cfg, initial_xy_m=start)
    with SimBackend(cfg, terrain=terrain, seed=0) as robot:
        goal = robot.initial_goal_ticks
        for _ in range(100):  # 1 s
            robot.write_goal_ticks(goal)
            robot.step()
        feet, links, body = robot.leg_contact_loads_n()
        weight = TOTAL_MASS_KG * 9.81
        assert feet == pytest.approx(weight, rel=0.1)
        assert links < 0.05 * weight and body < 0.05 * weight
        fz = robot.read_foot_forces_n()[:, 2]
        # the stance is rigid (no posture control here): on tilted or rolling ground two feet may
        # lift, but the robot stands on at least four of them
        assert np.sum(fz > 0.5) >= (4 if name in ("slope_side", "smooth_random") else 6), fz


def test_slope_and_step_geometry_and_bad_inputs():
    up = SlopeTerrain(15.0, "up")
    assert up.height_at(0.0, 0.0) == 0.0
    assert up.height_at(0.8, 0.0) == pytest.approx(0.5 * np.tan(np.radians(15)), abs=1e-9)
    assert up.height_at(2.0, 0.0) == pytest.approx(np.tan(np.radians(15)), abs=1e-9)
    side = SlopeTerrain(10.0, "side")
    assert side.height_at(0.5, 0.2) == pytest.approx(0.2 * np.tan(np.radians(10)), abs=1e-9)
    down = StepTerrain(0.05, "down")
    assert down.height_at(0.0, 0.0) == 0.05 and down.height_at(0.4, 0.0) == 0.0
    with pytest.raises(ValueError, match="slope angle_deg"):
        SlopeTerrain(50.0)
    with pytest.raises(ValueError, match="slope direction"):
        SlopeTerrain(5.0, "left")
    with pytest.raises(ValueError, match="step height_m"):
        StepTerrain(-0.01)
    with pytest.raises(ValueError, match="2 x 2"):
        Heightfield(np.zeros((1, 5)), 0.02, (0.0, 0.0))


def test_smooth_random_field_is_seeded_and_band_limited():
    a, b = (HeightfieldTerrain.smooth_random(3) for _ in range(2))
    assert np.array_equal(a.heights_m, b.heights_m)
    assert not np.array_equal(a.heights_m, HeightfieldTerrain.smooth_random(4).heights_m)
    assert np.sqrt(np.mean(a.heights_m ** 2)) == pytest.approx(0.015)
    spec = np.abs(np.fft.fft2(a.heights_m)) ** 2
    k = np.hypot(np.fft.fftfreq(a.heights_m.shape[0], 0.02)[:, None],
                 np.fft.fftfreq(a.heights_m.shape[1], 0.02)[None, :])
    assert spec[k > 1 / (2 * 0.25721) + 1e-9].sum() < 1e-12 * spec.sum()


def test_compliant_blocks_get_the_foam_contact_and_rigid_stays_rigid():
    foam = make_terrain("table_e1")  # foam is the default block material (issue 29)
    assert foam.contact_stiffness_n_m == SPX45_CONTACT_STIFFNESS_N_M == pytest.approx(16200.0)
    for name in ("table_e1_foam", "random_blocks", "table_e1_mirrored", "ladder_3"):
        assert make_terrain(name, 3).contact_stiffness_n_m == SPX45_CONTACT_STIFFNESS_N_M, name
    for name in ("table_e1_rigid", "random_blocks_rigid", "table_e1_mirrored_rigid",
                 "ladder_3_rigid"):
        t = make_terrain(name, 3)
        assert t.contact_stiffness_n_m is None and t.contact_damping_n_s_m is None, name
    assert np.array_equal(make_terrain("random_blocks_rigid", 3).heights_cm,
                          make_terrain("random_blocks", 3).heights_cm)
    c = p.connect(p.DIRECT)
    try:
        built = build_terrain(foam, c)
        info = p.getDynamicsInfo(built.body_ids[-1], -1, physicsClientId=c)
        assert info[9] == pytest.approx(SPX45_CONTACT_STIFFNESS_N_M)  # contact stiffness
        rigid = build_terrain(make_terrain("table_e1_rigid"), c)
        assert p.getDynamicsInfo(rigid.body_ids[-1], -1, physicsClientId=c)[9] < 0  # default
    finally:
        p.disconnect(c)
    from hexapod_gym.terrain.blocks import BlockField
    with pytest.raises(ValueError, match="go together"):
        BlockField(contact_stiffness_n_m=1e4)
    with pytest.raises(ValueError, match="contact_stiffness_n_m must be > 0"):
        BlockField(**{**spx45_contact(), "contact_stiffness_n_m": -1.0})
    with pytest.raises(ValueError, match="block material must be one of"):
        BlockField.random(0, material="wood")
    with pytest.raises(ValueError, match="not both"):
        BlockField.table_e1(material="rigid", **spx45_contact())
    assert BlockField.table_e1(**spx45_contact()).contact_stiffness_n_m is not None


@pytest.mark.parametrize("terrain, kw", [("slope_up", {}), ("ladder_2", {"terrain_seed": 20000}),
                                         ("smooth_random", {"terrain_seed": 3})])
def test_the_env_takes_the_new_terrains_by_name(terrain, kw):
    import gymnasium as gym

    import hexapod_gym.envs  # noqa: F401  (registers the env)

    env = gym.make("PhantomXPosture-v0", task="walk_flat", terrain=terrain, episode_seconds=0.3,
                   **kw)
    try:
        env.reset(seed=0)
        done, n = False, 0
        while not done:
            _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape,
                                                                  np.float32))
            done, n = terminated or truncated, n + 1
        assert not terminated and n == 30
        assert env.unwrapped.terrain_name == terrain
    finally:
        env.close()
