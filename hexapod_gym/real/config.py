"""The real robot's configuration: one YAML file (ports, servo ids, signs and offsets, IMU
mounting, force sensor sensitivities and channel mapping, control rate, safety limits).

:func:`load_config` reads it and checks it against the schema the dataclasses below declare
(pydantic dataclasses: types, ranges, choices, unknown keys), raising one :class:`ConfigError`
line that names the key and the problem. ``hexapod_gym/real/configs/phantomx_mk2_tikam2018.yaml`` is the annotated
example for the stock PhantomX MK-II with the dissertation's sensors (§4.3); every key and its
default is listed there.

Sensors: the ``imu`` (3DM-GX3-25) and ``force`` (OptoForce DAQs) sections are required. A
robot that runs without one says so explicitly with the top-level key ``not_fitted: [imu]``
(``[force]``, or both) and leaves that section out (or null); its :class:`RealConfig` field is
then None, so :class:`~hexapod_gym.real.backend.RealBackend` opens no device for it and
reports its readings invalid (the IMU level, the foot forces zero), and ``hexapod-gym
rollout`` refuses to turn the torque on without them (a ``--dry-run`` still runs). A missing
section, or ``imu: null`` / ``force: null``, without that key is a ConfigError.

Ranges checked against the hardware: ``control_period_s`` in [0.005, 0.02] s
(:data:`CONTROL_PERIOD_RANGE_S`), ``safety.voltage_range_v`` within the AX-12A's input voltage
limits 6-14 V and overlapping its rated 9-12 V (:data:`AX12A_VOLTAGE_LIMITS_V`), force
sensitivities positive numbers (not booleans).

Servo ticks: the package's tick convention (:mod:`hexapod_gym.robot.servo_map`, sign -1 on
right legs) is what controllers see. On the bus ``raw = 512 + sign * (ticks - 512) + offset``
per servo, with ``sign`` +1 (a servo mounted as on the stock robot) or -1 (mounted reversed)
and ``offset`` a calibration trim [ticks]; both default to identity.

The schema: the dataclasses below are pydantic (v2) dataclasses, so their fields' types,
ranges and choices are the checks (strict numbers: a quoted number or a boolean is an error,
not a value; unknown keys are errors); the validators add what the hardware asks, and
:func:`parse_config` turns pydantic's errors into one line each, so the checks cannot drift
from the dataclasses. Importing this module imports pydantic and builds the schemas, so only the
real-robot paths import it (the import and check times: docs/results.md, "Performance").
"""

from __future__ import annotations

from dataclasses import field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    AllowInfNan,
    BeforeValidator,
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic.dataclasses import dataclass

from hexapod_gym.real import optoforce as of
from hexapod_gym.robot import geometry
from hexapod_gym.robot.servo_map import radians_to_ticks_float

#: Example configuration shipped with the package (package data).
EXAMPLE_CONFIG = "phantomx_mk2_tikam2018.yaml"
#: The sensor sections a robot may run without when ``not_fitted`` lists them.
SENSOR_SECTIONS = {"imu": "the 3DM-GX3-25 IMU", "force": "the OptoForce foot force sensors"}
#: Control periods the controller supports [s]. Shortest 5 ms: one SYNC_READ of the 18 present
#: positions takes 4.3 ms on the USB2AX with its USB latency (the timing model of
#: ``real/emulators/dynamixel.py``; ~3 ms of bus time, §4.3.2.1) before the goals are written.
#: Longest 20 ms: the gains (Tables 6.2, 7.2) were tuned on the 100 Hz servo loop of §4.3.2.1
#: and the dissertation's own main loop ran at 15-20 ms while walking (§6.1.4.2); slower, the
#: leg force controllers' per-tick steps and the 20 Hz VMC (0.05 s) are not what was tuned.
CONTROL_PERIOD_RANGE_S = (0.005, 0.02)
#: The AX-12A's input voltage limits [V]: the factory Min / Max Voltage Limit (control table
#: registers 12 and 13: 60 and 140 in 0.1 V; ROBOTIS e-manual, AX-12A), outside which the servo
#: flags an Input Voltage Error itself. A pre-flight window must lie within them.
AX12A_VOLTAGE_LIMITS_V = (6.0, 14.0)
#: The AX-12A's rated input voltage [V] (ROBOTIS e-manual: 9.0-12.0 V, recommended 11.1 V): a
#: pre-flight window must admit part of it.
AX12A_RATED_INPUT_V = (9.0, 12.0)


class ConfigError(ValueError):
    """A bad or incomplete configuration file; the message names the key and the problem."""


# ---------------------------------------------------------------------- schema types
_JOINT_LIMITS_DEG = {"coxa": (-60.0, 60.0), "femur": (-110.0, 60.0), "tibia": (-60.0, 70.0)}
_SCHEMA = ConfigDict(extra="forbid")
Num = Annotated[float, Strict(), AllowInfNan(False)]  # int or float, not a string or a bool
Int = Annotated[int, Strict()]
Text = Annotated[str, Strict(), Field(min_length=1)]  # a device path or name
Pair = tuple[Num, Num]


def _range(lo: float, hi: float) -> Any:
    return Field(ge=lo, le=hi)


def _sign(v: Any) -> Any:
    if isinstance(v, bool) or v not in (1, -1):
        raise ValueError(f"each sign must be +1 or -1, got {v!r}")
    return v


Sign = Annotated[int, BeforeValidator(_sign)]
FloatSign = Annotated[float, BeforeValidator(_sign)]


def _per_leg(kind: Any) -> Any:
    """18 ``kind`` values, leg-major, from the file's {RR: [coxa, femur, tibia], ...}."""
    legs = TypeAdapter(dict[Literal[geometry.LEG_NAMES], tuple[kind, kind, kind]])  # type: ignore[valid-type]

    def parse(v: Any) -> Any:
        if isinstance(v, tuple):
            return v
        d = legs.validate_python(v)
        if missing := [leg for leg in geometry.LEG_NAMES if leg not in d]:
            raise ValueError(f"no [coxa, femur, tibia] for leg(s) {missing}")
        return tuple(x for leg in geometry.LEG_NAMES for x in d[leg])

    return Annotated[tuple[kind, ...], BeforeValidator(parse)]


def _n_channels(v: Any) -> Any:
    if not isinstance(v, (list, tuple)) or len(v) != of.N_CHANNELS:
        raise ValueError(f"expected a list of {of.N_CHANNELS} entries (null = spare), got {v!r}")
    return v


def _leg(v: Any) -> Any:
    if isinstance(v, str) and v not in geometry.LEG_NAMES:
        raise ValueError(f"one of {list(geometry.LEG_NAMES)}, got {v!r}")
    return geometry.LEG_NAMES.index(v) if isinstance(v, str) else v


@dataclass(frozen=True, config=_SCHEMA)
class _Mounting:
    imu_x_in_body: tuple[Num, Num, Num]
    imu_y_in_body: tuple[Num, Num, Num]
    imu_z_in_body: tuple[Num, Num, Num]


def _mounting(v: Any) -> Any:
    """The file's IMU axes in {B} (columns of R_BI) -> R_BI's rows, checked a rotation."""
    from hexapod_gym.real.imu import validate_mounting

    if isinstance(v, tuple):
        return v
    m = TypeAdapter(_Mounting).validate_python(v)
    r_bi = np.array([m.imu_x_in_body, m.imu_y_in_body, m.imu_z_in_body]).T
    validate_mounting(r_bi)  # a ValueError names what is wrong
    return tuple(tuple(float(x) for x in row) for row in r_bi)


@dataclass(frozen=True, config=_SCHEMA)
class _JointLimits:
    coxa: Pair | None = None
    femur: Pair | None = None
    tibia: Pair | None = None

    @field_validator("coxa", "femur", "tibia")
    @classmethod
    def _inside_the_servo(cls, v: Pair | None, info: ValidationInfo) -> Pair | None:
        """[lower, upper] deg mapping into the AX-12A's 0..1023 ticks on every leg (both sides'
        sign conventions): a limit beyond it would be clipped silently."""
        if v is not None and not v[0] < v[1]:
            raise ValueError(f"expected [lower, upper] deg, got {list(v)}")
        k = geometry.JOINT_NAMES.index(info.field_name)
        idx = [leg * len(geometry.JOINT_NAMES) + k for leg in range(geometry.N_LEGS)]
        for deg in v or ():
            q = np.zeros(geometry.N_SERVOS)
            q[idx] = np.deg2rad(deg)
            if out := [t for t in radians_to_ticks_float(q)[idx]
                       if not geometry.MIN_TICK <= t <= geometry.MAX_TICK]:
                raise ValueError(f"{deg:g} deg maps to {min(out):.0f} ticks on some leg, outside "
                                 f"the servo's {geometry.MIN_TICK}..{geometry.MAX_TICK} ticks "
                                 "(0..300 deg)")
        return v


def _joint_limits(v: Any) -> Any:
    """The file's joints (any of coxa, femur, tibia) over the defaults."""
    if not isinstance(v, dict) or set(v) == set(geometry.JOINT_NAMES) and all(
            isinstance(x, tuple) for x in v.values()):
        return v
    given = TypeAdapter(_JointLimits).validate_python(v)
    return {**_JOINT_LIMITS_DEG,
            **{j: getattr(given, j) for j in geometry.JOINT_NAMES if getattr(given, j)}}


# ---------------------------------------------------------------------- the sections
@dataclass(frozen=True, config=_SCHEMA)
class ServoSettings:
    """Registers written to every servo before torque on (AX-12A, ROBOTIS e-manual).

    return_delay: register 5 [2 us units]; 0 as in §4.3.2.1 (factory 250).
    compliance_margin, compliance_slope: registers 26-29 (factory 1 and 32).
    torque_limit: register 34, 0..1023 (factory 1023).
    moving_speed: register 32, 0 = maximum (factory 0).
    """

    return_delay: Annotated[Int, _range(0, 254)] = 0
    compliance_margin: Annotated[Int, _range(0, 255)] = 1
    compliance_slope: Annotated[Int, _range(1, 254)] = 32
    torque_limit: Annotated[Int, _range(0, 1023)] = 1023
    moving_speed: Annotated[Int, _range(0, 1023)] = 0


@dataclass(frozen=True, config=_SCHEMA)
class BusSection:
    port: Text
    baudrate: Annotated[Int, _range(9600, 4_500_000)] = 1_000_000
    adapter: Literal["usb2ax", "generic"] = "usb2ax"
    timeout_ms: Annotated[Num, _range(1.0, 1000.0)] = 34.0
    #: Read every present position twice per tick (BusConfig.redundant_reads): True, False,
    #: "alternate" (half the servos twice per tick, in turns: the bus time of one read; the
    #: other half hold their one-tick-old verified value) or "auto" (the default): measured
    #: at pre-flight, twice when the two reads fit the bus budget of the control period, else
    #: alternate when that fits, else once (:meth:`~hexapod_gym.real.backend.RealBackend.
    #: choose_redundant_reads`); twice until then.
    redundant_reads: bool | Literal["auto", "alternate"] = "auto"
    #: (18,) bus ids, leg-major (RR, RM, RF, LR, LM, LF x coxa, femur, tibia); the file gives
    #: one [coxa, femur, tibia] list per leg, as for signs and offsets_ticks.
    servo_ids: _per_leg(Annotated[Int, _range(0, 252)]) = ()  # 253-255 are reserved
    #: (18,) +1 / -1 relative to the package's tick convention.
    signs: _per_leg(Sign) = (1,) * geometry.N_SERVOS
    #: (18,) calibration trims [raw ticks]; beyond +-100 ticks (29 deg) they look wrong.
    offsets_ticks: _per_leg(Annotated[Int, _range(-100, 100)]) = (0,) * geometry.N_SERVOS
    settings: ServoSettings = field(default_factory=ServoSettings)

    @field_validator("baudrate", mode="before")
    @classmethod
    def _not_the_bootloader(cls, v: Any) -> Any:
        if v == 1200 and not isinstance(v, bool):
            raise ValueError("1200 baud reboots the USB2AX into its bootloader")
        return v

    @field_validator("redundant_reads", mode="before")
    @classmethod
    def _reads(cls, v: Any) -> Any:
        if not isinstance(v, bool) and v not in ("auto", "alternate"):
            raise ValueError(f"true, false, auto or alternate, got {v!r}")
        return v

    @field_validator("servo_ids")
    @classmethod
    def _unique(cls, ids: tuple[int, ...]) -> tuple[int, ...]:
        if dup := sorted({i for i in ids if ids.count(i) > 1}):
            raise ValueError(f"duplicate id(s) {dup}")
        return ids


@dataclass(frozen=True, config=_SCHEMA)
class ImuSection:
    port: Text
    baudrate: Annotated[Int, _range(9600, 921600)] = 115200
    #: R_BI: columns are the IMU's x, y, z axes in {B} (§5.2.3: y forward, x left, z down); the
    #: file gives the columns as imu_x_in_body, imu_y_in_body, imu_z_in_body.
    mounting: Annotated[tuple[tuple[float, ...], ...], BeforeValidator(_mounting)] = (
        (0.0, 1.0, 0.0), (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    #: A sample older than this is invalid [s] (100 Hz stream: 10 ms period).
    stale_s: Annotated[Num, _range(0.001, 5.0)] = 0.1


@dataclass(frozen=True, config=_SCHEMA)
class ForceChannel:
    #: 0..5, index into geometry.LEG_NAMES (the file names the leg: RR .. LF).
    leg: Annotated[Int, BeforeValidator(_leg), _range(0, geometry.N_LEGS - 1)]
    serial: Annotated[str, BeforeValidator(str)]  # the file may leave it out ("")
    #: counts per newton for (Fx, Fy, Fz) (Appendix A-2 gives z).
    sensitivity: tuple[Annotated[Num, Field(gt=0)], Annotated[Num, Field(gt=0)],
                       Annotated[Num, Field(gt=0)]]
    #: sign of each sensor axis in the backend's sensor frame (z along the tibia, + pressed).
    axis_signs: tuple[FloatSign, FloatSign, FloatSign] = (1.0, 1.0, 1.0)

    @model_validator(mode="before")
    @classmethod
    def _no_serial(cls, data: Any) -> Any:
        return {"serial": "", **data} if isinstance(data, dict) else data


@dataclass(frozen=True, config=_SCHEMA)
class DaqSection:
    port: Text
    #: channel 0..3 -> ForceChannel or None (spare).
    channels: Annotated[tuple[ForceChannel | None, ...], BeforeValidator(_n_channels)] = (
        (None,) * of.N_CHANNELS)


@dataclass(frozen=True, config=_SCHEMA)
class ForceSection:
    daqs: Annotated[tuple[DaqSection, ...], Field(min_length=1)]
    speed_hz: Num = 1000
    filter_hz: Num = 15
    stale_s: Annotated[Num, _range(0.001, 5.0)] = 0.1
    #: "none", "software" (average with the feet in the air) or "daq" (ZERO = 255).
    tare: Literal["none", "software", "daq"] = "none"

    @field_validator("speed_hz")
    @classmethod
    def _speed(cls, v: float) -> float:
        if v not in of.SPEED_CODES or v == 0:
            raise ValueError(f"one of 1000, 333, 100, 30, got {v:g}")
        return v

    @field_validator("filter_hz")
    @classmethod
    def _filter(cls, v: float) -> float:
        if v not in of.FILTER_CODES:
            raise ValueError(f"one of {sorted(of.FILTER_CODES)}, got {v:g}")
        return v

    @model_validator(mode="after")
    def _one_channel_per_leg(self) -> ForceSection:
        seen: dict[int, str] = {}
        for k, d in enumerate(self.daqs):
            for c, ch in enumerate(d.channels):
                if ch is not None and ch.leg in seen:
                    raise ValueError(f"daqs[{k}].channels[{c}]: leg "
                                     f"{geometry.LEG_NAMES[ch.leg]} already on {seen[ch.leg]}")
                if ch is not None:
                    seen[ch.leg] = f"daqs[{k}].channels[{c}]"
        if missing := [leg for i, leg in enumerate(geometry.LEG_NAMES) if i not in seen]:
            raise ValueError(f"daqs: no force sensor channel for leg(s) {missing}")
        return self


@dataclass(frozen=True, config=_SCHEMA)
class SafetySection:
    """Limits of the rollout on hardware (:mod:`hexapod_gym.real.safety`)."""

    #: |roll| or |pitch| beyond this stops the run (torque off) [deg].
    max_tilt_deg: Annotated[Num, _range(1.0, 90.0)] = 25.0
    #: Goal slew limit [ticks/s]. The AX-12A's no-load speed at 11.1 V is ~5.7 rad/s = 1113
    #: ticks/s, and the full-speed tripod gait asks for up to 15 ticks per 10 ms: 2000 ticks/s
    #: catches jumps (a bad policy, an IK branch flip) without changing the gait.
    slew_ticks_per_s: Annotated[Num, _range(1.0, 10000.0)] = 2000.0
    #: Joint angle limits [deg] per joint, package convention (same for both sides); the file
    #: may give any of them (the others keep these defaults).
    joint_limits_deg: Annotated[dict[str, tuple[float, float]], BeforeValidator(_joint_limits)] = (
        field(default_factory=lambda: dict(_JOINT_LIMITS_DEG)))
    #: Consecutive control ticks with an invalid servo, IMU or force reading before the run
    #: stops for lost communication.
    max_invalid_ticks: Annotated[Int, _range(1, 10000)] = 10
    stand_up_s: Annotated[Num, _range(0.0, 60.0)] = 3.0
    sit_down_s: Annotated[Num, _range(0.0, 60.0)] = 3.0
    #: Gait body height of the sitting pose [m] (feet under the hips, belly near the ground).
    sit_body_height_m: Annotated[Num, _range(-0.05, 0.1)] = -0.03
    #: Allowed |present - goal| after the stand-up [ticks] (a servo that did not follow).
    max_following_error_ticks: Annotated[Int, _range(1, 1023)] = 60
    #: Supply voltage window [V] checked before torque on (AX-12A: 9-12 V, 3S LiPo 11.1 V).
    voltage_range_v: Pair = (9.5, 12.6)
    max_temperature_c: Annotated[Num, _range(20.0, 85.0)] = 65.0

    @field_validator("voltage_range_v")
    @classmethod
    def _voltages(cls, v: Pair) -> Pair:
        (vmin, vmax), (rated_lo, rated_hi) = AX12A_VOLTAGE_LIMITS_V, AX12A_RATED_INPUT_V
        if not v[0] < v[1]:
            raise ValueError(f"expected [low, high] V, got {list(v)}")
        if not (vmin <= v[0] and v[1] <= vmax):
            raise ValueError(f"{list(v)} V must lie within the AX-12A's input voltage limits "
                             f"{vmin:g}-{vmax:g} V (factory registers 12-13)")
        if not (v[0] < rated_hi and v[1] > rated_lo):
            raise ValueError(f"{list(v)} V must admit part of the AX-12A's rated "
                             f"{rated_lo:g}-{rated_hi:g} V input")
        return v

    def tick_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper goal limits (18,) [package ticks] from ``joint_limits_deg``."""
        lo = np.array([self.joint_limits_deg[j][0] for j in geometry.JOINT_NAMES] * geometry.N_LEGS)
        hi = np.array([self.joint_limits_deg[j][1] for j in geometry.JOINT_NAMES] * geometry.N_LEGS)
        a = radians_to_ticks_float(np.deg2rad(lo))
        b = radians_to_ticks_float(np.deg2rad(hi))
        lo_t = np.clip(np.ceil(np.minimum(a, b)), geometry.MIN_TICK,
                       geometry.MAX_TICK).astype(np.int64)
        hi_t = np.clip(np.floor(np.maximum(a, b)), geometry.MIN_TICK,
                       geometry.MAX_TICK).astype(np.int64)
        return lo_t, hi_t


@dataclass(frozen=True, config=_SCHEMA)
class RealConfig:
    control_period_s: Num
    bus: BusSection
    imu: ImuSection | None
    force: ForceSection | None
    safety: SafetySection
    source: str = ""
    @property
    def servo_ids(self) -> tuple[int, ...]:
        return self.bus.servo_ids

    def with_ports(
        self, bus: str | None = None, imu: str | None = None, daqs: list[str] | None = None
    ) -> RealConfig:
        """A copy with other device paths (emulators, hardware-in-the-loop)."""
        from dataclasses import replace

        cfg = self
        if bus is not None:
            cfg = replace(cfg, bus=replace(cfg.bus, port=bus))
        if imu is not None and cfg.imu is not None:
            cfg = replace(cfg, imu=replace(cfg.imu, port=imu))
        if daqs is not None and cfg.force is not None:
            if len(daqs) != len(cfg.force.daqs):
                raise ConfigError(f"{len(daqs)} DAQ ports for {len(cfg.force.daqs)} DAQs")
            new = tuple(replace(d, port=p) for d, p in zip(cfg.force.daqs, daqs))
            cfg = replace(cfg, force=replace(cfg.force, daqs=new))
        return cfg

    # ------------------------------------------------------------------ tick mapping
    def to_raw_ticks(self, ticks: np.ndarray) -> np.ndarray:
        """Package ticks (18,) -> raw bus ticks (18,), clipped to 0..1023."""
        s = np.asarray(self.bus.signs)
        o = np.asarray(self.bus.offsets_ticks)
        raw = geometry.CENTER_TICK + s * (np.asarray(ticks, np.int64) - geometry.CENTER_TICK) + o
        return np.clip(raw, geometry.MIN_TICK, geometry.MAX_TICK).astype(np.int64)

    def from_raw_ticks(self, raw: np.ndarray) -> np.ndarray:
        """Raw bus ticks (18,) -> package ticks (18,), clipped to 0..1023."""
        s = np.asarray(self.bus.signs)
        o = np.asarray(self.bus.offsets_ticks)
        t = geometry.CENTER_TICK + s * (np.asarray(raw, np.int64) - o - geometry.CENTER_TICK)
        return np.clip(t, geometry.MIN_TICK, geometry.MAX_TICK).astype(np.int64)



# ---------------------------------------------------------------------- loading
def example_config_path() -> Path:
    """Path of the shipped example configuration."""
    return Path(str(resources.files("hexapod_gym.real") / "configs" / EXAMPLE_CONFIG))


def load_config(path: str | Path | None = None) -> RealConfig:
    """Read and validate a YAML configuration (None: the shipped example)."""
    import yaml

    p = example_config_path() if path is None else Path(path)
    if not p.is_file():
        raise ConfigError(f"configuration file not found: {p}")
    try:
        data = yaml.load(p.read_text(), Loader=_unique_key_loader())
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from None
    return parse_config(data, str(p))


def _unique_key_loader():
    import yaml

    class Loader(yaml.SafeLoader):
        """SafeLoader that refuses a key given twice in one mapping (YAML would keep the last)."""

        def construct_mapping(self, node, deep=False):
            seen: dict = {}
            for key_node, _value in node.value:
                key = self.construct_object(key_node, deep=deep)
                if key in seen:
                    raise ConfigError(
                        f"duplicate key {key!r} at line {key_node.start_mark.line + 1} (first at "
                        f"line {seen[key] + 1}); YAML would silently keep the last one")
                seen[key] = key_node.start_mark.line
            return super().construct_mapping(node, deep=deep)

    return Loader


def parse_config(data: Any, source: str = "<config>") -> RealConfig:
    """Validate a configuration already parsed from YAML (a dict)."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping, got {type(data).__name__}")
    data = dict(data)
    nf = data.pop("not_fitted", [])
    if (not isinstance(nf, list) or any(x not in SENSOR_SECTIONS for x in nf)
            or len(set(nf)) != len(nf)):
        raise ConfigError(f"{source}: not_fitted: a list of the sensors the robot runs without, "
                          f"each once, from {sorted(SENSOR_SECTIONS)}; got {nf!r}")
    for key, what in SENSOR_SECTIONS.items():
        if key in nf and data.get(key) is not None:
            raise ConfigError(f"{source}: '{key}' is listed in not_fitted but has a section; "
                              "remove one of them")
        if key not in nf and data.get(key) is None:
            raise ConfigError(
                f"{source}: " + ("missing section" if key not in data else "section") + f" '{key}'"
                + (" is null" if key in data else "") + f" ({what}); a robot without it says so "
                f"with not_fitted: [{key}]" + (f" and no '{key}' section" if key in data else ""))
    data.update({k: None for k in nf})
    data.setdefault("control_period_s", 0.01)
    data.setdefault("safety", {})
    data["source"] = source
    try:
        cfg = TypeAdapter(RealConfig).validate_python(data)
    except ValidationError as exc:
        raise ConfigError(f"{source}: " + "; ".join(map(_message, exc.errors()))) from None
    ports = [("bus.port", cfg.bus.port)] + ([("imu.port", cfg.imu.port)] if cfg.imu else []) + [
        (f"force.daqs[{k}].port", d.port) for k, d in enumerate(cfg.force.daqs if cfg.force else ())]
    lo, hi = CONTROL_PERIOD_RANGE_S  # the file's; a what-if RealConfig may go beyond
    if not lo <= cfg.control_period_s <= hi:
        raise ConfigError(f"{source}: control_period_s: {cfg.control_period_s} s outside [{lo}, "
                          f"{hi}] s, the periods the controller supports (gains tuned at 0.01 s, "
                          "§4.3.2.1; one 18-servo SYNC_READ takes 4.3 ms)")
    first: dict[str, str] = {}
    for key, port in ports:
        real = str(Path(port).resolve()) if port.startswith("/") else port
        if real in first:
            raise ConfigError(f"{source}: {key}: port {port!r} is already {first[real]}; each "
                              "device needs its own serial port")
        first[real] = key
    return cfg


def _message(e: dict[str, Any]) -> str:
    """One of pydantic's errors as 'key: problem' (``bus.servo_ids.RR[0]: expected ...``)."""
    loc, kind, v = tuple(e["loc"]), e["type"], e.get("input")
    key = "[key]" in loc  # a mapping's key (a leg or joint name) is wrong
    loc = loc[:loc.index("[key]") - 1] if key else loc
    where = "".join(f"[{x}]" if isinstance(x, int) else f".{x}" for x in loc).lstrip(".")
    if key:
        return f"{where}: unknown key {v!r} ({e['msg'].replace('Input should', 'should')})"
    if kind == "missing" and isinstance(loc[-1], int):
        return f"{where.rpartition('[')[0]}: too few items (no [{loc[-1]}])"
    if kind in ("missing", "extra_forbidden", "unexpected_keyword_argument"):
        return (f"{where.rpartition('.')[0] or 'top level'}: "
                f"{'missing' if kind == 'missing' else 'unknown'} key '{loc[-1]}'")
    if kind == "value_error":
        text = str(e["ctx"]["error"])
    elif kind.startswith(("float_", "int_")) or kind == "finite_number":
        text = (f"expected {'an integer' if kind.startswith('int_') else 'a number'}, got {v!r}"
                + (" (quoted: remove the quotes)" if isinstance(v, str) else "")
                + (" (a boolean is not a number)" if isinstance(v, bool) else ""))
    else:
        text = f"{e['msg']}, got {v!r}"
    return f"{where}: {text}" if where else text
