"""Parameter sets of the classical posture controller (Tikam 2018, Chapters 6-7).

Two sets are provided, each a tree of frozen dataclasses so that every field can be
overridden with :func:`dataclasses.replace` (use :func:`replace_nested` for a nested field):

* :func:`standing_params` - the Standing Posture Controller of Chapter 6 (Tables 6.1-6.3,
  Appendix C gait settings 0.042 / 0.038 m).
* :func:`walking_params` - the Walking Posture Controller of Chapter 7 (Tables 7.1-7.4,
  Appendix C walking gait settings 0.072 / 0.075 m, saturation of §7.3.2).

Every value below names its source. All values were checked against the dissertation text
(not only the SPEC summary table); they agree with SPEC §3. Points worth knowing:

* Eq 6.48 and eq 7.21 print the proportional part as ``P = -K_I e_f``; the control laws
  (eq 6.37, 6.42, 7.11) and Tables 6.2/7.2 (K_P in m/N) say ``-K_P e_f``. We follow the
  control law (see :mod:`hexapod_gym.control.leg_force`).
* Table 7.1 prints the unit of N_f as "rad"; N_f is dimensionless (eq 6.8). Its f_c column
  (39.79 Hz, 42.97 Hz) is reproduced by eq 7.25 from K, C and N_f.
* The force setpoint and tracking error limits (Table 7.3) were introduced for walking only
  (§7.2.4.3); the standing set leaves them unlimited (``inf``), as Chapter 6 did.
* Height calculation: standing uses all six feet (eq 6.1), walking only the feet in contact
  (eq 7.1, contact = sensor z force > 0.5 N, §7.2.1).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from hexapod_gym.robot import geometry

#: The two controller variants of the dissertation.
Mode = Literal["standing", "walking"]
#: Foot force distribution methods: "dissertation" (eq 6.35 / eq 7.2 with the §7.2.3.2 cases,
#: the default) or "general" (any support set, limits inside the solution, §8.3.3; see
#: :func:`hexapod_gym.control.force_distribution.general_distribution`).
DISTRIBUTION_METHODS = ("dissertation", "general")
#: Gaits of the gait engine: the hexapod_ros tripod (the dissertation's, TripodGait) and the
#: phase gaits of §8.3.1 (PhaseGait, :data:`PHASE_GAITS`).
GAITS = ("tripod", "ripple", "wave", "tetrapod")


@dataclass(frozen=True)
class AxisGains:
    """Gains of one decoupled VMC PD law (eq 6.14, 6.29).

    stiffness: K_X, proportional gain [N/m for height, N·m/rad for roll/pitch].
    damping: C_X, derivative gain [N·s/m, N·m·s/rad].
    filter_n: N_f,X, derivative filter parameter [-]; filter time constant
        tau_c = T_d / N_f with T_d = C/K (eq 6.9, 7.22).
    """

    stiffness: float
    damping: float
    filter_n: float

    def __post_init__(self) -> None:
        if not (self.stiffness > 0 and math.isfinite(self.stiffness)):
            raise ValueError(f"VMC stiffness must be finite and > 0, got {self.stiffness}")
        if not (self.damping >= 0 and math.isfinite(self.damping)):
            raise ValueError(f"VMC damping must be finite and >= 0, got {self.damping}")
        if not (self.filter_n > 0 and math.isfinite(self.filter_n)):
            raise ValueError(f"VMC filter N_f must be finite and > 0, got {self.filter_n}")

    @property
    def derivative_time_s(self) -> float:
        """T_d = C/K [s] (eq 6.8)."""
        return self.damping / self.stiffness

    @property
    def filter_cutoff_hz(self) -> float:
        """f_c = K N_f / (2 pi C) [Hz] (eq 7.25); inf when C = 0."""
        if self.damping == 0:
            return math.inf
        return self.stiffness * self.filter_n / (2.0 * math.pi * self.damping)


@dataclass(frozen=True)
class VmcParams:
    """Virtual model controller (§6.1.2).

    height, roll, pitch: per-axis gains (Table 6.1 / Table 7.1).
    static_force_n: f_s, gravity feedforward on the height law [N] (§6.1.2.1: 20.9 N).
    period_s: VMC update period and the fixed Δt used in eq 6.29 [s] (§6.1.2.2: 20 Hz).
    integral_gains: K_I of an integral term per axis (height [N/(m s)], roll, pitch
        [N m/(rad s)]) - §8.3.3 suggests "the addition of an integral term in the VMC
        strategy"; not in the dissertation's controller: (0, 0, 0) = off (default).
    integral_limits: bound of each axis' integral term [N, N m, N m] (anti-windup).
    """

    height: AxisGains
    roll: AxisGains
    pitch: AxisGains
    static_force_n: float = 20.9
    period_s: float = 0.05
    integral_gains: tuple[float, float, float] = (0.0, 0.0, 0.0)
    integral_limits: tuple[float, float, float] = (10.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        if not (self.period_s > 0 and math.isfinite(self.period_s)):
            raise ValueError(f"VMC period must be > 0, got {self.period_s}")
        for name in ("integral_gains", "integral_limits"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 3 or not all(x >= 0 and math.isfinite(x) for x in v):
                raise ValueError(f"VMC {name} must be 3 finite values >= 0, got "
                                 f"{getattr(self, name)!r}")
            object.__setattr__(self, name, v)


@dataclass(frozen=True)
class LegForceParams:
    """Single leg force controller (§6.1.4, §7.2.4).

    k_p: K_P, proportional gain [m/N] (Table 6.2 / 7.2).
    k_i: K_I, integral gain [m/(N·s)] (Table 6.2 / 7.2).
    k_c: K_C, compliance gain [1/s], switched on in swing (Table 7.2; 0 = standing, unused).
    tracking_time_s: T_t, anti-windup tracking time constant [s] (Table 6.2 / 7.2).
    z_upper_m, z_lower_m: saturation of the foot z adjustment [m]. Standing: limits on Δz
        itself (±0.05 m, §6.1.4.1). Walking: limits on the adjusted reference z_r relative to
        the nominal standing foot z (+0.08 / -0.02 m, §7.3.2). ``z_lower_m`` is negative.
    tracking_error_limit_m: bound on |e_s| (Table 7.3: 0.015 m; inf for standing).
    k_p_swing, k_i_swing: walking only: K_P [m/N] and K_I [m/(N s)] while a leg is in swing
        (stance/swing gain scheduling, §8.3.3: "change the parameter values when switching
        between stance and swing phases"; not in the dissertation's controller); None = the
        stance values k_p, k_i (default).
    """

    k_p: float
    k_i: float
    k_c: float
    tracking_time_s: float
    z_upper_m: float
    z_lower_m: float
    tracking_error_limit_m: float = math.inf
    k_p_swing: float | None = None
    k_i_swing: float | None = None

    def __post_init__(self) -> None:
        for name in ("k_p", "k_i", "k_c", "k_p_swing", "k_i_swing"):
            v = getattr(self, name)
            if v is None and name.endswith("_swing"):
                continue
            if not (v >= 0 and math.isfinite(v)):
                raise ValueError(f"leg force {name} must be finite and >= 0, got {v}")
        if not (self.tracking_time_s > 0):
            raise ValueError(f"T_t must be > 0, got {self.tracking_time_s}")
        if not (self.z_lower_m <= 0 <= self.z_upper_m):
            raise ValueError(
                f"saturation must satisfy z_lower <= 0 <= z_upper, got "
                f"[{self.z_lower_m}, {self.z_upper_m}]"
            )
        if not (self.tracking_error_limit_m > 0):
            raise ValueError(f"tracking error limit must be > 0, got {self.tracking_error_limit_m}")


@dataclass(frozen=True)
class DistributionParams:
    """Foot force distribution (§6.1.3, §7.2.3).

    setpoint_min_n, setpoint_max_n: force setpoint limits [N] (Table 7.3: -5 / 45 N; the
        standing controller had none, ±inf).
    stance_threshold_m: a leg is in stance when its gait z command is below the nominal
        z + this threshold [m] (§7.2.3.1: 0.001 m).
    method: "dissertation" (default: eq 6.35 standing, eq 7.2 / the §7.2.3.2 cases walking,
        then clipped to the limits) or "general" (§8.3.3 recommendation: any support set of
        the stance legs, the limits inside the solution; not in the dissertation).
    force_priority: "general" only: weight of the F_z residual [1/N] against the moment
        residuals [1/(N m)] x lever_ref_m when the wrench cannot be realised (F_z first).
    lever_ref_m: "general" only: lever [m] that makes a moment residual comparable to a
        force residual (0.1 m ~ half the walking stance width, Appendix C geometry).
    """

    setpoint_min_n: float = -math.inf
    setpoint_max_n: float = math.inf
    stance_threshold_m: float = 0.001
    method: str = "dissertation"
    force_priority: float = 1000.0
    lever_ref_m: float = 0.1

    def __post_init__(self) -> None:
        if not self.setpoint_min_n < self.setpoint_max_n:
            raise ValueError("setpoint_min_n must be < setpoint_max_n")
        if self.method not in DISTRIBUTION_METHODS:
            raise ValueError(f"distribution method must be one of {DISTRIBUTION_METHODS}, "
                             f"got {self.method!r}")
        if not (self.force_priority > 0 and math.isfinite(self.force_priority)):
            raise ValueError(f"force_priority must be finite and > 0, got {self.force_priority}")
        if not (self.lever_ref_m > 0 and math.isfinite(self.lever_ref_m)):
            raise ValueError(f"lever_ref_m must be finite and > 0, got {self.lever_ref_m}")


@dataclass(frozen=True)
class PostureCalcParams:
    """Posture calculation (§5.2, §7.2.1).

    contact_threshold_n: a foot is in contact when its sensor z force exceeds this [N]
        (§7.2.1: 0.5 N).
    height_from_contact_feet: True = eq 7.1 (mean over contact feet); False = eq 6.1 (all six
        feet, the standing simplification of §6.1.1).
    """

    contact_threshold_n: float = 0.5
    height_from_contact_feet: bool = True


@dataclass(frozen=True)
class Setpoints:
    """Posture setpoints h_d [m], phi_d [rad], theta_d [rad] (Table 6.3 / Table 7.4)."""

    height_m: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ("height_m", "roll_rad", "pitch_rad"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"setpoint {name} must be finite, got {v}")


@dataclass(frozen=True)
class GaitParams:
    """hexapod_ros sinusoidal tripod gait (gait.cpp, ``reference/platform.md``).

    body_height_m: STANDING_BODY_HEIGHT [m] (Appendix C: 0.042 standing, 0.072 walking).
    leg_lift_m: LEG_LIFT_HEIGHT [m] (Appendix C: 0.038 standing, 0.075 walking).
    cycle_length: CYCLE_LENGTH N, gait iterations per half cycle (phantomX.yaml: 50).
    iteration_period_s: time of one gait iteration [s]. hexapod_ros advances one iteration per
        main-loop pass, whose rate varied (§6.1.4.2: 15-20 ms while walking). §7.4.2: at full
        speed the leg phases changed about every 0.8 s, so 0.8 s / 50 = 0.016 s.
    velocity_division_s: VELOCITY_DIVISION, command to per-iteration displacement [s]
        (phantomX.yaml: 0.033).
    smoothing: low-pass weight of the new command per iteration (gait.cpp: 0.05).
    travel_threshold_m: |smoothed amplitude| above which the gait travels (gait.cpp: 1 mm).
    travel_threshold_rad: same for yaw (gait.cpp: 0.25 deg).
    full_speed_m_s: MAX_METERS_PER_SEC (phantomX.yaml: 0.082), the "full speed" of §7.3.2.
    gait: "tripod" (default, the dissertation's hexapod_ros tripod, TripodGait) or a phase
        gait of §8.3.1 - "ripple", "wave", "tetrapod" (PhaseGait, not in the dissertation).
    duty_factor: phase gaits: fraction of the cycle each leg is in stance; None = the gait's
        own (:data:`hexapod_gym.control.gait.PHASE_GAITS`: ripple/tetrapod 2/3, wave 5/6).
    phase_offsets: phase gaits: (6,) cycle phase [0, 1) at which each leg's swing starts,
        leg order RR, RM, RF, LR, LM, LF; None = the gait's own.
    swing_period_s: phase gaits: duration of one swing [s]; None = the gait's own.
    max_stride_amplitude_m: phase gaits: bound of the stride amplitude (half the stroke) [m]
        (the tripod at full speed uses 0.043 m); a command asking more walks slower.
    """

    body_height_m: float
    leg_lift_m: float
    cycle_length: int = 50
    iteration_period_s: float = 0.016
    velocity_division_s: float = 0.033
    smoothing: float = 0.05
    travel_threshold_m: float = 0.001
    travel_threshold_rad: float = math.radians(0.25)
    full_speed_m_s: float = 0.082
    gait: str = "tripod"
    duty_factor: float | None = None
    phase_offsets: tuple[float, ...] | None = None
    swing_period_s: float | None = None
    max_stride_amplitude_m: float = 0.06

    def __post_init__(self) -> None:
        if self.gait not in GAITS:
            raise ValueError(f"gait must be one of {GAITS}, got {self.gait!r}")
        if self.duty_factor is not None and not 0.5 <= self.duty_factor < 1:
            raise ValueError(f"duty_factor must be in [0.5, 1), got {self.duty_factor}")
        if self.phase_offsets is not None:
            offs = tuple(float(v) for v in self.phase_offsets)
            if len(offs) != geometry.N_LEGS or not all(0 <= v < 1 for v in offs):
                raise ValueError(f"phase_offsets must be 6 values in [0, 1), got "
                                 f"{self.phase_offsets!r}")
            object.__setattr__(self, "phase_offsets", offs)
        if self.swing_period_s is not None and not (
                self.swing_period_s > 0 and math.isfinite(self.swing_period_s)):
            raise ValueError(f"swing_period_s must be finite and > 0, got {self.swing_period_s}")
        if not self.max_stride_amplitude_m > 0:
            raise ValueError(f"max_stride_amplitude_m must be > 0, got "
                             f"{self.max_stride_amplitude_m}")
        if self.cycle_length < 2:
            raise ValueError(f"cycle_length must be >= 2, got {self.cycle_length}")
        if not self.iteration_period_s > 0:
            raise ValueError(f"iteration_period_s must be > 0, got {self.iteration_period_s}")
        if not 0 < self.smoothing <= 1:
            raise ValueError(f"smoothing must be in (0, 1], got {self.smoothing}")
        if not self.leg_lift_m >= 0:
            raise ValueError(f"leg_lift_m must be >= 0, got {self.leg_lift_m}")

    @property
    def nominal_foot_z_m(self) -> float:
        """Nominal (standing) foot z in {B} [m]: -(0.026 + 0.055 + body height)."""
        return float(geometry.initial_foot_positions_body(self.body_height_m)[0, 2])

    @property
    def half_cycle_s(self) -> float:
        """Duration of one half cycle (one tripod swing) [s]."""
        return self.cycle_length * self.iteration_period_s


@dataclass(frozen=True)
class ServoDriverParams:
    """hexapod_ros ServoDriver goal interpolation (servo_driver.cpp, ``reference/platform.md``).

    hexapod_ros does not send the IK goal at once: its interpolation loop moves each servo goal
    by one tick per SYNC_WRITE at INTERPOLATION_LOOP_RATE 550 Hz (§6.1.4.2), i.e. at most
    550 ticks/s (~2.8 rad/s). In hexapod_ros that loop blocks the main loop until the goals are
    reached; with our fixed control period it becomes a slew limit of
    ``interpolation_ticks_per_s * control_period_s`` ticks per step.

    interpolation_ticks_per_s: goal slew limit [ticks/s]; None sends the IK goal directly.

    Defaults: standing 550 ticks/s. With the standing K_P = 5e-3 m/N, a setpoint change moves
    the feet at once, and if the body followed within one VMC period the loop gain through
    that path would exceed 1 (see :mod:`hexapod_gym.control.leg_force`); the interpolation's
    slew is what keeps it below. Walking: None. There the blocking interpolation's main effect,
    the slower gait, is already in :attr:`GaitParams.iteration_period_s` (16 ms), and the
    gait asks the femur and tibia for up to ~930 ticks/s at the start of a swing, so a
    550 ticks/s slew at fixed gait timing would cut the swing lift; K_P = 2e-4 m/N needs no
    slew for stability.
    """

    interpolation_ticks_per_s: float | None = 550.0

    def __post_init__(self) -> None:
        v = self.interpolation_ticks_per_s
        if v is not None and not (v > 0 and math.isfinite(v)):
            raise ValueError(f"interpolation_ticks_per_s must be > 0 or None, got {v}")


@dataclass(frozen=True)
class PostureParams:
    """A complete parameter set of the posture controller.

    mode: "standing" (Chapter 6: eq 6.35 distribution on all legs, eq 6.48 leg controller)
        or "walking" (Chapter 7: §7.2.3.2 distribution, eq 7.21 leg controller).
    vmc, leg, distribution, posture, setpoints, gait, servo: the blocks' parameters (see each
        class).
    """

    mode: Mode
    vmc: VmcParams
    leg: LegForceParams
    distribution: DistributionParams
    posture: PostureCalcParams
    setpoints: Setpoints
    gait: GaitParams
    servo: ServoDriverParams = ServoDriverParams()

    def __post_init__(self) -> None:
        if self.mode not in ("standing", "walking"):
            raise ValueError(f"mode must be 'standing' or 'walking', got {self.mode!r}")


def standing_gait() -> GaitParams:
    """Gait settings of the standing tests (Appendix C: body height 0.042 m, lift 0.038 m)."""
    return GaitParams(body_height_m=geometry.STANDING_BODY_HEIGHT_M, leg_lift_m=0.038)


def walking_gait() -> GaitParams:
    """Gait settings of the walking tests (Appendix C end: body height 0.072 m, lift 0.075 m)."""
    return GaitParams(body_height_m=geometry.WALKING_BODY_HEIGHT_M, leg_lift_m=0.075)


def standing_params() -> PostureParams:
    """The Standing Posture Controller parameters (Tables 6.1-6.3, §6.1.2.1, §6.1.4.1)."""
    return PostureParams(
        mode="standing",
        vmc=VmcParams(
            height=AxisGains(1500.0, 15.0, 2.0),  # Table 6.1
            roll=AxisGains(90.0, 1.5, 2.0),  # Table 6.1
            pitch=AxisGains(90.0, 1.5, 2.0),  # Table 6.1
            static_force_n=20.9,  # §6.1.2.1
            period_s=0.05,  # §6.1.2.2, 20 Hz
        ),
        leg=LegForceParams(
            k_p=5.0e-3,  # Table 6.2 [m/N]
            k_i=7.0e-3,  # Table 6.2 [m/(N s)]
            k_c=0.0,  # not part of the standing controller
            tracking_time_s=1.0,  # Table 6.2
            z_upper_m=0.05,  # §6.1.4.1: +5 cm on Δz
            z_lower_m=-0.05,  # §6.1.4.1: -5 cm on Δz
            tracking_error_limit_m=math.inf,  # Table 7.3 limits are walking-only
        ),
        distribution=DistributionParams(),  # no setpoint limits in Chapter 6
        posture=PostureCalcParams(contact_threshold_n=0.5, height_from_contact_feet=False),
        setpoints=Setpoints(height_m=0.123),  # Table 6.3
        gait=standing_gait(),
        servo=ServoDriverParams(interpolation_ticks_per_s=550.0),  # hexapod_ros, §6.1.4.2
    )


def walking_params() -> PostureParams:
    """The Walking Posture Controller parameters (Tables 7.1-7.4, §7.2.1, §7.3.2)."""
    return PostureParams(
        mode="walking",
        vmc=VmcParams(
            height=AxisGains(1000.0, 30.0, 7.5),  # Table 7.1
            roll=AxisGains(90.0, 1.5, 4.5),  # Table 7.1
            pitch=AxisGains(90.0, 1.5, 4.5),  # Table 7.1
            static_force_n=20.9,  # §6.1.2.1 (unchanged for walking, §7.1.2)
            period_s=0.05,  # §6.1.2.2
        ),
        leg=LegForceParams(
            k_p=2.0e-4,  # Table 7.2 [m/N]
            k_i=1.0e-2,  # Table 7.2 [m/(N s)]
            k_c=0.3,  # Table 7.2 [1/s]
            tracking_time_s=0.1,  # Table 7.2
            z_upper_m=0.08,  # §7.3.2: +8 cm relative to the nominal foot z
            z_lower_m=-0.02,  # §7.3.2: -2 cm relative to the nominal foot z
            tracking_error_limit_m=0.015,  # Table 7.3
        ),
        distribution=DistributionParams(
            setpoint_min_n=-5.0,  # Table 7.3
            setpoint_max_n=45.0,  # Table 7.3
            stance_threshold_m=0.001,  # §7.2.3.1
        ),
        posture=PostureCalcParams(contact_threshold_n=0.5, height_from_contact_feet=True),
        setpoints=Setpoints(height_m=0.153),  # Table 7.4
        gait=walking_gait(),
        servo=ServoDriverParams(interpolation_ticks_per_s=None),  # see ServoDriverParams
    )


def params_for(mode: Mode | PostureParams) -> PostureParams:
    """The default parameter set of a mode ("standing" or "walking"); a PostureParams is
    returned as it is (so a run plan may carry a modified set, e.g. another gait)."""
    if isinstance(mode, PostureParams):
        return mode
    if mode == "standing":
        return standing_params()
    if mode == "walking":
        return walking_params()
    raise ValueError(f"mode must be 'standing' or 'walking', got {mode!r}")


def replace_nested(obj: Any, **changes: Any) -> Any:
    """:func:`dataclasses.replace` that accepts ``a__b=value`` paths for nested fields.

    Example: ``replace_nested(walking_params(), leg__k_c=0.5, setpoints__height_m=0.14)``.
    """
    direct: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in changes.items():
        head, sep, rest = key.partition("__")
        if sep:
            nested.setdefault(head, {})[rest] = value
        else:
            direct[key] = value
    for head, sub in nested.items():
        if head in direct:
            raise ValueError(f"both {head} and {head}__... given")
        direct[head] = replace_nested(getattr(obj, head), **sub)
    return dataclasses.replace(obj, **direct)


#: The single-leg force controllers' gains a run may scale (:func:`scale_force_loop`):
#: ``<mode>_<gain>`` for the K_P and K_I of Table 6.2 (standing) and Table 7.2 (walking).
FORCE_LOOP_GAINS = ("standing_k_p", "standing_k_i", "walking_k_p", "walking_k_i")


def scale_force_loop(params: PostureParams, scales: dict[str, float]) -> PostureParams:
    """``params`` with its force controllers' K_P / K_I (eq 6.37-6.48, 7.11-7.21) multiplied
    by ``scales`` (keys of :data:`FORCE_LOOP_GAINS`; only the keys of ``params.mode`` apply,
    so one set of scales serves a run's standing and walking parameter sets alike). A scale
    stands for how much stronger or weaker the dissertation's loop acted than its tables'
    gains on our servos (its loop period, ``usually 50-100 Hz'', §6.1.4.2; issue 29's
    identification); a scale of 1 leaves the gain as it is, bit for bit. ValueError naming
    an unknown key or a scale that is not finite > 0."""
    for key, value in scales.items():
        if key not in FORCE_LOOP_GAINS:
            raise ValueError(f"unknown force-loop gain {key!r}; the gains: "
                             f"{', '.join(FORCE_LOOP_GAINS)}")
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value) or value <= 0:
            raise ValueError(f"force-loop scale {key}={value!r}: expected a finite number > 0")
    leg = params.leg
    changes: dict[str, float] = {}
    for gain in ("k_p", "k_i"):
        scale = float(scales.get(f"{params.mode}_{gain}", 1.0))
        if scale == 1.0:
            continue
        changes[gain] = getattr(leg, gain) * scale
        swing = getattr(leg, f"{gain}_swing")  # §8.3.3's swing gains, where set, scale alike
        if swing is not None:
            changes[f"{gain}_swing"] = swing * scale
    if not changes:
        return params
    return dataclasses.replace(params, leg=dataclasses.replace(leg, **changes))
