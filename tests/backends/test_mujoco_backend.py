"""The MuJoCo backend: the generated model, standing, sensor conventions, terrains, determinism.

Skipped with a reason where the optional ``mujoco`` package is not installed.
"""

import dataclasses
import os

import numpy as np
import pytest

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; read when mujoco imports

mujoco = pytest.importorskip("mujoco", reason="the optional MuJoCo engine (pip install "
                             "'hexapod_gym[mujoco]') is not installed")

from hexapod_gym.backends.base import GroundTruth, ServoBackend
from hexapod_gym.backends.config import GRAVITY_M_S2, SimConfig
from hexapod_gym.backends.mujoco_backend import (
    MujocoBackend,
    MujocoOptions,
    build_model_xml,
)
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.robot import geometry
from hexapod_gym.robot.mjcf import armature_disc, parse_urdf
from hexapod_gym.robot.urdf import ARMATURE_KG_M2, FOOT_RADIUS_M, TOTAL_MASS_KG, urdf_path
from hexapod_gym.terrain.base import FlatTerrain
from hexapod_gym.terrain.registry import BLOCK_FIELDS, TERRAINS, make_terrain
from hexapod_gym.tools.scripted import shuffle_goal_ticks


@pytest.fixture(scope="module")
def standing():
    """A robot standing for 1 s on its initial goal (noise on, seed 0)."""
    b = MujocoBackend(SimConfig(), seed=0)
    for _ in range(100):
        b.write_goal_ticks(b.initial_goal_ticks)
        b.step()
    yield b
    b.close()


def _model(options=None):
    options = options or MujocoOptions()
    return mujoco.MjModel.from_xml_string(build_model_xml(SimConfig(), FlatTerrain(), options))


def _full_inertia(m, body):
    """A body's inertia tensor about its COM in the body frame."""
    q = m.body_iquat[body]
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, q)
    rot = rot.reshape(3, 3)
    return rot @ np.diag(m.body_inertia[body]) @ rot.T


def test_generated_model_has_the_urdf_masses_inertias_and_limits():
    links, joints = parse_urdf(urdf_path().read_text())
    m = _model()
    for name, li in links.items():
        b = m.body(name).id
        assert m.body_mass[b] == pytest.approx(li.mass_kg, rel=1e-9)
        np.testing.assert_allclose(m.body_ipos[b], li.com_m, atol=1e-12)
        np.testing.assert_allclose(_full_inertia(m, b), li.inertia_kg_m2, atol=1e-12)
    assert sum(m.body_mass) == pytest.approx(TOTAL_MASS_KG, rel=1e-9)
    revolute = [j for j in joints if j.kind == "revolute"]
    assert m.njnt == len(revolute) + 1  # + the free joint
    for j in revolute:
        mj = m.joint(j.name)
        np.testing.assert_allclose(mj.range, [j.lower, j.upper], atol=1e-12)
        np.testing.assert_allclose(mj.axis, j.axis, atol=1e-12)
        assert m.dof_armature[m.jnt_dofadr[mj.id]] == 0.0  # folded into the link, as PyBullet


def test_joint_armature_moves_the_rotor_out_of_the_link():
    links, joints = parse_urdf(urdf_path().read_text())
    m = _model(MujocoOptions(armature="joint"))
    for j in (j for j in joints if j.kind == "revolute"):
        mj = m.joint(j.name)
        assert m.dof_armature[m.jnt_dofadr[mj.id]] == ARMATURE_KG_M2
        np.testing.assert_allclose(_full_inertia(m, m.body(j.child).id),
                                   links[j.child].inertia_kg_m2 - armature_disc(j.axis),
                                   atol=1e-12)


def test_kinematics_match_pybullet_at_the_same_joint_angles():
    """Same URDF: at the same joint angles the foot sensor frames (position and axis) in {B}
    coincide in both engines."""
    import pybullet as p

    cfg = SimConfig().noiseless()
    mj, pb = MujocoBackend(cfg, seed=0), SimBackend(cfg, seed=0)
    try:
        q = np.linspace(-0.4, 0.4, geometry.N_SERVOS)
        for j, qj in zip(pb._joint_ids, q):
            p.resetJointState(pb.robot_id, j, float(qj), 0.0, physicsClientId=pb.client_id)
        mj.data.qpos[mj._qadr] = q
        mujoco.mj_kinematics(mj.model, mj.data)
        states = p.getLinkStates(pb.robot_id, pb._foot_ids, computeForwardKinematics=1,
                                 physicsClientId=pb.client_id)
        base_pos, (w, x, y, z) = pb.true_base_pose()  # {B}, not PyBullet's COM base frame
        inv = p.invertTransform(base_pos.tolist(), [x, y, z, w])
        for leg, st in enumerate(states):
            pos_b, quat_b = p.multiplyTransforms(*inv, st[4], st[5])
            axis_b = np.array(p.getMatrixFromQuaternion(quat_b)).reshape(3, 3)[:, 2]
            rot_base = mj.data.xmat[mj._base].reshape(3, 3)
            site = mj._foot_sites[leg]
            pos_mj = rot_base.T @ (mj.data.site_xpos[site] - mj.data.xpos[mj._base])
            axis_mj = rot_base.T @ mj.data.site_xmat[site].reshape(3, 3)[:, 2]
            np.testing.assert_allclose(pos_mj, pos_b, atol=1e-6)  # PyBullet: float32
            np.testing.assert_allclose(axis_mj, axis_b, atol=1e-6)
    finally:
        mj.close()
        pb.close()


def test_is_a_servo_backend_with_ground_truth(standing):
    assert isinstance(standing, ServoBackend) and isinstance(standing, GroundTruth)
    assert standing.time_s == pytest.approx(1.0)
    pos, roll, pitch, _ = standing.true_body_state()
    pos_ref, _ = standing.true_base_pose()
    np.testing.assert_allclose(pos, pos_ref)
    assert abs(roll) < np.deg2rad(0.5) and abs(pitch) < np.deg2rad(0.5)


def test_standing_feet_carry_the_weight_with_z_up_positive(standing):
    weight = TOTAL_MASS_KG * GRAVITY_M_S2
    world = standing.true_foot_forces_world_n()
    assert world[:, 2].sum() == pytest.approx(weight, rel=0.02)
    assert np.all(world[:, 2] > 1.0)
    daq = standing.read_foot_forces_n()
    assert np.all(daq[:, 2] > 1.0)  # pressed on the ground -> positive sensor z (as PyBullet)
    assert daq[:, 2].sum() == pytest.approx(weight, rel=0.03)
    feet, legs, body = standing.leg_contact_loads_n()
    assert feet == pytest.approx(world[:, 2].sum(), rel=1e-6) and legs == 0 and body == 0
    assert standing.body_contacts() == 0


def _per_contact_foot_forces(b):
    """Foot forces summed from the solver's contacts one by one (mj_contactForce)."""
    d, m = b.data, b.model
    acc = np.zeros((6, 3))
    buf = np.empty(6)
    for i in range(d.ncon):
        g1, g2 = d.contact.geom[i]
        if d.contact.efc_address[i] < 0:
            continue
        mujoco.mj_contactForce(m, d, i, buf)
        on_g2 = d.contact.frame[i].reshape(3, 3).T @ buf[:3]  # normal from geom 1 to geom 2
        if b._geom_class[g2] == 0:
            acc[b._geom_leg[g2]] += on_g2
        if b._geom_class[g1] == 0:
            acc[b._geom_leg[g1]] -= on_g2
    return acc


def test_contact_forces_agree_with_mj_contact_force(standing):
    """The contact path (efc_force) = mj_contactForce contact by contact, and the foot contact
    sensors (the per-step path) = their sums per foot."""
    d, m = standing.data, standing.model
    geoms, world, _ = standing._contacts()
    assert len(geoms) >= 6
    buf = np.empty(6)
    for i in range(d.ncon):
        mujoco.mj_contactForce(m, d, i, buf)
        ref = d.contact.frame[i].reshape(3, 3).T @ buf[:3]
        np.testing.assert_allclose(world[i], ref, atol=1e-9)
    np.testing.assert_allclose(standing.true_foot_forces_world_n(),
                               _per_contact_foot_forces(standing), atol=1e-9)


def test_foot_sensors_sum_every_contact_on_rocks_and_blocks():
    """Feet on edges (several contacts per foot, boxes): sensors = per-contact sums."""
    for name, xy in (("rocks", (0.0, 0.0)), ("table_e1", (-0.45, 0.0))):
        terrain = make_terrain(name, seed=2, body_height_gait_m=geometry.STANDING_BODY_HEIGHT_M,
                               robot_xy_m=xy)
        b = MujocoBackend(dataclasses.replace(SimConfig().noiseless(), initial_xy_m=xy),
                          terrain=terrain, seed=0)
        for _ in range(20):
            b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
            b.step()
            np.testing.assert_allclose(b.true_foot_forces_world_n(),
                                       _per_contact_foot_forces(b), atol=1e-9)
        b.close()


def test_present_ticks_imu_and_velocity_are_consistent(standing):
    ticks = standing.read_present_ticks()
    assert ticks.dtype == np.int64 and np.all(np.abs(ticks - standing.initial_goal_ticks) <= 8)  # servo sag
    imu = standing.read_imu()
    np.testing.assert_allclose(imu.quaternion_wxyz, standing.true_base_pose()[1], atol=0.01)
    lin, ang = standing.true_base_velocity()
    assert np.linalg.norm(lin) < 5e-3 and np.linalg.norm(ang) < 0.05


def _shuffle(b, n=150):
    out = []
    for _ in range(n):
        b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
        b.step()
        out.append(np.concatenate([b.true_base_pose()[0], b.read_foot_forces_n().ravel(),
                                   b.read_imu().quaternion_wxyz]))
    return np.array(out)


def test_same_seed_same_trajectory_and_reset_reproduces():
    cfg = SimConfig()
    a, b = MujocoBackend(cfg, seed=3), MujocoBackend(cfg, seed=3)
    ta = _shuffle(a)
    np.testing.assert_array_equal(ta, _shuffle(b))
    a.reset(seed=3)  # the reused model gives the same trajectory again
    np.testing.assert_array_equal(ta, _shuffle(a))
    c = MujocoBackend(cfg, seed=4)
    assert not np.array_equal(ta, _shuffle(c))  # sensor noise follows the seed
    for x in (a, b, c):
        x.close()


def test_latency_and_explicit_friction_and_load_friction_run():
    base = SimConfig().noiseless()
    act = dataclasses.replace(base.actuator, load_friction_ratio=0.1)
    for cfg in (dataclasses.replace(base, command_latency_steps=2),
                dataclasses.replace(base, gear_friction="explicit"),
                dataclasses.replace(base, actuator=act)):
        b = MujocoBackend(cfg, seed=0)
        traj = _shuffle(b, 50)
        assert np.all(np.isfinite(traj)) and 0.09 < traj[-1, 2] < 0.14
        b.close()


def test_mass_scale_and_payload_change_the_weight():
    cfg = dataclasses.replace(SimConfig().noiseless(), link_mass_scale=1.1, payload_kg=0.2)
    b = MujocoBackend(cfg, seed=0)
    for _ in range(50):
        b.write_goal_ticks(b.initial_goal_ticks)
        b.step()
    weight = (1.1 * TOTAL_MASS_KG + 0.2) * GRAVITY_M_S2
    assert b.true_foot_forces_world_n()[:, 2].sum() == pytest.approx(weight, rel=0.03)
    with pytest.raises(ValueError, match="gui"):
        MujocoBackend(dataclasses.replace(SimConfig(), gui=True))
    with pytest.raises(ValueError, match="armature"):
        MujocoOptions(armature="both")


@pytest.mark.parametrize("name", TERRAINS)
def test_every_terrain_builds_and_the_robot_stands_on_it(name):
    # the env's start on block fields
    xy = (-0.7, 0.0) if name in BLOCK_FIELDS or name == "table_e1_foam" else (0.0, 0.0)
    terrain = make_terrain(name, seed=1, body_height_gait_m=geometry.STANDING_BODY_HEIGHT_M,
                           robot_xy_m=xy)
    cfg = dataclasses.replace(SimConfig().noiseless(), initial_xy_m=xy)
    b = MujocoBackend(cfg, terrain=terrain, seed=0)
    for _ in range(30):
        b.write_goal_ticks(b.initial_goal_ticks)
        b.step()
    pos, roll, pitch, _ = b.true_body_state()
    assert np.isfinite(pos).all() and abs(roll) < 0.3 and abs(pitch) < 0.3
    assert b.true_foot_forces_world_n()[:, 2].sum() > 0.5 * TOTAL_MASS_KG * GRAVITY_M_S2
    if name == "balance_board":
        assert terrain.tilt_rad() == pytest.approx((0.0, 0.0), abs=1e-9)
    b.close()


def test_the_balance_board_follows_its_profile():
    from hexapod_gym.terrain.balance_board import BalanceBoard

    terrain = BalanceBoard(profile=lambda t: (0.1 * min(t, 1.0), -0.05 * min(t, 1.0)))
    b = MujocoBackend(SimConfig(settle_s=0.1).noiseless(), terrain=terrain, seed=0)
    for _ in range(150):
        b.write_goal_ticks(b.initial_goal_ticks)
        b.step()
    roll, pitch = terrain.tilt_rad()
    assert roll == pytest.approx(0.1, abs=2e-3) and pitch == pytest.approx(-0.05, abs=2e-3)
    b.close()


def test_reconfigured_backend_equals_a_fresh_one():
    """The compiled model is reused across resets: a reconfigure (friction, gear friction)
    then reset runs exactly as a fresh backend with that configuration."""
    base = SimConfig()
    other = dataclasses.replace(base, foot_friction=0.7, gear_friction="explicit")
    b = MujocoBackend(base, seed=1)
    _shuffle(b, 20)
    b.reconfigure(other)
    b.reset(seed=2)
    fresh = MujocoBackend(other, seed=2)
    np.testing.assert_array_equal(_shuffle(b, 60), _shuffle(fresh, 60))
    b.close()
    fresh.close()


def test_compliant_solref_maps_a_spring_in_newtons_onto_the_mass_normalised_contact():
    from hexapod_gym.backends.mujoco_terrain import compliant_solref

    k, b = compliant_solref(16200.0, 20.0, 0.1, impedance=0.5)
    assert (k, b) == pytest.approx((-16200.0 * 0.5 / 0.1, -20.0 * 0.5 / 0.1))
    for bad in ((0.0, 1.0, 0.1), (1.0, -1.0, 0.1), (1.0, 1.0, 0.0)):
        with pytest.raises(ValueError, match="compliant_solref"):
            compliant_solref(*bad)
    with pytest.raises(ValueError, match="impedance|0 < d < 1"):
        compliant_solref(1.0, 1.0, 0.1, impedance=1.0)
    with pytest.raises(ValueError, match="foot_friction"):
        from hexapod_gym.backends.mujoco_terrain import terrain_mjcf

        terrain_mjcf(make_terrain("table_e1_foam"))


def _foam_field(foam: bool):
    from hexapod_gym.terrain.blocks import BlockField
    from hexapod_gym.terrain.compliance import spx45_contact

    # 8 x 8 blocks of 3 cm, shifted so that no foot stands on a seam
    return BlockField(np.full((8, 8), 3.0), center_xy_m=(0.0375, 0.0375),
                      **(spx45_contact() if foam else {}))


def test_feet_on_foam_sink_as_the_foam_spring_says_and_as_in_pybullet():
    """Standing on SPX 45 foam blocks: every foot contact is with a foam box's foot geom, its
    normal force is K x its penetration (to 1 %: the feet's 1/invweight0 differ by 0.8 % and
    the mapping uses their mean), they do not creep sideways on the soft contact (friction
    rows as stiff as on rigid blocks), and the body stands 0.23 mm lower than on rigid blocks,
    as in PyBullet (to 0.02 mm; 2026-12-22: 0.2303 vs 0.2266 mm)."""
    from hexapod_gym.backends.mujoco_terrain import COMPLIANT_IMPRATIO
    from hexapod_gym.terrain.compliance import SPX45_CONTACT_STIFFNESS_N_M as stiffness

    terrain = _foam_field(True)
    top = terrain.height_at(0.0375, 0.0375)
    b = MujocoBackend(SimConfig().noiseless(), terrain=terrain, seed=0)
    pb = SimBackend(SimConfig().noiseless(), terrain=terrain, seed=0)
    try:
        m, d = b.model, b.data
        assert m.opt.impratio == COMPLIANT_IMPRATIO
        for _ in range(50):
            for be in (b, pb):
                be.write_goal_ticks(be.initial_goal_ticks)
                be.step()
        feet0 = np.array(d.site_xpos[b._foot_sites])
        for _ in range(100):
            for be in (b, pb):
                be.write_goal_ticks(be.initial_goal_ticks)
                be.step()
        names = [(m.geom(c.geom[0]).name, m.geom(c.geom[1]).name) for c in d.contact]
        assert len(names) == 6 and all(n1.endswith("_foot") and n0.endswith("_foot_g0")
                                       for n0, n1 in names)
        penetration = -np.array([c.dist for c in d.contact])
        normal = np.array([d.efc_force[c.efc_address] for c in d.contact])
        np.testing.assert_allclose(normal, stiffness * penetration, rtol=0.01)
        assert np.all((penetration > 1.5e-4) & (penetration < 3e-4))  # 0.2 mm under 3.5 N
        sink = top + FOOT_RADIUS_M - np.array(d.site_xpos[b._foot_sites])[:, 2]
        np.testing.assert_allclose(sink, penetration, atol=1e-6)  # the foot centres went down
        creep = np.linalg.norm((np.array(d.site_xpos[b._foot_sites]) - feet0)[:, :2], axis=1)
        assert creep.max() < 1e-4  # < 0.1 mm in 1 s
        # the body goes down by what the foam gives, in both engines (rigid blocks: the same
        # field without the foam contact)
        drops = []
        for engine_backend in (MujocoBackend, SimBackend):
            rigid = engine_backend(SimConfig().noiseless(), terrain=_foam_field(False), seed=0)
            for _ in range(150):
                rigid.write_goal_ticks(rigid.initial_goal_ticks)
                rigid.step()
            foam = b if engine_backend is MujocoBackend else pb
            drops.append(rigid.true_body_state()[0][2] - foam.true_body_state()[0][2])
            rigid.close()
        assert drops[0] == pytest.approx(drops[1], abs=2e-5) and min(drops) > 1.5e-4
    finally:
        b.close()
        pb.close()


def test_foam_leaves_rigid_terrains_and_their_model_unchanged():
    """A terrain without foam gets no collision bits, no compliant geoms and MuJoCo's
    impratio 1: its model is the one before foam existed. On foam the foot geoms' friction
    follows a reconfigured foot friction (a foot-on-foam contact takes the foam geom's)."""
    from hexapod_gym.backends.mujoco_backend import MujocoOptions, build_model_xml

    rigid = build_model_xml(SimConfig(), _foam_field(False), MujocoOptions())
    assert "contype" not in rigid and "impratio" not in rigid and "priority" not in rigid
    b = MujocoBackend(SimConfig(settle_s=0.02), terrain=_foam_field(True), seed=0)
    try:
        foot_geoms = b._compliant_foot_geoms
        assert len(foot_geoms) == 64
        mu = b.model.geom_friction[b._foot_geoms, 0]
        np.testing.assert_array_equal(b.model.geom_friction[foot_geoms, 0], mu[0])
        b.reconfigure(dataclasses.replace(SimConfig(settle_s=0.02), foot_friction=0.7))
        b.reset(seed=0)
        expected = 0.7 * b.terrain.friction
        np.testing.assert_array_equal(b.model.geom_friction[b._foot_geoms, 0], expected)
        np.testing.assert_array_equal(b.model.geom_friction[b._compliant_foot_geoms, 0],
                                      expected)
    finally:
        b.close()


def test_heightfield_surface_is_the_descriptions():
    """Rays down onto the MuJoCo height field hit the description's height_at (to 0.5 mm:
    the two engines may split a cell into its two triangles along different diagonals)."""
    terrain = make_terrain("smooth_random", seed=1)
    m = mujoco.MjModel.from_xml_string(build_model_xml(SimConfig(), terrain, MujocoOptions()))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    geomid = np.array([-1], dtype=np.int32)
    rng = np.random.default_rng(0)
    for x, y in rng.uniform(-0.4, 0.4, (12, 2)):
        dist = mujoco.mj_ray(m, d, np.array([x, y, 1.0]), np.array([0.0, 0.0, -1.0]), None, 1,
                             m.body("base_link").id, geomid)
        assert m.geom(geomid[0]).name.startswith("terrain_")
        assert 1.0 - dist == pytest.approx(terrain.height_at(x, y), abs=5e-4)


def test_body_contacts_count_the_body_on_the_terrain_as_the_solver_has_them():
    """The femurs swung up on both sides: the belly comes down on the ground (4 contact points
    by 0.2 s). body_contacts() equals a count
    made here from the solver's contact list (active contacts between the free-jointed body's
    geoms and a geom of another kinematic tree), every physics step of the way."""
    from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv

    b = MujocoBackend(SimConfig(settle_s=0.1), seed=0)
    try:
        m, d = b.model, b.data
        base = int(m.jnt_bodyid[np.flatnonzero(m.jnt_type == mujoco.mjtJoint.mjJNT_FREE)[0]])
        root = m.body_rootid

        def reference() -> int:
            count = 0
            for k in range(d.ncon):
                c = d.contact[k]
                if c.efc_address < 0:
                    continue
                b1, b2 = (int(m.geom_bodyid[g]) for g in c.geom)
                count += ((b1 == base and root[b2] != root[base])
                          or (b2 == base and root[b1] != root[base]))
            return count

        action = np.zeros(18, np.float32)
        action[1::3] = 0.6 * np.repeat([1.0, -1.0], 3)  # femurs up (RR RM RF, LR LM LF)
        goal = PhantomXPostureEnv.action_to_ticks(action)
        seen = []
        for _ in range(40):
            b.write_goal_ticks(goal)
            b.step()
            seen.append((b.body_contacts(), reference()))
        counts = [c for c, _ in seen]
        assert counts == [r for _, r in seen]
        assert counts[0] == 0 and counts[-1] >= 3  # it comes down on its belly
    finally:
        b.close()
