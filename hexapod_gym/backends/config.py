"""The simulated PhantomX's configuration, engine-neutral: :class:`SimConfig` (rates, the
AX-12A, sensors, latency, the physics options both engines read) and its constants.

No engine here: importing this module loads neither PyBullet nor MuJoCo, so the env, the
experiments and the controller's users can build configurations without one
(:mod:`hexapod_gym.backends.sim` is PyBullet's backend, :mod:`hexapod_gym.backends.
mujoco_backend` MuJoCo's).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hexapod_gym.backends.sensors import FootForceParams, ImuParams
from hexapod_gym.robot import ax12, geometry

__all__ = ["BACK_EMF_MODES", "GRAVITY_M_S2", "IDENTIFIED_FORCE_LOOP", "METRICS_ATTITUDES",
           "ForceLoopCalibration", "SimConfig"]

#: Standard gravity [m/s^2].
GRAVITY_M_S2 = 9.81

#: Values of :attr:`SimConfig.back_emf`: the motors' speed term in the explicit torque, or as
#: the engine's implicitly integrated joint damping (MuJoCo).
BACK_EMF_MODES = ("explicit", "implicit")
#: Sources of the attitude the metrics read (:attr:`SimConfig.metrics_attitude`).
METRICS_ATTITUDES = ("true", "imu")


@dataclass(frozen=True)
class ForceLoopCalibration:
    """How much stronger or weaker the dissertation's single-leg force loops acted on its robot
    than their tables' gains act on this simulator's plant, as scales of those gains [-]:
    ``<mode>_k_p`` / ``<mode>_k_i`` multiply Table 6.2's (standing) or Table 7.2's (walking)
    K_P / K_I (:func:`hexapod_gym.control.params.scale_force_loop`, whose
    ``FORCE_LOOP_GAINS`` are these fields).

    It is a property of the simulator against the robot, not of the controller: the plant
    identification (issue 29, ``docs/reports/identify_plant/README.md``) finds the robot's step
    responses (rise 0.9 / 0.5 / 0.5 s, no or little overshoot, §6.3.1) only with the
    proportional path weaker and the integrators stronger than the tables' on the simulated
    servos, a difference no plant knob searched so far (latency, compliance, friction, torque
    limit, foam, zero errors) gives. So every simulated front end - the scenarios
    (:func:`hexapod_gym.episode.experiments.plan`) and the env (``envs.plan``, backends
    ``sim`` and ``mujoco``) - builds its controller through
    :func:`hexapod_gym.episode.experiments.calibrated_params`, and the robot's stack
    (``real``, ``emulated``) never does: the robot runs the tables' gains. A field left out is
    1 (that gain as the table gives it, bit for bit); :data:`IDENTIFIED_FORCE_LOOP` is the
    simulator's default. A plant-identification knob (``force_loop__<field>``).
    """

    standing_k_p: float = 1.0
    standing_k_i: float = 1.0
    walking_k_p: float = 1.0
    walking_k_i: float = 1.0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not np.isfinite(value) or value <= 0:
                raise ValueError(f"force_loop.{name} must be a finite scale > 0, got {value!r}")

    def scales(self) -> dict[str, float]:
        """The scales that are not 1, by name (empty: the tables' gains)."""
        return {k: float(v) for k, v in self.__dict__.items() if v != 1.0}


#: The simulator's force-loop calibration (``SimConfig.force_loop``'s default), identified in
#: session 19 of issue 29 (``docs/reports/identify_plant/README.md``): Table 6.2's standing
#: K_P x0.2 and K_I x1.35 are the pair of the full-form grids (``studies/standing_gain_scales.py
#: --full``, both engines) that gives the robot's step responses - rise within 1.3x of 0.9 /
#: 0.5 / 0.5 s, overshoot <= 5 % (§6.3.1) - with the height step's worst steady-state error
#: within the 2 mm criterion in PyBullet and MuJoCo alike; with it the reproduction report
#: passes 19 of 19 criteria and the held-out figures' distance falls from 1.296 to 0.391
#: (``studies/force_loop_plants.py --only-extra``). The walking loop's scales stay 1: no
#: walking scale moved the walking figures (``force_loop_plants.py --walking-grid``).
IDENTIFIED_FORCE_LOOP = ForceLoopCalibration(standing_k_p=0.2, standing_k_i=1.35)


@dataclass(frozen=True)
class SimConfig:
    """Configuration of :class:`SimBackend`. All rates in Hz, times in s."""

    #: Physics rate [Hz]. 500 Hz agrees with 4 kHz to 0.02 mm, 0.003 deg and 0.04 N on the
    #: tripod-shuffle study of ``python -m hexapod_gym.tools.converge``; 200 Hz diverges, and
    #: 400 Hz passes the shuffle but tips every Table E.1 walk in both engines: the explicit
    #: back-EMF damper's step limit is 2.4-3.0 ms (``docs/reports/converge/back_emf.md``).
    physics_hz: float = 500.0
    #: Constraint-solver iterations per physics step. 20 agrees with PyBullet's default 50 to
    #: 0.014 mm, 0.003 deg and 0.02 N on the convergence study's shuffle, and is faster.
    solver_iterations: int = 20
    #: Control period [s] that :meth:`SimBackend.step` advances (100 Hz servo loop, §4.3.2.1).
    control_period_s: float = 0.01
    #: Present-position sampling rate [Hz] (USB2AX SYNC_READ at 100 Hz, §4.3.2.1).
    present_position_hz: float = 100.0
    actuator: ax12.AX12AParams = field(default_factory=ax12.AX12AParams)
    foot_force: FootForceParams = field(default_factory=FootForceParams)
    imu: ImuParams = field(default_factory=ImuParams)
    #: Lateral friction of the rubber foot (PyBullet multiplies it with the ground's). Estimate.
    foot_friction: float = 1.0
    #: Goal positions take effect this many control periods after they are written.
    command_latency_steps: int = 0
    #: Time the robot stands on its initial goal before the clock starts at 0 [s].
    settle_s: float = 0.5
    #: Gait body height of the initial stance [m] (Appendix C standing value 0.042).
    initial_body_height_gait_m: float = geometry.STANDING_BODY_HEIGHT_M
    #: Initial (x, y) of {B} in the world [m] and yaw [rad].
    initial_xy_m: tuple[float, float] = (0.0, 0.0)
    initial_yaw_rad: float = 0.0
    #: Open a PyBullet GUI window instead of DIRECT.
    gui: bool = False
    #: Scale of the links' masses and inertias (domain randomisation; 1.0 = the URDF). A float
    #: scales every link; a tuple gives one factor per PyBullet link, the body first, then links
    #: 0..23 (``<leg>_coxa, _femur, _tibia, _foot`` for RR..LF). The inertia is scaled with the
    #: mass (a uniformly denser link; it includes the servo armature folded into the links).
    link_mass_scale: float | tuple[float, ...] = 1.0
    #: Extra mass rigidly fixed at the body's centre of mass [kg] (a point mass: the body's
    #: inertia is unchanged). Domain randomisation; 0 = none.
    payload_kg: float = 0.0
    #: How the gear train's Coulomb friction (``actuator.coulomb_friction_nm``, plus
    #: ``load_friction_ratio`` x |motor torque|) acts. "constraint" (the default): PyBullet
    #: velocity motors with target 0 and the friction as their force bound, an implicit
    #: constraint solved with the contacts, which holds a joint still under smaller torques
    #: (stiction) but costs the solver more than torque control alone (docs/results.md,
    #: "Performance"). "explicit": a regularised Coulomb torque -F_c clip(omega /
    #: explicit_friction_speed_rad_s, -1, 1) added to the motor torque each physics step, the
    #: motors off: no true stiction (below that speed it is a viscous damper), cheaper physics. A speed option; it changes the trajectories.
    gear_friction: str = "constraint"
    #: Joint speed at which the explicit friction reaches F_c [rad/s]. Estimate: F_c / 0.15 =
    #: 0.2 N m s/rad, below the back-EMF damping (0.24 N m s/rad at 11.1 V, ax12
    #: speed_damping) that the same explicit 2 ms step already integrates stably.
    explicit_friction_speed_rad_s: float = 0.15
    #: How the AX-12A's speed term (``actuator.speed_damping``: back-EMF, 0.24 N m s/rad at
    #: 11.1 V from the e-manual's stall torque over no-load speed, plus the viscous friction)
    #: acts. "explicit" (the default): part of the torque written each physics step, at the
    #: step's start speed. "implicit" (MuJoCo only): left out of that torque and set as the
    #: joints' ``dof_damping``, which MuJoCo's Euler integrator integrates implicitly
    #: (``(M + h B) dv = h f``); the energy count still includes it. PyBullet refuses it: its
    #: joint damping is an explicit torque too (``docs/reports/converge/back_emf.md``). A speed
    #: option for coarser physics steps; it changes the trajectories.
    back_emf: str = "explicit"
    #: The attitude the episode's metrics, reward and fall test read: "true" (the default:
    #: the simulator's ground truth, as the dissertation's figures were measured, by its Vicon
    #: motion capture: §6.2.4, §7.3) or "imu" (the IMU's reported attitude, with noise, bias
    #: and the AHRS's tilt error, ``imu.accel_tilt_time_constant_s``: what a robot without
    #: motion capture can measure). Position, contacts and energy stay the simulator's. What
    #: the controller reads is the IMU either way.
    metrics_attitude: str = "true"
    #: Standard deviation of each servo's zero error [ticks]: the angle between where the
    #: servo's potentiometer reads its centre and where the kinematic model puts the joint's
    #: zero (horn spline, bracket and link assembly, potentiometer linearity), one fixed error
    #: per servo drawn from ``servo_zero_error_seed``. The servo holds and reports the joint
    #: ``error`` ticks off what the IK and the forward kinematics assume, as on a robot whose
    #: servos were never calibrated. The dissertation names such errors ("errors between the
    #: commanded and actual servo positions", §7.4.1; "errors in the kinematic model", §6.3.1.1)
    #: but not their size: 0 (an exact robot) by default, a plant-identification knob and a
    #: domain-randomisation term.
    servo_zero_error_std_ticks: float = 0.0
    #: Seed of the 18 zero errors: one seed is one robot's assembly (independent of the
    #: backend's seed, which draws the sensor noise of each run).
    servo_zero_error_seed: int = 0
    #: The force loops' gain scales of the simulated runs' controllers
    #: (:class:`ForceLoopCalibration`): the one controller-side term of the plant, read by the
    #: simulated front ends, not by the engines.
    force_loop: ForceLoopCalibration = IDENTIFIED_FORCE_LOOP

    def __post_init__(self) -> None:
        ratio = self.control_period_s * self.physics_hz
        if self.physics_hz <= 0 or abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(
                f"control_period_s ({self.control_period_s}) must be a whole number of physics "
                f"steps at physics_hz={self.physics_hz}"
            )
        if self.present_position_hz <= 0 or self.imu.rate_hz <= 0:
            raise ValueError("sensor rates must be positive")
        if self.command_latency_steps < 0:
            raise ValueError("command_latency_steps must be >= 0")
        scales = np.atleast_1d(np.asarray(self.link_mass_scale, dtype=float))
        if scales.ndim != 1 or not np.all(np.isfinite(scales)) or np.any(scales <= 0):
            raise ValueError(f"link_mass_scale must be positive and finite, got {self.link_mass_scale}")
        if not (np.isfinite(self.payload_kg) and self.payload_kg >= 0):
            raise ValueError(f"payload_kg must be finite and >= 0, got {self.payload_kg}")
        if self.gear_friction not in ("constraint", "explicit"):
            raise ValueError(f"gear_friction must be 'constraint' or 'explicit', "
                             f"got {self.gear_friction!r}")
        if not self.explicit_friction_speed_rad_s > 0:
            raise ValueError("explicit_friction_speed_rad_s must be > 0")
        if self.back_emf not in BACK_EMF_MODES:
            raise ValueError(f"back_emf must be one of {BACK_EMF_MODES}, got {self.back_emf!r}")
        if self.metrics_attitude not in METRICS_ATTITUDES:
            raise ValueError(f"metrics_attitude must be one of {METRICS_ATTITUDES}, got "
                             f"{self.metrics_attitude!r}")
        if not (np.isfinite(self.servo_zero_error_std_ticks)
                and 0 <= self.servo_zero_error_std_ticks <= ax12.MAX_ZERO_ERROR_STD_TICKS):
            raise ValueError(f"servo_zero_error_std_ticks must lie in [0, "
                             f"{ax12.MAX_ZERO_ERROR_STD_TICKS}], got "
                             f"{self.servo_zero_error_std_ticks}")
        if isinstance(self.servo_zero_error_seed, bool) or not isinstance(
                self.servo_zero_error_seed, (int, np.integer)) or self.servo_zero_error_seed < 0:
            raise ValueError(f"servo_zero_error_seed must be an integer >= 0, got "
                             f"{self.servo_zero_error_seed!r}")
        if not isinstance(self.force_loop, ForceLoopCalibration):
            raise TypeError(f"force_loop must be a ForceLoopCalibration, got "
                            f"{type(self.force_loop).__name__}")

    def servo_zero_errors_ticks(self) -> np.ndarray:
        """(18,) each servo's zero error [ticks] (:attr:`servo_zero_error_std_ticks`), in servo
        order; zeros when the standard deviation is 0."""
        if self.servo_zero_error_std_ticks == 0:
            return np.zeros(geometry.N_SERVOS)
        rng = np.random.default_rng(int(self.servo_zero_error_seed))
        return self.servo_zero_error_std_ticks * rng.standard_normal(geometry.N_SERVOS)

    def noiseless(self) -> SimConfig:
        """The same configuration with all sensor noise and bias switched off."""
        return replace(
            self,
            foot_force=replace(self.foot_force, noise_std_n=0.0, bias_std_n=0.0),
            imu=replace(
                self.imu,
                orientation_noise_std_rad=0.0,
                orientation_bias_std_rad=0.0,
                rate_noise_std_rad_s=0.0,
                rate_bias_std_rad_s=0.0,
            ),
        )
