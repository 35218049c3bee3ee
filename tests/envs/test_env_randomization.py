"""Domain randomisation of PhantomXPosture-v0 and the SimBackend hooks it uses (reconfigure,
link mass / payload overrides, motor energy)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pybullet as p
import pytest

import hexapod_gym
from hexapod_gym.backends.config import GRAVITY_M_S2, SimConfig
from hexapod_gym.envs import TRAIN_TERRAIN_SEEDS, VALIDATION_TERRAIN_SEEDS, DomainRandomization
from hexapod_gym.robot.urdf import TOTAL_MASS_KG
from hexapod_gym.terrain.blocks import BlockField
from hexapod_gym.tools.scripted import shuffle_goal_ticks

ENV_ID = hexapod_gym.ENV_ID
FAST = {"sim_config": SimConfig(settle_s=0.1), "episode_seconds": 0.05}


def total_mass(backend):
    return sum(backend.link_masses_kg().values())


def standing_load(backend, seconds=0.5):
    for _ in range(round(seconds / backend.control_period_s)):
        backend.write_goal_ticks(backend.initial_goal_ticks)
        backend.step()
    return backend.read_foot_forces_n()[:, 2].sum()


def test_randomisation_is_off_by_default(backend):
    env = gym.make(ENV_ID, backend=backend, **FAST)
    u = env.unwrapped
    assert u.domain_randomization is None
    _, info1 = env.reset(seed=0)
    cfg1 = u.sim_config
    _, info2 = env.reset(seed=1)
    assert info1["domain_randomization"] == info2["domain_randomization"] == {}
    assert u.sim_config == cfg1 == u.base_sim_config
    assert total_mass(u.backend) == pytest.approx(TOTAL_MASS_KG, abs=1e-6)
    env.close()


def test_randomisation_changes_the_physics_between_episodes(backend):
    env = gym.make(ENV_ID, backend=backend, task="stand", domain_randomization=True,
                   sim_config=SimConfig(settle_s=0.3), episode_seconds=1.0)
    u = env.unwrapped
    dr = DomainRandomization()
    masses, loads, draws = [], [], []
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        d = info["domain_randomization"]
        draws.append(d)
        # every term that is on by default is drawn (the identified actuator terms are off)
        assert set(d) == {f.name for f in dataclasses.fields(dr)
                          if getattr(dr, f.name) is not None} - {"terrain_seed"}
        for name, value in d.items():
            lo, hi = getattr(dr, name)
            vals = value if isinstance(value, tuple) else (value,)
            assert all(lo <= v <= hi for v in vals), name
        cfg = u.backend.config
        assert cfg is u.sim_config
        assert cfg.payload_kg == d["payload_kg"]
        assert cfg.actuator.torque_limit == d["torque_limit"]
        assert cfg.actuator.compliance_slope_ticks == d["compliance_slope_ticks"]
        assert cfg.foot_friction == pytest.approx(d["friction_scale"] * 1.0)
        assert cfg.command_latency_steps == d["command_latency_steps"]
        assert cfg.imu.orientation_bias_std_rad == d["imu_orientation_bias_std_rad"]
        assert u.backend.link_masses_kg()["RR_foot"] == pytest.approx(
            0.01 * d["link_mass_scale"][4])  # RR foot: the 5th factor (body, then the links)
        m = total_mass(u.backend)
        masses.append(m)
        loads.append(standing_load(u.backend))
        assert loads[-1] == pytest.approx(m * GRAVITY_M_S2, rel=0.05)  # the feet carry it
    assert draws[0] != draws[1]
    assert abs(masses[0] - masses[1]) > 0.01
    assert abs(loads[0] - loads[1]) > 0.05
    env.close()


def test_randomised_resets_are_reproducible_from_the_seed(backend):
    env = gym.make(ENV_ID, backend=backend, domain_randomization=True, **FAST)
    o1, i1 = env.reset(seed=42)
    s1 = env.step(np.zeros(6))[0]
    o2, i2 = env.reset(seed=42)
    s2 = env.step(np.zeros(6))[0]
    assert i1["domain_randomization"] == i2["domain_randomization"]
    assert i1["backend_seed"] == i2["backend_seed"]
    assert np.array_equal(o1, o2) and np.array_equal(s1, s2)
    env.close()


def test_partial_ranges_and_bad_ranges(backend):
    dr = DomainRandomization.coerce({"payload_kg": (0.5, 0.5), "link_mass_scale": None})
    assert dr.payload_kg == (0.5, 0.5) and dr.link_mass_scale is None
    env = gym.make(ENV_ID, backend=backend, task="stand", domain_randomization={
        f.name: None for f in dataclasses.fields(DomainRandomization) if f.name != "terrain_seed"
    } | {"payload_kg": (0.5, 0.5)}, **FAST)
    _, info = env.reset(seed=0)
    assert info["domain_randomization"] == {"payload_kg": 0.5}
    assert total_mass(env.unwrapped.backend) == pytest.approx(TOTAL_MASS_KG + 0.5, abs=1e-6)
    env.close()
    with pytest.raises(ValueError, match="unknown"):
        DomainRandomization.coerce({"gravity": (9, 10)})
    with pytest.raises(ValueError, match="low <= high"):
        DomainRandomization(payload_kg=(0.3, 0.1))
    with pytest.raises(ValueError, match="latency|whole"):
        DomainRandomization(command_latency_steps=(0, 1.5))
    with pytest.raises(TypeError):
        DomainRandomization.coerce("yes")


def test_random_terrain_seed_per_episode_and_separate_evaluation_seeds(backend):
    train = gym.make(ENV_ID, backend=backend, terrain="random_blocks", domain_randomization=True, **FAST)
    seeds = {train.reset(seed=s)[1]["terrain_seed"] for s in range(4)}
    assert len(seeds) > 1 and all(s in TRAIN_TERRAIN_SEEDS for s in seeds)
    heights = train.unwrapped.terrain.heights_cm.copy()
    _, info = train.reset(seed=0, options={"terrain_seed": 10_005})
    assert info["terrain_seed"] == 10_005
    assert not np.array_equal(train.unwrapped.terrain.heights_cm, heights)
    train.close()
    evaluation = gym.make(ENV_ID, backend=backend, terrain="random_blocks", terrain_seeds=VALIDATION_TERRAIN_SEEDS,
                          **FAST)
    seeds = {evaluation.reset(seed=s)[1]["terrain_seed"] for s in range(4)}
    assert all(s in VALIDATION_TERRAIN_SEEDS for s in seeds)
    evaluation.close()
    fixed = gym.make(ENV_ID, backend=backend, terrain="random_blocks", terrain_seed=7, **FAST)
    assert {fixed.reset(seed=s)[1]["terrain_seed"] for s in range(3)} == {7}
    fixed.close()
    table = gym.make(ENV_ID, backend=backend, domain_randomization=True, **FAST)  # Table E.1 stays Table E.1
    _, info = table.reset(seed=0)
    assert info["terrain_seed"] is None
    assert np.array_equal(table.unwrapped.terrain.heights_cm, BlockField.table_e1().heights_cm)
    with pytest.raises(ValueError, match="random terrains"):
        table.reset(options={"terrain_seed": 3})
    table.close()


def test_unit_mass_scales_leave_the_trajectory_unchanged(make_backend):
    def run(cfg):
        b = make_backend(cfg, seed=2)
        log = []
        for _ in range(30):
            b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
            b.step()
            log.append(np.concatenate([b.read_present_ticks(), b.read_foot_forces_n().ravel()]))
        b.close()
        return np.array(log)

    assert np.array_equal(run(SimConfig()), run(SimConfig(link_mass_scale=(1.0,) * 25)))


def test_mass_overrides_payload_and_validation(make_backend):
    b = make_backend(SimConfig(payload_kg=0.4, link_mass_scale=1.1), seed=0)
    assert total_mass(b) == pytest.approx(1.1 * TOTAL_MASS_KG + 0.4, abs=1e-6)
    assert standing_load(b) == pytest.approx(total_mass(b) * GRAVITY_M_S2, rel=0.05)
    with pytest.raises(ValueError, match="1 or 25"):
        b.reconfigure(SimConfig(link_mass_scale=(1.0, 1.0)))
        b.reset(0)
    b.close()
    with pytest.raises(ValueError, match="link_mass_scale"):
        SimConfig(link_mass_scale=-1.0)
    with pytest.raises(ValueError, match="payload"):
        SimConfig(payload_kg=-0.1)


def test_reconfigure_takes_effect_at_reset(backend, make_backend):
    """A new config and terrain take effect at the next reset; PyBullet keeps its connection
    (client and world are reused), MuJoCo recompiles its model for the new terrain."""
    b = make_backend(SimConfig(), seed=0)
    client = getattr(b, "client_id", None)
    b.reconfigure(SimConfig(command_latency_steps=2, foot_friction=0.5),
                  terrain=BlockField.table_e1())
    b.reset(0)
    assert b.config.command_latency_steps == 2
    assert isinstance(b.terrain, BlockField)
    if backend == "sim":
        assert b.client_id == client
        c, rid = b.client_id, b.robot_id
        assert p.getDynamicsInfo(rid, b._foot_ids[0], physicsClientId=c)[1] == pytest.approx(0.5)
    else:
        mu = b.model.geom_friction[b._foot_geoms, 0]
        np.testing.assert_allclose(mu, 0.5 * b.terrain.friction)
    assert b.body_contacts() == 0  # stands on the new terrain
    with pytest.raises(ValueError, match="(?i)gui"):
        b.reconfigure(SimConfig(gui=True))
    b.close()
    with pytest.raises(RuntimeError):
        b.reconfigure(SimConfig())


def test_motor_energy_accumulates_from_zero(make_backend):
    b = make_backend(SimConfig(), seed=0)
    assert b.mechanical_energy_j() == 0.0
    for _ in range(50):
        b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
        b.step()
    e = b.mechanical_energy_j()
    assert 0.0 < e < 50 * 0.01 * 18 * 1.4 * 6.0  # below 18 servos at stall torque and full speed
    b.reset(0)
    assert b.mechanical_energy_j() == 0.0
    lin, ang = b.true_base_velocity()
    assert lin.shape == ang.shape == (3,)
    b.close()


def test_an_identified_plant_family_becomes_the_randomisation_ranges(tmp_path):
    """DomainRandomization.from_identification: each searched knob's range is its spread over
    the consistent plants; the extra actuator terms are off by default, so the default
    family's draws are unchanged, and drawn after it when set."""
    import json

    report = {"consistent": [{"number": 3}], "spread": {
        "command_latency_steps": [1, 2, 3], "actuator__compliance_slope_ticks": [40.0, 50.0, 60.0],
        "actuator__punch": [10.0, 20.0, 30.0], "actuator__load_friction_ratio": [0.0, 0.1, 0.2]}}
    path = tmp_path / "plant_identification.json"
    path.write_text(json.dumps(report))
    dr = DomainRandomization.from_identification(str(path))
    assert dr.command_latency_steps == (1.0, 3.0) and dr.compliance_slope_ticks == (40.0, 60.0)
    assert dr.punch == (10.0, 30.0) and dr.load_friction_ratio == (0.0, 0.2)
    assert dr.payload_kg == DomainRandomization().payload_kg  # the rest: the defaults
    with pytest.raises(ValueError, match="no plant consistent"):
        DomainRandomization.from_identification({**report, "consistent": []})
    assert DomainRandomization.from_identification({**report, "consistent": []},
                                                   nearest=True).punch == (10.0, 30.0)
    with pytest.raises(ValueError, match="no domain randomisation term"):
        DomainRandomization.from_identification({**report, "spread": {"actuator__x": [0, 0, 1]}})
    with pytest.raises(ValueError, match="load_friction_ratio"):
        DomainRandomization(load_friction_ratio=(0.0, 1.0))
    cfg = SimConfig()
    _, base_draw = DomainRandomization().sample(np.random.default_rng(4), cfg)
    fam_cfg, fam_draw = dr.sample(np.random.default_rng(4), cfg)
    assert set(base_draw) < set(fam_draw)
    assert fam_draw["link_mass_scale"] == base_draw["link_mass_scale"]
    assert 10.0 <= fam_cfg.actuator.punch <= 30.0 and fam_cfg.actuator.punch == fam_draw["punch"]
    assert 0.0 <= fam_cfg.actuator.load_friction_ratio <= 0.2


def test_the_ahrs_term_is_drawn_last_and_comes_from_an_identification():
    """imu_accel_tilt_time_constant_s: off by default; when set it is drawn after every other
    term (their draws are unchanged) into imu.accel_tilt_time_constant_s, and an identified
    spread of the plant knob imu__accel_tilt_time_constant_s sets it."""
    cfg = SimConfig()
    base_cfg, base = DomainRandomization().sample(np.random.default_rng(5), cfg)
    assert base_cfg.imu.accel_tilt_time_constant_s == 0.0
    dr = DomainRandomization(imu_accel_tilt_time_constant_s=(0.5, 1.5))
    got_cfg, got = dr.sample(np.random.default_rng(5), cfg)
    assert {k: v for k, v in got.items() if k in base} == base
    assert 0.5 <= got_cfg.imu.accel_tilt_time_constant_s == got[
        "imu_accel_tilt_time_constant_s"] <= 1.5
    fam = DomainRandomization.from_identification(
        {"consistent": [{"number": 1}],
         "spread": {"imu__accel_tilt_time_constant_s": [0.8, 1.0, 1.2]}})
    assert fam.imu_accel_tilt_time_constant_s == (0.8, 1.2)


def test_the_servo_zero_error_term_is_drawn_last_with_a_new_robot_per_episode():
    """servo_zero_error_std_ticks: off by default; when set it is drawn after every other term
    (their draws unchanged, the AHRS's included), with a new robot (seed) per draw; an
    identified spread of the plant knob of the same name sets it; a range beyond the accepted
    spread is refused."""
    cfg = SimConfig()
    base_cfg, base = DomainRandomization(imu_accel_tilt_time_constant_s=(0.5, 1.5)).sample(
        np.random.default_rng(6), cfg)
    assert base_cfg.servo_zero_error_std_ticks == 0.0
    dr = DomainRandomization(imu_accel_tilt_time_constant_s=(0.5, 1.5),
                             servo_zero_error_std_ticks=(1.0, 3.0))
    rng = np.random.default_rng(6)
    first_cfg, first = dr.sample(rng, cfg)
    second_cfg, second = dr.sample(rng, cfg)
    assert {k: v for k, v in first.items() if k in base} == base
    assert 1.0 <= first_cfg.servo_zero_error_std_ticks == first[
        "servo_zero_error_std_ticks"] <= 3.0
    assert first_cfg.servo_zero_error_seed == first["servo_zero_error_seed"]
    assert first["servo_zero_error_seed"] != second["servo_zero_error_seed"]
    assert not np.array_equal(first_cfg.servo_zero_errors_ticks(),
                              second_cfg.servo_zero_errors_ticks())
    fam = DomainRandomization.from_identification(
        {"consistent": [{"number": 1}], "spread": {"servo_zero_error_std_ticks": [0.5, 1, 2]}})
    assert fam.servo_zero_error_std_ticks == (0.5, 2.0)
    with pytest.raises(ValueError, match="servo_zero_error_std_ticks must lie in"):
        DomainRandomization(servo_zero_error_std_ticks=(0.0, 20.0))
