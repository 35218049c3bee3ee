"""Generator and locator of the PhantomX MK-II URDF (``assets/urdf/phantomx_mk2.urdf``).

The URDF is generated from :mod:`hexapod_gym.robot.geometry` so that the simulator's kinematics
cannot drift from the package's; ``tests/test_urdf.py`` checks the committed file equals the
generator's output. Regenerate with ``python -m hexapod_gym.robot.urdf --write``.

Mass and inertia
----------------
No public PhantomX URDF has usable inertias (``reference/platform.md``), so each link is a set of
solid primitives (boxes and spheres) with estimated masses; its inertia tensor is the sum of the
primitives' own tensors (``m/12 (b^2 + c^2)`` for a box, ``2/5 m r^2`` for a sphere), rotated
by the primitive's yaw and moved to the link's centre of mass with the parallel-axis theorem.
Masses are budgeted so that the robot weighs 2.13 kg, the weight behind the static force
f_s = 20.9 N of the dissertation's §6.1.2.1. Known masses: AX-12A 54.6 g and 32 x 50 x 40 mm
(ROBOTIS e-manual). The rest (brackets, plates, battery, electronics, sensors) are estimates.

Link frames
-----------
``base_link`` is the body frame {B} (origin at the IMU). Per leg ``<L>`` (RR ... LF):
``<L>_coxa`` (after the coxa joint, x along the leg), ``<L>_femur`` (x along the femur),
``<L>_tibia`` (the knee-to-tip line runs along -z, the tip at ``-TIBIA_LENGTH_M``) and
``<L>_foot``: the force sensor frame, a fixed child of the tibia at the centre of the foot
contact sphere, its z axis the OptoForce sensor axis pointing up the leg; the sphere touches the
tip point, and the sensor axis is tilted from the knee-to-tip line by :func:`sensor_tilt_rad`. Joint axes are chosen so that PyBullet's joint positions equal the
hexapod_ros joint angles of :mod:`hexapod_gym.robot.kinematics`.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hexapod_gym import resources
from hexapod_gym.resources import URDF_NAME
from hexapod_gym.robot import geometry
from hexapod_gym.robot.servo_map import joint_limits_rad

#: Radius of the foot contact sphere [m]: the OptoForce OMD-20-SE-40N's sensing dome, 20 mm
#: across (the sensor's name; dissertation §4.3.2.3).
FOOT_RADIUS_M = 0.010

# --- Mass budget [kg] ---
AX12A_MASS_KG = 0.0546  # ROBOTIS e-manual
AX12A_SIZE_M = (0.032, 0.050, 0.040)  # ROBOTIS e-manual, W x H x D
BATTERY_MASS_KG = 0.200  # estimate: 3S 11.1 V LiPo pack of the PhantomX kit class
COXA_BRACKET_MASS_KG = 0.0204  # estimate: coxa brackets and horns
FEMUR_BRACKET_MASS_KG = 0.0254  # estimate: two femur side plates and hardware
TIBIA_MASS_KG = 0.025  # estimate: tibia bracket with the new foot mount (Appendix C)
FOOT_SENSOR_MASS_KG = 0.010  # estimate: OMD-20 sensor and rubber dome
TOTAL_MASS_KG = 2.13  # SPEC §2: f_s = 20.9 N (§6.1.2.1) / 9.81 m/s^2
#: Plates, controller, IMU, DAQs and cables: what is left of the 2.13 kg budget [kg].
BODY_FRAME_MASS_KG = (
    TOTAL_MASS_KG
    - 6 * AX12A_MASS_KG  # coxa servos sit in the body
    - BATTERY_MASS_KG
    - 6 * (COXA_BRACKET_MASS_KG + AX12A_MASS_KG)  # coxa link: brackets + femur servo
    - 6 * (FEMUR_BRACKET_MASS_KG + AX12A_MASS_KG)  # femur link: plates + tibia servo
    - 6 * (TIBIA_MASS_KG + FOOT_SENSOR_MASS_KG)
)
#: Body collision box [m] (x, y, z): inside the 273 x 230 x 38 mm bounding box of the
#: hexapod_ros body mesh, without the corner servo horns.
BODY_BOX_M = (0.240, 0.160, 0.038)

#: Reflected inertia of the AX-12A rotor at the output shaft ("armature") [kg m^2]. Estimate:
#: the system-identified armature of the MX-64 (0.005 kg m^2, 200:1; MuJoCo Menagerie
#: ``dynamixel_2r``) scaled to the AX-12A's 254:1 gear and ~5x smaller motor (rotor inertia
#: ~ motor torque^(5/3)): 0.005 / 200^2 / 5^(5/3) * 254^2 = 5.5e-4. It dominates the swing
#: dynamics of the light PhantomX links (tibia ~3e-4 about the knee). PyBullet has no armature,
#: so it is added to the child link's inertia as a disc about the joint axis. That also adds to
#: the whole robot's rotation when the joints are still: at the standing pose it raises the
#: inertia about the COM (tests/robot/test_urdf.py::test_armature_share_of_the_whole_body_inertia
#: prints the shares; figures: docs/results.md, "Which engine") - a real rotor would not rotate
#: with the body, so the body tilts slower in the sim.
#: It cannot simply be left out: without it the explicit AX-12A torque law on these light links
#: is unstable at the 2 ms physics step (studies/armature_effect.py: the robot falls on Table E.1
#: and rolls over on the balance board, classical and uncompensated alike).
ARMATURE_KG_M2 = 5.5e-4


@dataclass
class Primitive:
    """A solid primitive: ``kind`` 'box' (size = x, y, z) or 'sphere' (size = (radius,))."""

    kind: str
    mass_kg: float
    size_m: tuple[float, ...]
    center_m: tuple[float, float, float]
    yaw_rad: float = 0.0

    def inertia_about_center(self) -> np.ndarray:
        m = self.mass_kg
        if self.kind == "box":
            a, b, c = self.size_m
            local = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12.0
        elif self.kind == "sphere":
            local = np.eye(3) * 0.4 * m * self.size_m[0] ** 2
        else:
            raise ValueError(f"unknown primitive {self.kind}")
        cy, sy = np.cos(self.yaw_rad), np.sin(self.yaw_rad)
        rot = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        return rot @ local @ rot.T


@dataclass
class LinkInertia:
    """Mass [kg], centre of mass [m] in the link frame and inertia about it [kg m^2]."""

    mass_kg: float
    com_m: np.ndarray
    inertia_kg_m2: np.ndarray
    parts: list[Primitive] = field(default_factory=list)


def composite_inertia(parts: list[Primitive]) -> LinkInertia:
    """Mass, centre of mass and inertia tensor of a union of primitives (parallel-axis theorem)."""
    masses = np.array([p.mass_kg for p in parts])
    centers = np.array([p.center_m for p in parts], dtype=float)
    total = float(masses.sum())
    com = (masses[:, None] * centers).sum(axis=0) / total
    inertia = np.zeros((3, 3))
    for p, c in zip(parts, centers):
        d = c - com
        inertia += p.inertia_about_center() + p.mass_kg * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return LinkInertia(total, com, inertia, parts)


def body_parts() -> list[Primitive]:
    """Primitives of the body (base_link, frame {B})."""
    z = -geometry.IMU_ABOVE_COXA_PLANE_M
    parts = [
        Primitive("box", BODY_FRAME_MASS_KG, BODY_BOX_M, (0.0, 0.0, z)),
        Primitive("box", BATTERY_MASS_KG, (0.105, 0.034, 0.022), (0.0, 0.0, z)),
    ]
    for leg in range(geometry.N_LEGS):
        yaw = geometry.MOUNT_YAW_RAD[leg]
        # The coxa servo body sits just inside its joint, its long side along the leg.
        inward = 0.015
        cx = geometry.COXA_MOUNT_XY_M[leg, 0] - inward * np.cos(yaw)
        cy = geometry.COXA_MOUNT_XY_M[leg, 1] - inward * np.sin(yaw)
        w, h, d = AX12A_SIZE_M
        parts.append(Primitive("box", AX12A_MASS_KG, (h, w, d), (cx, cy, z), yaw))
    return parts


def coxa_parts() -> list[Primitive]:
    w, h, d = AX12A_SIZE_M
    return [
        Primitive("box", COXA_BRACKET_MASS_KG, (geometry.COXA_LENGTH_M, 0.030, 0.030),
                  (geometry.COXA_LENGTH_M / 2, 0.0, 0.0)),
        # The femur servo, centred a little inside the femur joint.
        Primitive("box", AX12A_MASS_KG, (h, w, d), (geometry.COXA_LENGTH_M - 0.015, 0.0, 0.0)),
    ]


def femur_parts() -> list[Primitive]:
    w, h, d = AX12A_SIZE_M
    return [
        Primitive("box", FEMUR_BRACKET_MASS_KG, (geometry.FEMUR_LENGTH_M, 0.025, 0.030),
                  (geometry.FEMUR_LENGTH_M / 2, 0.0, 0.0)),
        # The tibia servo, whose horn is the knee.
        Primitive("box", AX12A_MASS_KG, (h, w, d), (geometry.FEMUR_LENGTH_M - 0.015, 0.0, 0.0)),
    ]


_TIBIA_BOX_TOP_M = -0.005
_TIBIA_BOX_BOTTOM_M = -(geometry.TIBIA_LENGTH_M - 2 * FOOT_RADIUS_M - 0.001)


def tibia_parts() -> list[Primitive]:
    length = _TIBIA_BOX_TOP_M - _TIBIA_BOX_BOTTOM_M
    return [Primitive("box", TIBIA_MASS_KG, (0.012, 0.025, length),
                      (0.0, 0.0, 0.5 * (_TIBIA_BOX_TOP_M + _TIBIA_BOX_BOTTOM_M)))]


def foot_parts() -> list[Primitive]:
    return [Primitive("sphere", FOOT_SENSOR_MASS_KG, (FOOT_RADIUS_M,), (0.0, 0.0, 0.0))]


def with_armature(li: LinkInertia, axis: tuple[float, float, float]) -> LinkInertia:
    """``li`` with the rotor's reflected inertia added about a unit joint axis (link frame).

    Added as a thin disc (J about the axis, J/2 about the two others) so that the tensor stays
    physically valid (a rigid body's principal moments obey the triangle inequality; PyBullet
    zeroes any tensor that does not).
    """
    a = np.asarray(axis, dtype=float)
    disc = 0.5 * ARMATURE_KG_M2 * (np.eye(3) + np.outer(a, a))
    return LinkInertia(li.mass_kg, li.com_m, li.inertia_kg_m2 + disc, li.parts)


def mass_table() -> dict[str, LinkInertia]:
    """Mass properties of every link kind (one leg's links are the same for all six), with the
    armature of the joint that drives each leg link (coxa about z, femur and tibia about y)."""
    return {
        "base_link": composite_inertia(body_parts()),
        "coxa": with_armature(composite_inertia(coxa_parts()), (0.0, 0.0, 1.0)),
        "femur": with_armature(composite_inertia(femur_parts()), (0.0, 1.0, 0.0)),
        "tibia": with_armature(composite_inertia(tibia_parts()), (0.0, 1.0, 0.0)),
        "foot": composite_inertia(foot_parts()),
    }


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _inertial_xml(li: LinkInertia) -> str:
    i = li.inertia_kg_m2
    return (
        f'    <inertial>\n      <origin xyz="{_fmt(li.com_m)}" rpy="0 0 0"/>\n'
        f'      <mass value="{li.mass_kg:.9g}"/>\n'
        f'      <inertia ixx="{i[0, 0]:.9g}" ixy="{i[0, 1]:.9g}" ixz="{i[0, 2]:.9g}" '
        f'iyy="{i[1, 1]:.9g}" iyz="{i[1, 2]:.9g}" izz="{i[2, 2]:.9g}"/>\n    </inertial>\n'
    )


def _geometry_xml(p: Primitive) -> str:
    if p.kind == "box":
        return f'<box size="{_fmt(p.size_m)}"/>'
    return f'<sphere radius="{p.size_m[0]:.9g}"/>'


def _shape_xml(p: Primitive, material: str) -> str:
    origin = f'<origin xyz="{_fmt(p.center_m)}" rpy="0 0 {p.yaw_rad:.9g}"/>'
    geom = _geometry_xml(p)
    return (
        f"    <visual>\n      {origin}\n      <geometry>{geom}</geometry>\n"
        f'      <material name="{material}"/>\n    </visual>\n'
        f"    <collision>\n      {origin}\n      <geometry>{geom}</geometry>\n    </collision>\n"
    )


def _link_xml(name: str, li: LinkInertia, shapes: list[Primitive], material: str) -> str:
    body = _inertial_xml(li) + "".join(_shape_xml(p, material) for p in shapes)
    return f'  <link name="{name}">\n{body}  </link>\n'


def build_urdf() -> str:
    """The URDF text of the PhantomX MK-II model."""
    lower, upper = joint_limits_rad()
    effort = 1.5  # N m, AX-12A stall torque at 12 V (ROBOTIS e-manual)
    velocity = 6.18  # rad/s, AX-12A no-load speed at 12 V (ROBOTIS e-manual)
    table = mass_table()
    out = [
        '<?xml version="1.0"?>\n',
        "<!-- Generated by hexapod_gym.robot.urdf; do not edit by hand. -->\n",
        '<robot name="phantomx_mk2">\n',
        '  <material name="body"><color rgba="0.15 0.15 0.15 1"/></material>\n',
        '  <material name="servo"><color rgba="0.1 0.1 0.1 1"/></material>\n',
        '  <material name="bracket"><color rgba="0.75 0.75 0.78 1"/></material>\n',
        '  <material name="foot"><color rgba="0.9 0.4 0.1 1"/></material>\n',
    ]
    body_shapes = [Primitive("box", 0.0, BODY_BOX_M, (0.0, 0.0, -geometry.IMU_ABOVE_COXA_PLANE_M))]
    out.append(_link_xml("base_link", table["base_link"], body_shapes, "body"))
    for leg, name in enumerate(geometry.LEG_NAMES):
        side = geometry.SIDE_SIGN[leg]
        j = 3 * leg
        out.append(_link_xml(f"{name}_coxa", table["coxa"], coxa_parts()[:1], "servo"))
        out.append(_link_xml(f"{name}_femur", table["femur"], femur_parts()[:1], "bracket"))
        out.append(_link_xml(f"{name}_tibia", table["tibia"], tibia_parts(), "bracket"))
        out.append(_link_xml(f"{name}_foot", table["foot"], foot_parts(), "foot"))
        mx, my = geometry.COXA_MOUNT_XY_M[leg]
        joints = [
            ("coxa", "base_link", f"{name}_coxa",
             (mx, my, -geometry.IMU_ABOVE_COXA_PLANE_M), geometry.MOUNT_YAW_RAD[leg],
             (0.0, 0.0, side)),
            ("femur", f"{name}_coxa", f"{name}_femur", (geometry.COXA_LENGTH_M, 0.0, 0.0), 0.0,
             (0.0, 1.0, 0.0)),
            ("tibia", f"{name}_femur", f"{name}_tibia", (geometry.FEMUR_LENGTH_M, 0.0, 0.0), 0.0,
             (0.0, 1.0, 0.0)),
        ]
        for k, (jn, parent, child, xyz, yaw, axis) in enumerate(joints):
            out.append(
                f'  <joint name="{name}_{jn}_joint" type="revolute">\n'
                f'    <parent link="{parent}"/>\n    <child link="{child}"/>\n'
                f'    <origin xyz="{_fmt(xyz)}" rpy="0 0 {yaw:.9g}"/>\n'
                f'    <axis xyz="{_fmt(axis)}"/>\n'
                f'    <limit lower="{lower[j + k]:.9g}" upper="{upper[j + k]:.9g}" '
                f'effort="{effort}" velocity="{velocity}"/>\n'
                f'    <dynamics damping="0" friction="0"/>\n  </joint>\n'
            )
        beta = sensor_tilt_rad()
        centre = (FOOT_RADIUS_M * np.sin(beta), 0.0,
                  -geometry.TIBIA_LENGTH_M + FOOT_RADIUS_M * np.cos(beta))
        out.append(
            f'  <joint name="{name}_foot_joint" type="fixed">\n'
            f'    <parent link="{name}_tibia"/>\n    <child link="{name}_foot"/>\n'
            f'    <origin xyz="{_fmt(centre)}" rpy="0 {beta:.9g} 0"/>\n'
            f"  </joint>\n"
        )
    out.append("</robot>\n")
    return "".join(out)


def sensor_tilt_rad() -> float:
    """Tilt of the force sensor axis from the knee-to-tip line, about the knee axis [rad].

    The PhantomX tibia is a bent bracket, so the sensor at its end is not aligned with the
    straight knee-to-tip line of the IK model. §4.3.1 says the Appendix C foot positions were
    chosen so that the tibias stand nearly perpendicular to the ground, "allowing for virtually
    all of the contact force to act along the z-direction of the force sensors (on flat
    terrain)"; we therefore mount the sensor so that its axis is vertical at the Appendix C
    standing pose (the knee-to-tip line is 14.8 deg off vertical there).
    """
    from hexapod_gym.robot.kinematics import inverse_kinematics

    q = inverse_kinematics(
        geometry.initial_foot_positions_body(geometry.STANDING_BODY_HEIGHT_M)).joint_angles_rad
    return float(-(q[1, 1] + q[1, 2]))


def urdf_path() -> Path:
    """Path of the installed URDF (works from a source checkout and from an installed wheel)."""
    return resources.urdf_path()


def format_mass_table() -> str:
    """A Markdown table of link masses and principal inertias, for reports."""
    from hexapod_gym._tables import markdown_table

    rows = []
    total = 0.0
    for name, li in mass_table().items():
        n = 1 if name == "base_link" else 6
        total += n * li.mass_kg
        d = np.diag(li.inertia_kg_m2)
        rows.append([name, n, f"{1000 * li.mass_kg:.1f}", _fmt(np.round(1000 * li.com_m, 1)),
                     f"{d[0]:.3e}, {d[1]:.3e}, {d[2]:.3e}"])
    rows.append(["**total**", "", f"{1000 * total:.1f}"])
    return markdown_table(["link", "count", "mass [g]", "COM [mm]", "Ixx, Iyy, Izz [kg m^2]"], rows)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write assets/urdf/phantomx_mk2.urdf")
    ap.add_argument("--masses", action="store_true", help="print the mass/inertia table")
    args = ap.parse_args(argv)
    if args.write:
        target = resources.data_root() / "assets" / "urdf" / URDF_NAME
        target.write_text(build_urdf())
        print(f"wrote {target}")
    if args.masses or not args.write:
        print(format_mass_table())


if __name__ == "__main__":
    main()
