"""MuJoCo backend: the simulated PhantomX in a second physics engine, behind the same interface.

:class:`MujocoBackend` implements :class:`~hexapod_gym.backends.base.ServoBackend` and
:class:`~hexapod_gym.backends.base.GroundTruth` like the PyBullet
:class:`~hexapod_gym.backends.sim.SimBackend`, and takes the same :class:`SimConfig`. PyBullet
stays the reference and the default; this engine cross-validates it
(``hexapod-gym sim2sim``) and is faster.

The same model
    The MJCF is generated from the committed URDF (:func:`hexapod_gym.robot.mjcf.
    build_robot_mjcf`): the same masses, inertias (with the rotor armature folded into the links
    as in PyBullet, ``MujocoOptions.armature="link"``), joint axes and limits, collision boxes,
    foot spheres and sensor frames (sites). Terrains come from the same numpy descriptions
    (:mod:`hexapod_gym.backends.mujoco_terrain`).

The same servo and sensor code
    Each physics step the AX-12A law (:mod:`hexapod_gym.robot.ax12`, compiled as
    :func:`hexapod_gym.core.servo.servo_drive`, the kernel PyBullet's backend calls too) is
    evaluated on the servo's own potentiometer ticks and written as joint torque
    (``qfrc_applied``). No MuJoCo actuators are
    used anywhere (a ``<motor>`` with gear 1 and no control range would add the same
    generalised force; the board is driven by setting its joint velocity, see
    :mod:`~hexapod_gym.backends.mujoco_terrain`). ``SimConfig.solver_iterations`` is
    PyBullet's; MuJoCo's Newton solver runs to its own tolerance. Foot forces are the contact solver's forces on each foot
    sphere, rotated into the foot's sensor frame and fed to the same
    :class:`~hexapod_gym.backends.sensors.FootForceDAQ`; the IMU is the same
    :class:`~hexapod_gym.backends.sensors.ImuModel`. Sampling rates, settling (frictionless
    first 80 %), placement, latency and the clock are those of SimBackend.

Gear friction (``SimConfig.gear_friction``)
    "constraint": PyBullet's velocity motors with target 0 and force bound F_c are an implicit
    Coulomb friction; MuJoCo's joint ``frictionloss`` is the same thing (a dry-friction
    constraint with bound F_c, solved with the contacts): ``frictionloss = coulomb_friction_nm
    + load_friction_ratio x |tau_motor|``, updated every step when the load term is on.
    "explicit": frictionloss 0 and the same regularised torque as SimBackend.

Back-EMF (``SimConfig.back_emf``)
    "explicit" (the default): the AX-12A law's speed term ``-speed_damping x omega`` (back-EMF,
    0.24 N m s/rad at 11.1 V, plus viscous friction; :attr:`~hexapod_gym.robot.ax12.
    AX12AParams.speed_damping`) is in the torque written each step, as in PyBullet. On the
    light distal links it is a stiff damper, which an explicit 4-5 ms step does not integrate
    stably. "implicit": the torque written leaves it out and the servo joints' ``dof_damping``
    is the model's own (0) plus ``speed_damping``. The model's integrator is ``Euler``, which
    MuJoCo makes implicit in joint damping (``(M + h diag(B)) a = f``, qH in mjData; MuJoCo
    documentation, Computation > Numerical integration > Integrators, "Semi-implicit with
    implicit joint damping (Euler)"; flag ``eulerdamp``, enabled by default); ``implicitfast``
    and ``implicit`` would include it too. The energy count and ``true_motor_torques_nm`` keep
    the term (at the step's start speed); Present Load is the drive alone either way.
    ``docs/reports/converge/back_emf.md`` has the physics-step study.

Contacts
    Elliptic friction cones: the isotropic limit |f_t| <= mu f_n that PyBullet applies too (its
    multibody contacts solve two friction directions and clamp their sum to the cone, Bullet's
    implicit cone friction, on by default: a sphere pushed at 0 and at 45 deg to the friction
    axes slips at the same force; with ``enableConeFriction=0`` the box of two independent
    directions holds the 45 deg push longer). Pyramidal cones fit PyBullet worse overall
    (docs/reports/sim2sim/disagreements.md). Friction coefficient the product foot x ground as in PyBullet
    (``mujoco_terrain`` explains how, MuJoCo combines by max). MuJoCo's constraints are soft;
    the contacts and the gear friction are set near-rigid (:class:`MujocoOptions`), as
    PyBullet's are: the standing feet sink 0.006 mm, and the standing pose agrees with
    PyBullet's to 0.02 mm of height.

Divergence
    MuJoCo resets a simulation whose accelerations blow up (with a warning) instead of
    returning NaN; :meth:`MujocoBackend.step` raises RuntimeError then (``diverged``).
"""

from __future__ import annotations

import math
import os
import re
import types
from collections.abc import Callable, Sequence
from dataclasses import dataclass

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering (camera_rgb), before import
import mujoco
import numpy as np

from hexapod_gym.backends.base import GroundTruth, ImuReading, ServoBackend
from hexapod_gym.backends.config import GRAVITY_M_S2, SimConfig
from hexapod_gym.backends.mujoco_terrain import (
    COMPLIANT_FOOT_SUFFIX,
    COMPLIANT_IMPRATIO,
    COMPLIANT_LINK_SUFFIX,
    FOOT_CONTACT_BIT,
    LINK_CONTACT_BIT,
    MujocoTerrain,
    compliant_compounds,
    compliant_geom_name,
    compliant_solref,
    has_compliant_boxes,
    layout_pad_mjcf,
    terrain_assets_mjcf,
    terrain_mjcf,
)
from hexapod_gym.backends.sim_common import SimulatedServos
from hexapod_gym.core.imu import imu_sample, noise_counts, scatter_noise
from hexapod_gym.core.sensors import daq_sample
from hexapod_gym.core.servo import ServoRows, sample_present, servo_drive
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import inverse_kinematics
from hexapod_gym.robot.mjcf import ARMATURE_MODES, build_robot_mjcf
from hexapod_gym.robot.rotations import rpy_from_wxyz
from hexapod_gym.robot.servo_map import radians_to_ticks
from hexapod_gym.robot.urdf import FOOT_RADIUS_M
from hexapod_gym.terrain.base import FlatTerrain, Terrain

#: PyBullet's lateral friction of a URDF link without a <contact> tag (the robot's non-foot
#: links), which it multiplies with the ground's.
PYBULLET_DEFAULT_LINK_FRICTION = 0.5


@dataclass(frozen=True)
class MujocoOptions:
    """MuJoCo-only modelling choices (everything shared is in :class:`SimConfig`).

    armature: "link" (rotor inertia folded into the links, as the URDF and PyBullet) or
        "joint" (MuJoCo's joint armature: the rotor does not turn with the body).
    contact_solimp: the contacts' impedance (MuJoCo's default 0.9-0.95 lets 5-10 % of each
        contact give, normal and friction alike: the feet micro-slip and shed the lateral
        forces the compliant servos lock in, and hold contact more than PyBullet's);
        0.99-0.999 is near-rigid, as PyBullet's contacts (the figures of both: docs/results.md,
        "Which engine").
    contact_solref: (time constant [s], damping ratio) of the contacts. 4 ms: 2 physics steps
        at the default 500 Hz, the stiffest MuJoCo recommends; fixed in seconds so that the
        physics-rate study compares one model (MuJoCo raises it to 2 steps at coarser rates).
    cone: "elliptic" or "pyramidal" friction cones.
    friction_solref, friction_solimp: the gear-friction (``frictionloss``) constraint's
        stiffness and impedance. MuJoCo's defaults (20 ms, 0.9-0.95) make dry friction soft: a
        joint under a torque below F_c creeps, and the standing robot sags more than in
        PyBullet, whose friction motors are a hard velocity constraint. 4 ms and 0.99-0.999
        hold it like PyBullet (the sag of both: docs/results.md, "Which engine").
    """

    armature: str = "link"
    contact_solref: tuple[float, float] = (0.004, 1.0)
    cone: str = "elliptic"
    contact_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)
    friction_solref: tuple[float, float] = (0.004, 1.0)
    friction_solimp: tuple[float, float, float] = (0.99, 0.999, 0.001)

    def __post_init__(self) -> None:
        if self.armature not in ARMATURE_MODES:
            raise ValueError(f"armature must be one of {ARMATURE_MODES}, got {self.armature!r}")
        if self.cone not in ("elliptic", "pyramidal"):
            raise ValueError(f"cone must be 'elliptic' or 'pyramidal', got {self.cone!r}")
        if len(self.contact_solref) != 2 or not (self.contact_solref[0] > 0
                                                 and self.contact_solref[1] > 0):
            raise ValueError(f"contact_solref must be (timeconst, dampratio>0), "
                             f"got {self.contact_solref}")


def _f(v) -> str:
    return " ".join(f"{float(x):.12g}" for x in v)


def build_model_xml(config: SimConfig, terrain: Terrain, options: MujocoOptions) -> str:
    """The whole MJCF document: options, the terrain and the robot."""
    dt = 1.0 / config.physics_hz
    tc = options.contact_solref[0]
    scale = np.asarray(config.link_mass_scale, dtype=float)
    compliant = has_compliant_boxes(terrain)
    foot_mu = config.foot_friction * terrain.friction
    link_mu = PYBULLET_DEFAULT_LINK_FRICTION * terrain.friction
    robot = build_robot_mjcf(
        armature=options.armature,
        frictionloss_nm=(0.0 if config.gear_friction == "explicit"
                         else config.actuator.coulomb_friction_nm),
        foot_friction=foot_mu,
        link_friction=link_mu,
        link_mass_scale=None if scale.ndim == 0 and scale == 1.0 else scale,
        payload_kg=config.payload_kg,
        foot_contype=1 | FOOT_CONTACT_BIT if compliant else 1,
        link_contype=1 | LINK_CONTACT_BIT if compliant else 1,
    )
    impratio = f' impratio="{COMPLIANT_IMPRATIO:.12g}"' if compliant else ""
    ground = terrain_mjcf(terrain, foot_mu, link_mu)
    return (
        '<mujoco model="phantomx_mk2">'
        f'<option timestep="{dt:.12g}" gravity="0 0 {-GRAVITY_M_S2:.12g}" '
        f'cone="{options.cone}" integrator="Euler"{impratio}/>'
        '<compiler angle="radian" inertiafromgeom="false" boundmass="0" boundinertia="0"/>'
        f'<default><geom condim="3" solref="{tc:.12g} {options.contact_solref[1]:.12g}" '
        f'solimp="{_f(options.contact_solimp)}"/>'
        f'<joint solreffriction="{_f(options.friction_solref)}" '
        f'solimpfriction="{_f(options.friction_solimp)}"/></default>'
        '<visual><global offwidth="1280" offheight="960"/></visual>'
        f"<asset>{terrain_assets_mjcf(terrain)}</asset>"
        f"<worldbody>{ground}{robot}{layout_pad_mjcf(terrain)}</worldbody>"
        f"<sensor>{foot_contact_sensors_mjcf()}"
        f"{body_contact_sensors_mjcf(terrain_bodies(ground))}"
        "</sensor></mujoco>"
    )


#: Contacts each body contact sensor reports (slots of found count and distance): more body
#: contacts with one terrain body than this are counted from the contact list instead.
BODY_CONTACT_SLOTS = 16


def terrain_bodies(terrain_xml: str) -> list[str]:
    """The bodies of a terrain's MJCF (:func:`~hexapod_gym.backends.mujoco_terrain.
    terrain_mjcf`) and the world: everything the robot can touch that is not the robot."""
    return ["world", *re.findall(r'<body\s+name="([^"]+)"', terrain_xml)]


def body_contact_sensors_mjcf(bodies: list[str]) -> str:
    """One contact sensor per body that is not the robot: the contacts between the robot's
    body (``base_link``) and it, up to :data:`BODY_CONTACT_SLOTS` of them, each slot the
    number found and the contact's distance (``data="found dist"``; MuJoCo matches a contact
    when one geom is on ``body1`` and the other on ``body2``, either order).
    :meth:`MujocoBackend.body_contacts` counts those with a distance below the contact's
    include margin (0 in these models): the contacts the solver made constraints of
    (``efc_address >= 0``; MuJoCo excludes a contact with ``dist >= margin - gap``,
    ``mj_setContact``). Sensors change nothing of the dynamics."""
    return "".join(f'<contact name="body_contact_{k}" body1="base_link" body2="{name}" '
                   f'data="found dist" num="{BODY_CONTACT_SLOTS}"/>'
                   for k, name in enumerate(bodies))


def foot_contact_sensors_mjcf() -> str:
    """One contact sensor per foot body: the net force of all its contacts, world frame
    (MuJoCo's ``reduce="netforce"``; the force the foot exerts, i.e. minus the force on it)."""
    return "".join(f'<contact name="{leg}_foot_contact" body1="{leg}_foot" data="force" '
                   f'reduce="netforce" num="1"/>' for leg in geometry.LEG_NAMES)


class MujocoBackend(SimulatedServos, ServoBackend, GroundTruth):
    """The simulated PhantomX in MuJoCo (see the module docstring); same constructor as
    :class:`~hexapod_gym.backends.sim.SimBackend` plus MuJoCo's :class:`MujocoOptions`."""

    #: Engine name (for reports).
    engine = "mujoco"

    def __init__(
        self,
        config: SimConfig | None = None,
        terrain: Terrain | None = None,
        seed: int | None = None,
        options: MujocoOptions | None = None,
        *,
        _rows: tuple[ServoRows, int] | None = None,
    ) -> None:
        self.config = config or SimConfig()
        #: The :class:`~hexapod_gym.backends.mujoco_batch.MujocoRobots` that steps this robot
        #: with N - 1 others (None: it steps alone) and its row in that batch's engine arrays.
        self._group = None
        self._sim = 0
        self._init_servo_rows(_rows)
        self._data_stale = False
        if self.config.gui:
            raise ValueError("MujocoBackend has no GUI window (gui=True is PyBullet's); "
                             "use camera_rgb")
        self.terrain = terrain or FlatTerrain()
        self.options = options or MujocoOptions()
        self._closed = False
        self._sign = geometry.servo_side_sign()
        self._offset = geometry.servo_offsets_rad()
        self._sign_tpr = self._sign * geometry.TICKS_PER_RAD
        self._rng = np.random.default_rng(seed)
        self._model_key = None
        self._renderer = None
        self._derive_from_config()
        self.reset(seed)

    def _derive_from_config(self) -> None:
        self._derive_servo_rates()
        act = self.config.actuator
        self._load_friction = act.load_friction_ratio > 0 and not self._explicit_friction

    @property
    def data(self) -> mujoco.MjData:
        """This robot's MjData: its own simulation, or, while a batch steps it, a copy of the
        batch's simulation made on first use after each batched step (the state and every
        derived field of that step, as an MjData stepped alone has them)."""
        if self._data_stale:
            self._group._sync_data(self)
            self._data_stale = False
        return self._d

    def _bind_engine(self, qpos, qvel, qfrc, frictionloss, site_xmat, sensordata, xmat,
                     sim: int) -> None:
        """Point the kernels and the readers at engine arrays (N, ...) and this robot's row
        ``sim`` in them: its own MjData's (N = 1) or a batch's."""
        self._e_qpos, self._e_qvel, self._e_qfrc = qpos, qvel, qfrc
        self._e_frictionloss, self._e_site_xmat, self._e_sensordata = (frictionloss, site_xmat,
                                                                       sensordata)
        self._v_qpos, self._v_qvel = qpos[sim], qvel[sim]
        self._v_sensor = sensordata[sim, self._foot_sensor].reshape(geometry.N_LEGS, 3)
        self._v_site_xmat = site_xmat[sim]
        self._v_xmat = xmat[sim]
        self._v_sensordata = sensordata[sim]
        self._terrain_view.qpos, self._terrain_view.qvel = self._v_qpos, self._v_qvel

    def _bind_own(self) -> None:
        """The kernels and readers on this robot's own MjData."""
        d, m = self._d, self.model
        self._bind_engine(d.qpos[None], d.qvel[None], d.qfrc_applied[None],
                          m.dof_frictionloss[None], d.site_xmat[None], d.sensordata[None],
                          d.xmat[None], 0)
        self._on_batch = False

    def reconfigure(self, config: SimConfig | None = None, terrain: Terrain | None = None) -> None:
        """Replace the configuration and/or the terrain; both take effect at the next reset()."""
        if self._closed:
            raise RuntimeError("backend is closed")
        if config is not None:
            if config.gui:
                raise ValueError("MujocoBackend has no GUI window")
            self.config = config
            self._derive_from_config()
        if terrain is not None:
            self.terrain = terrain

    # ------------------------------------------------------------------ world
    def _build_world(self) -> None:
        cfg = self.config
        # what the compiled model depends on (foot friction and the gear friction's
        # frictionloss are set on the model at every reset)
        key = (id(self.terrain), self.terrain, cfg.physics_hz, cfg.link_mass_scale,
               cfg.payload_kg, self.options)
        if key != self._model_key:
            xml = build_model_xml(cfg, self.terrain, self.options)
            self.model = mujoco.MjModel.from_xml_string(xml)
            self._d = mujoco.MjData(self.model)
            self._model_key = key
            self._index_model()
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None
        else:
            mujoco.mj_resetData(self.model, self._d)
        self._data_stale = False
        # what the terrain's board driver reads and writes: this robot's row of the engine
        self._terrain_view = types.SimpleNamespace(qpos=None, qvel=None)
        self._bind_own()
        self._built_terrain = MujocoTerrain(self.terrain, self.model, self._terrain_view)
        self._dynamic_terrain = self.terrain.dynamic
        m = self.model
        m.dof_frictionloss[self._dofs] = (0.0 if self._explicit_friction
                                          else cfg.actuator.coulomb_friction_nm)
        # back_emf="implicit": the motors' speed term as implicitly integrated joint damping
        m.dof_damping[self._dofs] = (self._model_dof_damping + self._speed_damping
                                     if self._implicit_back_emf else self._model_dof_damping)

    def _index_model(self) -> None:
        m = self.model
        names = [f"{leg}_{j}_joint" for leg in geometry.LEG_NAMES for j in geometry.JOINT_NAMES]
        jids = [m.joint(n).id for n in names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._dofs = np.array([m.jnt_dofadr[j] for j in jids])
        self._model_dof_damping = m.dof_damping[self._dofs].copy()  # the MJCF's (0)
        self._base = m.body("base_link").id
        free = m.joint("base_link_free").id
        self._free_q = int(m.jnt_qposadr[free])
        self._free_v = int(m.jnt_dofadr[free])
        self._foot_sites = np.array([m.site(f"{leg}_foot_site").id for leg in geometry.LEG_NAMES])
        self._foot_bodies = [m.body(f"{leg}_foot").id for leg in geometry.LEG_NAMES]
        # geom classes: -1 not the robot, 0 foot, 1 other leg link, 2 body
        robot_bodies = {b for b in range(m.nbody) if self._in_robot(b)}
        self._geom_class = np.full(m.ngeom, -1, dtype=np.int64)
        self._geom_leg = np.full(m.ngeom, -1, dtype=np.int64)
        for g in range(m.ngeom):
            b = int(m.geom_bodyid[g])
            if b not in robot_bodies:
                continue
            if b in self._foot_bodies:
                self._geom_class[g] = 0
                self._geom_leg[g] = self._foot_bodies.index(b)
            else:
                self._geom_class[g] = 2 if b == self._base else 1
        self._geom_class_list = self._geom_class.tolist()
        self._foot_geoms = np.flatnonzero(self._geom_class == 0)
        if len(self._foot_geoms) != geometry.N_LEGS:
            raise RuntimeError(f"expected six foot geoms, found {len(self._foot_geoms)}")
        self._foot_geoms = self._foot_geoms[np.argsort(self._geom_leg[self._foot_geoms])]
        self._set_compliant_solref()
        self._base_com_local = np.array(m.body_ipos[self._base])
        adr = [int(m.sensor_adr[m.sensor(f"{leg}_foot_contact").id]) for leg in geometry.LEG_NAMES]
        if adr != list(range(adr[0], adr[0] + 3 * geometry.N_LEGS, 3)):
            raise RuntimeError("the foot contact sensors must be consecutive")
        self._foot_sensor = slice(adr[0], adr[0] + 3 * geometry.N_LEGS)
        # the body contact sensors count what the contact loop counts where every contact's
        # include margin is 0 (no geom margin, gap or explicit pair)
        body_sensors = [i for i in range(m.nsensor)
                        if m.sensor(i).name.startswith("body_contact_")]
        exact = (not np.any(m.geom_margin) and not np.any(m.geom_gap) and m.npair == 0)
        self._body_contact_adr = ([int(m.sensor_adr[i]) for i in body_sensors]
                                  if exact and body_sensors else None)

    def _in_robot(self, body: int) -> bool:
        m = self.model
        while body != 0:
            if body == self._base:
                return True
            body = int(m.body_parentid[body])
        return False

    def _set_compliant_solref(self) -> None:
        """Each compliant (foam) box's solref from its stiffness, damping and this model's body
        masses (:func:`~hexapod_gym.backends.mujoco_terrain.compliant_solref`): its foot geom
        with the feet's mean 1 / body_invweight0, its link geom with the shanks' (the links
        that rest on block edges). Indexes the foot geoms, whose friction follows the feet's."""
        m = self.model
        shanks = [m.body(f"{leg}_tibia").id for leg in geometry.LEG_NAMES]
        foot_mass = 1.0 / float(np.mean(m.body_invweight0[self._foot_bodies, 0]))
        shank_mass = 1.0 / float(np.mean(m.body_invweight0[shanks, 0]))
        foot_geoms = []
        for k, body in compliant_compounds(self.terrain):
            for i in range(len(body.boxes)):
                for suffix, mass in ((COMPLIANT_FOOT_SUFFIX, foot_mass),
                                     (COMPLIANT_LINK_SUFFIX, shank_mass)):
                    g = m.geom(compliant_geom_name(k, i, suffix)).id
                    m.geom_solref[g] = compliant_solref(body.contact_stiffness_n_m,
                                                        body.contact_damping_n_s_m, mass)
                    if suffix == COMPLIANT_FOOT_SUFFIX:
                        foot_geoms.append(g)
        self._compliant_foot_geoms = np.array(foot_geoms, dtype=int)

    def _set_foot_friction(self, mu: float) -> None:
        self.model.geom_friction[self._foot_geoms, 0] = mu * self.terrain.friction
        # a foot-on-foam contact takes the foam geom's friction (priority): the same value
        self.model.geom_friction[self._compliant_foot_geoms, 0] = mu * self.terrain.friction

    def reset(self, seed: int | None = None) -> None:
        """Rebuild (or reuse) the model, stand the robot at the initial pose and let it settle."""
        if self._closed:
            raise RuntimeError("backend is closed")
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self._build_world()
        cfg, m, d = self.config, self.model, self._d
        feet = geometry.initial_foot_positions_body(cfg.initial_body_height_gait_m)
        q0 = inverse_kinematics(feet).joint_angles_rad.reshape(-1)
        self.initial_goal_ticks = radians_to_ticks(q0).goal_ticks
        d.qpos[self._qadr] = q0
        x0, y0 = cfg.initial_xy_m
        half = 0.5 * cfg.initial_yaw_rad
        fq = self._free_q
        d.qpos[fq:fq + 3] = (x0, y0, 1.0)
        d.qpos[fq + 3:fq + 7] = (math.cos(half), 0.0, 0.0, math.sin(half))
        mujoco.mj_kinematics(m, d)
        centres = d.site_xpos[self._foot_sites]
        gap = min(cz - FOOT_RADIUS_M - self.terrain.height_at(cx, cy) for cx, cy, cz in centres)
        d.qpos[fq + 2] -= gap - 1e-4
        mujoco.mj_forward(m, d)
        self._start_servos_and_settle()
        if self._group is not None:
            self._group._adopt(self)

    # ------------------------------------------------------------------ physics
    def _physics_step(self) -> None:
        """One physics step on this robot's own MjData (:meth:`_physics_steps` of 1)."""
        self._physics_steps(1)

    def _physics_steps(self, n: int) -> None:
        """``n`` physics steps on this robot's own MjData: :func:`physics_steps` (the kernels
        of the batch at N = 1) with ``mj_step`` as the engine step, in chunks of at most one
        control period (the size of the rows' noise buffers)."""
        chunk = max(1, self._substeps)
        while n > 0:
            k = min(n, chunk)
            physics_steps(self._st, self._rows, self._own_sim, k, self, self._e_qpos,
                          self._e_qvel, self._e_qfrc, self._e_frictionloss, self._e_site_xmat,
                          self._e_sensordata, (self,), self._own_engine_step)
            n -= k

    def _own_engine_step(self) -> None:
        if self._dynamic_terrain:
            self._built_terrain.update(self._time_s)
        mujoco.mj_step(self.model, self._d)

    def _contacts(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Active contacts: (geom pairs (n, 2), world force on geom 2 (n, 3) [N], normals (n, 3)).

        The contact frame's first row is the normal, pointing from geom 1 to geom 2; the
        solver's force in that frame (normal, tangent 1, tangent 2) acts on geom 2 (and its
        opposite on geom 1). Elliptic cones: efc_force holds those components directly;
        pyramidal ones go through mj_contactForce.
        """
        d = self.data
        n = d.ncon
        if n == 0:
            return np.empty((0, 2), int), np.empty((0, 3)), np.empty((0, 3))
        con = d.contact
        addr = con.efc_address[:n]
        active = addr >= 0
        geoms = con.geom[:n][active]
        frames = con.frame[:n][active].reshape(-1, 3, 3)
        if self.options.cone == "elliptic" and np.all(con.dim[:n][active] == 3):
            local = d.efc_force[addr[active][:, None] + np.arange(3)]
        else:
            local = np.empty((int(active.sum()), 3))
            buf = np.empty(6)
            for k, i in enumerate(np.flatnonzero(active)):
                mujoco.mj_contactForce(self.model, d, int(i), buf)
                local[k] = buf[:3]
        world = np.einsum("ki,kij->kj", local, frames)
        return geoms, world, frames[:, 0, :]

    def _foot_forces_world(self) -> np.ndarray:
        """Contact force of anything else on each foot sphere, world frame (6, 3) [N]: minus
        the foot contact sensors' net force (what the foot exerts), all of the foot's contacts
        summed (tests/backends/test_mujoco_backend.py checks it against the solver's
        per-contact forces)."""
        return np.negative(self._v_sensor)

    def _foot_forces_sensor_frame(self) -> np.ndarray:
        """Contact forces rotated into each foot's sensor frame (6, 3) [N]: R^T f.

        The contacts, their forces and the site frames are those mj_step solved at the step's
        start (MuJoCo integrates the positions after the solve); the frames turn by < 0.01 deg
        in one 2 ms step.
        """
        rot = self._v_site_xmat[self._foot_sites].reshape(-1, 3, 3)  # world-from-sensor
        # R^T (-s) per foot: -(s_x R[0, :] + s_y R[1, :] + s_z R[2, :])
        return np.negative(np.einsum("kji,kj->ki", rot, self._v_sensor))

    def _read_joint_states(self) -> tuple[np.ndarray, np.ndarray]:
        return self._v_qpos[self._qadr].copy(), self._v_qvel[self._dofs].copy()

    def _sample_imu(self) -> None:
        fv = self._free_v
        quat = np.array(self._v_qpos[self._free_q + 3:self._free_q + 7])
        rate_body = np.array(self._v_qvel[fv + 3:fv + 6])  # a free joint's angular velocity is local
        q, w = self._imu_model.measure(quat, rate_body)
        self._imu_reading = ImuReading(q, w, self._time_s)
        self._imu_built = int(self._st.imu_count[self._r])

    def read_imu(self) -> ImuReading:
        """The latest IMU sample: this backend's own (stepped alone), or the one the batch's
        :func:`hexapod_gym.core.imu.imu_sample` left in the row, made a reading on first
        read."""
        st, r = self._st, self._r
        if self._imu_built != st.imu_count[r]:
            self._imu_reading = ImuReading(st.imu_quat[r].copy(), st.imu_rate[r].copy(),
                                           float(st.imu_stamp[r]))
            self._imu_built = int(st.imu_count[r])
        return self._ahrs_reading(self._imu_reading)

    # ------------------------------------------------------------------ servo interface

    def true_motor_torques_nm(self) -> np.ndarray:
        """Torque [N m] (18,) the last physics step applied to the joints (joint direction),
        as :meth:`SimBackend.true_motor_torques_nm` (sim only). With ``back_emf="implicit"``
        the back-EMF that MuJoCo applied as joint damping is added back at the step's start
        speed (``- speed_damping qd``), so the two modes report the same motor torque."""
        if self._implicit_back_emf:
            return self._forces_buf - self._speed_damping * self._qd
        return self._forces_buf.copy()

    def step(self) -> None:
        if self._closed:
            raise RuntimeError("backend is closed")
        if self._group is not None:
            self._group.step([self._group.robots.index(self)])
            return
        self._activate_due_goals()
        self._physics_steps(self._substeps)
        if self.diverged:
            raise RuntimeError(f"the MuJoCo simulation diverged at t = {self._time_s:.3f} s "
                               f"(physics_hz={self.config.physics_hz:g}); MuJoCo reset it")

    @property
    def diverged(self) -> bool:
        """Whether MuJoCo found unstable accelerations (and reset the state) since the reset."""
        return self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0



    def close(self) -> None:
        if not self._closed:
            self._closed = True
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None

    # ------------------------------------------------------------------ ground truth
    def true_joint_angles_rad(self) -> np.ndarray:
        return np.array(self._q)

    def true_base_pose(self) -> tuple[np.ndarray, np.ndarray]:
        fq = self._free_q
        return np.array(self._v_qpos[fq:fq + 3]), np.array(self._v_qpos[fq + 3:fq + 7])

    def true_body_state(self) -> tuple[np.ndarray, float, float, float]:
        fq = self._free_q
        pos = np.array(self._v_qpos[fq:fq + 3])
        w, x, y, z = (float(v) for v in self._v_qpos[fq + 3:fq + 7])
        roll, pitch, yaw = rpy_from_wxyz(w, x, y, z)
        return pos, roll, pitch, yaw

    def true_base_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Linear velocity of the body's centre of mass [m/s] and angular velocity [rad/s],
        world frame (the free joint's are the {B} origin's, world, and body-local)."""
        fv, qvel = self._free_v, self._v_qvel
        rot = self._v_xmat[self._base].reshape(3, 3)
        ang = rot @ qvel[fv + 3:fv + 6]
        lin = np.array(qvel[fv:fv + 3]) + np.cross(ang, rot @ self._base_com_local)
        return lin, ang

    def link_masses_kg(self) -> dict[str, float]:
        """Mass [kg] of the body (``base_link``, payload included) and every link, by name."""
        m = self.model
        return {m.body(b).name: float(m.body_mass[b]) for b in range(m.nbody)
                if self._in_robot(b)}

    def true_foot_forces_world_n(self) -> np.ndarray:
        return self._foot_forces_world()

    def true_sensor_axes_world(self) -> np.ndarray:
        return np.array(self._v_site_xmat[self._foot_sites].reshape(-1, 3, 3)[:, :, 2])

    def body_contacts(self) -> int:
        """Number of active contacts between the body and anything not the robot (sim only).

        From the body contact sensors (:func:`body_contact_sensors_mjcf`) of the last physics
        step, read from the engine's arrays (a batched robot's simulation is not copied out):
        per terrain body the slots whose contact distance is below 0, the contacts with
        ``efc_address >= 0``; more contacts than the slots, or a model with contact margins,
        count from the contact list (:meth:`_body_contacts_loop`)."""
        adrs = self._body_contact_adr
        if adrs is None:
            return self._body_contacts_loop()
        sd = self._v_sensordata
        count = 0
        for adr in adrs:
            found = sd[adr]
            if found:
                n = int(found)
                if n > BODY_CONTACT_SLOTS:
                    return self._body_contacts_loop()
                for j in range(n):
                    count += sd[adr + 2 * j + 1] < 0.0
        return int(count)

    def _body_contacts_loop(self) -> int:
        """:meth:`body_contacts` from the contact list: contacts with a constraint
        (``efc_address >= 0``) between a body geom (class 2) and one not of the robot (-1).

        A plain loop: over the handful of contacts it is faster than numpy's per-call cost
        (timings: docs/results.md, "Which engine")."""
        d = self.data
        n = d.ncon
        if n == 0:
            return 0
        con = d.contact
        cls = self._geom_class_list
        count = 0
        for (g0, g1), adr in zip(con.geom[:n].tolist(), con.efc_address[:n].tolist()):
            if adr >= 0:
                c0, c1 = cls[g0], cls[g1]
                count += (c0 == 2 and c1 == -1) or (c1 == 2 and c0 == -1)
        return count

    def leg_contact_loads_n(self) -> tuple[float, float, float]:
        """(feet, other leg links, body) vertical contact force from the terrain [N]."""
        geoms, world, normals = self._contacts()
        out = [0.0, 0.0, 0.0]
        if len(geoms):
            cls = self._geom_class
            c0, c1 = cls[geoms[:, 0]], cls[geoms[:, 1]]
            normal_force = np.einsum("kj,kj->k", world, normals)  # along n, on geom 2
            fz = normal_force * normals[:, 2]
            for k in range(len(geoms)):
                if c1[k] >= 0 and c0[k] == -1:
                    out[c1[k]] += float(fz[k])
                elif c0[k] >= 0 and c1[k] == -1:
                    out[c0[k]] -= float(fz[k])
        return out[0], out[1], out[2]

    # ------------------------------------------------------------------ rendering
    def camera_rgb(self, target_xyz, distance_m: float, yaw_deg: float, pitch_deg: float,
                   width_px: int, height_px: int) -> np.ndarray:
        """RGB image (height_px, width_px, 3) uint8 from MuJoCo's renderer (needs an OpenGL
        context: MUJOCO_GL=egl or osmesa headless). The camera orbits ``target_xyz`` [m]:
        azimuth = PyBullet yaw - 90 deg, elevation = pitch."""
        if self._renderer is None or (self._renderer.height, self._renderer.width) != (
                height_px, width_px):
            if self._renderer is not None:
                self._renderer.close()
            try:
                self._renderer = mujoco.Renderer(self.model, height_px, width_px)
            except Exception as exc:  # no GL context on this machine
                raise RuntimeError(f"MuJoCo rendering needs OpenGL (set MUJOCO_GL=egl or "
                                   f"osmesa): {exc}") from exc
        cam = mujoco.MjvCamera()
        cam.lookat[:] = target_xyz
        cam.distance, cam.azimuth, cam.elevation = distance_m, yaw_deg - 90.0, pitch_deg
        self._renderer.update_scene(self.data, cam)
        return self._renderer.render().copy()

    def follow_camera(self, target_xyz, distance_m: float, yaw_deg: float,
                      pitch_deg: float) -> None:
        """No GUI window in this backend: nothing to point (a no-op, like PyBullet DIRECT)."""


def physics_steps(st: ServoRows, rows: np.ndarray, sims: np.ndarray, nsteps: int,
                  first: MujocoBackend, qpos: np.ndarray, qvel: np.ndarray, qfrc: np.ndarray,
                  frictionloss: np.ndarray, site_xmat: np.ndarray, sensordata: np.ndarray,
                  robots: Sequence[MujocoBackend], engine_step: Callable[[], None]) -> None:
    """``nsteps`` (<= the rows' noise buffers, one control period) physics steps of the robots
    on state rows ``rows`` (R,) of ``st``, simulations ``sims`` (R,) of the engine arrays
    (N, ...) ``qpos`` ... ``sensordata`` (one MjData's viewed as N = 1, or a batch's), with the
    same model layout as ``first``; ``robots[k]`` owns row k's noise generator.

    The period's DAQ and IMU noise is one standard-normal draw of each robot's generator, in
    the order of the per-step draws (:func:`~hexapod_gym.core.imu.noise_counts`,
    :func:`~hexapod_gym.core.imu.scatter_noise`). Each step: the servo kernel on the present
    joint state (torques into ``qfrc``), ``engine_step()`` (``mj_step`` or ``Batch.step``, and
    whatever must precede it), then the step's sensor kernels: DAQ, present positions, IMU.
    """
    if noise_counts(rows, st.step_count, nsteps, st.imu_every, st.daq_std, st.orient_std,
                    st.rate_std, st.normal_count):
        counts = st.normal_count
        for k in np.flatnonzero(counts[rows] > 0).tolist():
            r = int(rows[k])
            robots[k]._rng.standard_normal(out=st.normals[r, :counts[r]])
        scatter_noise(rows, st.step_count, nsteps, st.imu_every, st.daq_std, st.orient_std,
                      st.rate_std, st.normals, st.noise, st.orient_noise, st.rate_noise)
    drive = st.drive_args(rows, sims, qpos, qvel, first._qadr, first._dofs, first._offset,
                          first._sign, first._sign_tpr, qfrc, frictionloss)
    daq = (site_xmat, first._foot_sites, sensordata, first._foot_sensor.start, st.noise,
           st.noise_on, st.daq_alpha, st.daq_raw, st.daq_filtered)
    present = (rows, st.step_count, st.pp_every, st.ticks, st.present)
    imu = (qpos, qvel, first._free_q, first._free_v, st.step_count, st.imu_every, st.dt,
           st.orient_std, st.rate_std, st.orient_bias, st.rate_bias, st.orient_noise,
           st.rate_noise, st.imu_quat, st.imu_rate, st.imu_stamp, st.imu_count)
    step_count = st.step_count
    for substep in range(nsteps):
        servo_drive(*drive)
        engine_step()
        step_count[rows] += 1
        daq_sample(rows, sims, substep, *daq)
        sample_present(*present)
        imu_sample(rows, sims, substep, *imu)
