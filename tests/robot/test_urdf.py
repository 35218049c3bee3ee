"""The URDF: generated from the package geometry, loadable, physically sensible."""

from pathlib import Path

import numpy as np
import pybullet as p
import pytest

from hexapod_gym.robot import geometry, urdf
from hexapod_gym.robot import kinematics as k
from hexapod_gym.robot.servo_map import joint_limits_rad


def test_committed_urdf_matches_generator():
    assert urdf.urdf_path().read_text() == urdf.build_urdf(), (
        "assets/urdf/phantomx_mk2.urdf is stale: run python -m hexapod_gym.robot.urdf --write"
    )


def test_urdf_is_inside_the_installed_package():
    path = urdf.urdf_path()
    assert path.parent.name == "urdf" and path.is_file()


def test_mass_budget_and_inertias():
    table = urdf.mass_table()
    total = table["base_link"].mass_kg + 6 * sum(
        table[n].mass_kg for n in ("coxa", "femur", "tibia", "foot")
    )
    assert total == pytest.approx(2.13, abs=0.05)
    for name, li in table.items():
        eig = np.linalg.eigvalsh(li.inertia_kg_m2)
        assert np.all(eig > 0), name
        a, b, c = eig
        assert a + b >= c - 1e-15, f"{name} violates the triangle inequality"


def test_composite_inertia_parallel_axis():
    # Two point-like spheres 0.2 m apart: I about the COM = 2 m (0.1)^2 on the two other axes.
    parts = [
        urdf.Primitive("sphere", 0.5, (1e-6,), (-0.1, 0.0, 0.0)),
        urdf.Primitive("sphere", 0.5, (1e-6,), (0.1, 0.0, 0.0)),
    ]
    li = urdf.composite_inertia(parts)
    np.testing.assert_allclose(li.com_m, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.diag(li.inertia_kg_m2), [0.0, 0.01, 0.01], atol=1e-12)
    # A box yawed by 90 deg swaps Ixx and Iyy.
    box = urdf.Primitive("box", 1.0, (0.3, 0.1, 0.05), (0, 0, 0), np.pi / 2)
    plain = urdf.Primitive("box", 1.0, (0.3, 0.1, 0.05), (0, 0, 0))
    np.testing.assert_allclose(
        np.diag(box.inertia_about_center())[[1, 0, 2]], np.diag(plain.inertia_about_center())
    )


@pytest.fixture(scope="module")
def bullet_robot():
    c = p.connect(p.DIRECT)
    rid = p.loadURDF(str(urdf.urdf_path()), [0, 0, 0], useFixedBase=True,
                     flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=c)
    names = [p.getJointInfo(rid, i, physicsClientId=c)[1].decode()
             for i in range(p.getNumJoints(rid, physicsClientId=c))]
    yield c, rid, names
    p.disconnect(c)


def test_pybullet_loads_with_expected_joints_and_limits(bullet_robot):
    c, rid, names = bullet_robot
    joints = [f"{leg}_{j}_joint" for leg in geometry.LEG_NAMES for j in geometry.JOINT_NAMES]
    assert all(j in names for j in joints)
    lo, hi = joint_limits_rad()
    for i, j in enumerate(joints):
        info = p.getJointInfo(rid, names.index(j), physicsClientId=c)
        assert info[2] == p.JOINT_REVOLUTE
        assert info[8] == pytest.approx(lo[i]) and info[9] == pytest.approx(hi[i])
    free = p.loadURDF(str(urdf.urdf_path()), [0, 0, 1], flags=p.URDF_USE_INERTIA_FROM_FILE,
                      physicsClientId=c)  # a fixed base reports zero mass
    total = sum(p.getDynamicsInfo(free, i, physicsClientId=c)[0] for i in range(-1, len(names)))
    p.removeBody(free, physicsClientId=c)
    assert total == pytest.approx(2.13, abs=0.05)


def test_pybullet_fk_matches_package_fk(bullet_robot):
    """Foot tips from PyBullet link poses agree with forward_kinematics to < 0.5 mm."""
    c, rid, names = bullet_robot
    joint_ids = [names.index(f"{leg}_{j}_joint") for leg in geometry.LEG_NAMES
                 for j in geometry.JOINT_NAMES]
    foot_ids = [names.index(f"{leg}_foot_joint") for leg in geometry.LEG_NAMES]
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(50):
        q = rng.uniform(-1.2, 1.2, (6, 3))
        for j, qj in zip(joint_ids, q.ravel()):
            p.resetJointState(rid, j, qj, physicsClientId=c)
        tips = []
        for s in p.getLinkStates(rid, foot_ids, computeForwardKinematics=1, physicsClientId=c):
            rot = np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            # The sphere touches the tip: tip = centre - radius * sensor z axis.
            tips.append(np.array(s[4]) - urdf.FOOT_RADIUS_M * rot[:, 2])
        worst = max(worst, np.abs(np.array(tips) - k.forward_kinematics(q)).max())
    assert worst < 5e-4


def test_sensor_axis_vertical_at_standing_pose(bullet_robot):
    c, rid, names = bullet_robot
    joint_ids = [names.index(f"{leg}_{j}_joint") for leg in geometry.LEG_NAMES
                 for j in geometry.JOINT_NAMES]
    foot_ids = [names.index(f"{leg}_foot_joint") for leg in geometry.LEG_NAMES]
    q = k.inverse_kinematics(geometry.initial_foot_positions_body()).joint_angles_rad
    for j, qj in zip(joint_ids, q.ravel()):
        p.resetJointState(rid, j, qj, physicsClientId=c)
    for s in p.getLinkStates(rid, foot_ids, computeForwardKinematics=1, physicsClientId=c):
        z_axis = np.array(p.getMatrixFromQuaternion(s[5])).reshape(3, 3)[:, 2]
        np.testing.assert_allclose(z_axis, [0, 0, 1], atol=1e-3)


def test_second_urdf_tool_loads_it():
    import yourdfpy  # the dev extra installs it: a missing second URDF tool is a failure
    robot = yourdfpy.URDF.load(str(urdf.urdf_path()), build_scene_graph=True, load_meshes=False)
    assert len(robot.actuated_joint_names) == 18
    cfg = np.zeros(18)
    robot.update_cfg(dict(zip(robot.actuated_joint_names, cfg)))
    tf = robot.get_transform("LM_foot", "base_link")
    # All joints zero: LM foot centre below the knee at (0, 0.2182, ...) in {B}.
    assert tf[1, 3] == pytest.approx(0.100 + geometry.COXA_LENGTH_M + geometry.FEMUR_LENGTH_M,
                                     abs=0.003)


def test_installed_wheel_finds_its_urdf(tmp_path):
    """Build the wheel, install it into a bare folder and load the URDF from there."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[2]
    wheel_dir, target = tmp_path / "wheel", tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(wheel_dir), str(root)], check=True, capture_output=True)
    wheel = next(wheel_dir.glob("hexapod_gym-*.whl"))
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target",
                    str(target), str(wheel)], check=True, capture_output=True)
    code = ("import hexapod_gym.robot.urdf as u; p = u.urdf_path(); "
            "assert 'site' in str(p), p; print(len(p.read_text()))")
    out = subprocess.run([sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(target)!r}); {code}"],
                         cwd=tmp_path, check=True, capture_output=True, text=True)
    assert int(out.stdout) > 1000


def _whole_body_inertia_at_standing(armature_kg_m2: float) -> np.ndarray:
    """Inertia tensor about the COM [kg m^2] of the URDF built with ``armature_kg_m2``, at the
    standing pose (PyBullet's link frames; the URDF's own inertias)."""
    import tempfile

    from hexapod_gym.robot import urdf as urdf_mod
    from hexapod_gym.robot.geometry import initial_foot_positions_body
    from hexapod_gym.robot.kinematics import inverse_kinematics

    saved = urdf_mod.ARMATURE_KG_M2
    urdf_mod.ARMATURE_KG_M2 = armature_kg_m2
    try:
        text = urdf_mod.build_urdf()
    finally:
        urdf_mod.ARMATURE_KG_M2 = saved
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "robot.urdf"
        path.write_text(text)
        c = p.connect(p.DIRECT)
        try:
            r = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                           physicsClientId=c)
            q = inverse_kinematics(initial_foot_positions_body()).joint_angles_rad.reshape(-1)
            revolute = [j for j in range(p.getNumJoints(r, physicsClientId=c))
                        if p.getJointInfo(r, j, physicsClientId=c)[2] == p.JOINT_REVOLUTE]
            for j, a in zip(revolute, q):
                p.resetJointState(r, j, float(a), physicsClientId=c)
            masses, centres, tensors = [], [], []
            for link in [-1, *range(p.getNumJoints(r, physicsClientId=c))]:
                info = p.getDynamicsInfo(r, link, physicsClientId=c)
                if link == -1:
                    pos, orn = p.getBasePositionAndOrientation(r, physicsClientId=c)
                else:
                    pos, orn = p.getLinkState(r, link, computeForwardKinematics=True,
                                              physicsClientId=c)[:2]
                rot = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
                masses.append(info[0])
                centres.append(np.array(pos))
                tensors.append(rot @ np.diag(info[2]) @ rot.T)
        finally:
            p.disconnect(c)
    m = np.array(masses)
    com = (m[:, None] * np.array(centres)).sum(axis=0) / m.sum()
    return sum(t + mi * ((d @ d) * np.eye(3) - np.outer(d, d))
               for t, mi, d in zip(tensors, m, np.array(centres) - com))


def test_armature_share_of_the_whole_body_inertia():
    """The figures the ARMATURE_KG_M2 comment states: +30 / +25 / +14 % roll / pitch / yaw."""
    from hexapod_gym.robot.urdf import ARMATURE_KG_M2

    ratio = (np.diag(_whole_body_inertia_at_standing(ARMATURE_KG_M2))
             / np.diag(_whole_body_inertia_at_standing(0.0)))
    print("whole-body inertia with / without armature (roll, pitch, yaw):", ratio)
    assert ratio == pytest.approx([1.30, 1.25, 1.14], abs=0.01)
