"""Domain randomisation of :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv`.

Off by default; ``domain_randomization=True`` turns on the ranges below, a
:class:`DomainRandomization` (or a dict of its fields) sets them. Each reset draws one value per
term from the env's ``np_random`` (uniform within the range; ``None`` leaves the term at the
configured value) and applies it through :meth:`SimBackend.reconfigure` before the world is
rebuilt. The ranges are estimates of the spread between PhantomX units, batteries, floors and
sensor mounts, not measured data.

Numpy only: no PyBullet here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from hexapod_gym.robot.ax12 import MAX_ZERO_ERROR_STD_TICKS
from hexapod_gym.terrain.seeds import TEST_SEEDS, TRAIN_SEEDS, VALIDATION_SEEDS

if TYPE_CHECKING:
    from hexapod_gym.backends.config import SimConfig

Range = tuple[float, float] | None

#: Terrain seeds of the training pool that random terrains draw from when domain randomisation is
#: on and no ``terrain_seeds`` are given: [0, 10000) (:mod:`hexapod_gym.terrain.seeds`).
TRAIN_TERRAIN_SEEDS = TRAIN_SEEDS
#: The validation pool - model selection (EvalCallback), never reported: [10000, 10100).
VALIDATION_TERRAIN_SEEDS = VALIDATION_SEEDS
#: The test pool - reported results only: [20000, 21000).
TEST_TERRAIN_SEEDS = TEST_SEEDS


#: The randomised-plant family of the evaluation (``make evaluate``'s group random_fields_dr),
#: the PPO training recipes' (train/ppo_posture*.yml) and the one ``classical_robust`` is tuned
#: on: the AX-12A compliance slope over 32-128 ticks and 20-50 ms command-to-motion latency (the
#: 17-50 ms Smith & Jivraj measured), the other terms at :class:`DomainRandomization`'s default
#: ranges (masses, payload, friction, torque limit, supply voltage, sensor noise), the terrain
#: left as the episode's own. Keyword form of ``domain_randomization=``.
RANDOMIZED_PLANT_FAMILY: dict[str, Any] = {
    "compliance_slope_ticks": [32, 128], "command_latency_steps": [2, 5], "terrain_seed": False}
#: The actuator terms beyond the default family's: drawn after it (in this order) when set, so
#: the default family's draws are unchanged.
IDENTIFIED_ACTUATOR_TERMS = ("compliance_margin_ticks", "punch", "coulomb_friction_nm",
                             "viscous_friction_nm_s", "setpoint_time_constant_s",
                             "load_friction_ratio")


@dataclass(frozen=True)
class DomainRandomization:
    """Ranges (low, high) of the per-episode randomisation; ``None`` switches a term off.

    link_mass_scale: factor on each link's mass and inertia, drawn per link (25 links) [-].
    payload_kg: point mass added at the body's centre of mass [kg].
    friction_scale: factor on the foot's lateral friction; PyBullet multiplies it with the
        ground's (0.8), so this scales the foot-ground friction coefficient [-].
    compliance_slope_ticks: AX-12A compliance slope (registers 28/29; factory 32) [ticks].
    torque_limit: AX-12A torque limit (register 34; factory 1023) [0..1023].
    supply_voltage_v: battery voltage (3S LiPo, 11.1 V nominal; scales stall torque and
        no-load speed) [V].
    foot_force_noise_std_n, foot_force_bias_std_n: OptoForce white noise and per-episode bias
        standard deviations [N] (the bias itself is drawn by the backend).
    imu_orientation_noise_std_rad, imu_orientation_bias_std_rad, imu_rate_noise_std_rad_s,
        imu_rate_bias_std_rad_s: IMU noise and per-episode bias standard deviations.
    command_latency_steps: goal positions act this many servo periods late, an integer drawn
        uniformly from low..high inclusive.
    compliance_margin_ticks, punch, coulomb_friction_nm, viscous_friction_nm_s,
        setpoint_time_constant_s, load_friction_ratio: the other AX-12A plant knobs of the plant
        identification (:mod:`hexapod_gym.identification.plant_search`), off (None) by default;
        :meth:`from_identification` sets them from an identified family.
    imu_accel_tilt_time_constant_s: the AHRS's tilt error under body acceleration
        (:class:`~hexapod_gym.backends.sensors.AccelTiltError`) [s], off by default; drawn after
        the terms above.
    servo_zero_error_std_ticks: standard deviation of the servos' zero errors
        (``SimConfig.servo_zero_error_std_ticks``) [ticks], off by default; drawn last, with a
        new robot (``servo_zero_error_seed``) per episode.
    terrain_seed: draw a new random block field / rock layout per episode from the env's
        ``terrain_seeds`` (default :data:`TRAIN_TERRAIN_SEEDS`). Fixed terrains (flat,
        Table E.1, balance board) are not changed.
    """

    link_mass_scale: Range = (0.9, 1.1)
    payload_kg: Range = (0.0, 0.3)
    friction_scale: Range = (0.7, 1.3)
    compliance_slope_ticks: Range = (24.0, 40.0)
    torque_limit: Range = (800.0, 1023.0)
    supply_voltage_v: Range = (10.8, 12.4)
    foot_force_noise_std_n: Range = (0.0, 0.1)
    foot_force_bias_std_n: Range = (0.0, 0.3)
    imu_orientation_noise_std_rad: Range = (0.0, float(np.deg2rad(0.1)))
    imu_orientation_bias_std_rad: Range = (0.0, float(np.deg2rad(0.5)))
    imu_rate_noise_std_rad_s: Range = (0.0, 0.01)
    imu_rate_bias_std_rad_s: Range = (0.0, 0.01)
    command_latency_steps: Range = (0, 2)
    terrain_seed: bool = True
    compliance_margin_ticks: Range = None
    punch: Range = None
    coulomb_friction_nm: Range = None
    viscous_friction_nm_s: Range = None
    setpoint_time_constant_s: Range = None
    load_friction_ratio: Range = None
    imu_accel_tilt_time_constant_s: Range = None
    servo_zero_error_std_ticks: Range = None

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name == "terrain_seed":
                continue
            r = getattr(self, f.name)
            if r is None:
                continue
            try:
                lo, hi = (float(v) for v in r)
            except (TypeError, ValueError):
                raise ValueError(f"{f.name} must be a (low, high) pair or None, got {r!r}") from None
            if not (np.isfinite(lo) and np.isfinite(hi) and lo <= hi):
                raise ValueError(f"{f.name} must satisfy low <= high, got {r!r}")
            if lo < 0 or (f.name in ("link_mass_scale", "friction_scale", "supply_voltage_v")
                          and lo <= 0):
                raise ValueError(f"{f.name} must be positive, got {r!r}")
        if self.compliance_slope_ticks is not None and not (
                1 <= self.compliance_slope_ticks[0] and self.compliance_slope_ticks[1] <= 254):
            raise ValueError("compliance_slope_ticks must lie in 1..254")
        for name, top in (("torque_limit", 1023), ("compliance_margin_ticks", 255),
                          ("servo_zero_error_std_ticks", MAX_ZERO_ERROR_STD_TICKS),
                          ("punch", 1023), ("setpoint_time_constant_s", 1.0)):
            r = getattr(self, name)
            if r is not None and r[1] > top:
                raise ValueError(f"{name} must lie in 0..{top}")
        if self.load_friction_ratio is not None and self.load_friction_ratio[1] >= 1:
            raise ValueError("load_friction_ratio must lie in [0, 1)")
        if self.command_latency_steps is not None:
            lo, hi = self.command_latency_steps
            if lo != int(lo) or hi != int(hi):
                raise ValueError("command_latency_steps must be whole periods")

    @classmethod
    def from_identification(cls, report: str | Mapping[str, Any],
                            base: DomainRandomization | None = None,
                            nearest: bool = False) -> DomainRandomization:
        """The family of plants a plant identification found consistent with its measurements
        (``hexapod-gym identify-plant``'s ``plant_identification.json``, a path or its dict):
        each searched knob's range becomes its (min, max) over the consistent trials; the
        other terms are ``base``'s (default: the default ranges). ValueError when no trial is
        consistent, unless ``nearest`` (then the spread of the best tenth of the trials, which
        is not an identified family)."""
        import json
        from pathlib import Path

        data = json.loads(Path(report).read_text()) if isinstance(report, (str, Path)) \
            else dict(report)
        if not data.get("consistent") and not nearest:
            raise ValueError("the identification has no plant consistent with every fit figure "
                             "yet: its spread is of the best tenth of the trials (nearest=True "
                             "takes it anyway)")
        ranges: dict[str, Range] = {}
        for knob, (lo, _, hi) in data["spread"].items():
            name = knob.removeprefix("actuator__").replace("imu__", "imu_")
            if name not in {f.name for f in fields(cls)}:
                raise ValueError(f"plant knob {knob!r} has no domain randomisation term")
            if name == "command_latency_steps":
                lo, hi = round(lo), round(hi)
            ranges[name] = (float(lo), float(hi))
        return replace(base if base is not None else cls(), **ranges)

    @classmethod
    def coerce(cls, value: bool | DomainRandomization | Mapping[str, Any] | None
               ) -> DomainRandomization | None:
        """None/False: off; True: the default ranges; a dict: the defaults with those fields."""
        if value is None or value is False:
            return None
        if value is True:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            known = {f.name for f in fields(cls)}
            unknown = set(value) - known
            if unknown:
                raise ValueError(f"unknown domain randomisation terms {sorted(unknown)}; "
                                 f"known: {sorted(known)}")
            return cls(**dict(value))
        raise TypeError(f"domain_randomization must be a bool, a dict or a DomainRandomization, "
                        f"got {type(value).__name__}")

    def sample(self, rng: np.random.Generator, config: SimConfig, n_links: int = 25
               ) -> tuple[SimConfig, dict[str, Any]]:
        """Draw one episode's parameters; returns the randomised config and the drawn values.

        The draws happen in a fixed order, one per enabled term, so a seeded ``rng`` gives the
        same episode every time.
        """
        drawn: dict[str, Any] = {}

        def u(name: str) -> float | None:
            r = getattr(self, name)
            if r is None:
                return None
            v = float(rng.uniform(r[0], r[1]))
            drawn[name] = v
            return v

        cfg = config
        if self.link_mass_scale is not None:
            lo, hi = self.link_mass_scale
            scales = tuple(float(s) for s in rng.uniform(lo, hi, n_links))
            drawn["link_mass_scale"] = scales
            base = np.asarray(cfg.link_mass_scale, dtype=float)
            cfg = replace(cfg, link_mass_scale=tuple(float(s) for s in base * np.asarray(scales)))
        payload = u("payload_kg")
        if payload is not None:
            cfg = replace(cfg, payload_kg=cfg.payload_kg + payload)
        fr = u("friction_scale")
        if fr is not None:
            cfg = replace(cfg, foot_friction=cfg.foot_friction * fr)
        def set_draws(pairs: tuple[tuple[str, str], ...]) -> dict[str, float]:
            """{config field: draw} of the ranges that are set (range name, field name)."""
            out = {}
            for name, key in pairs:
                v = u(name)
                if v is not None:
                    out[key] = v
            return out

        act = set_draws((("compliance_slope_ticks", "compliance_slope_ticks"),
                     ("torque_limit", "torque_limit"), ("supply_voltage_v", "supply_voltage_v"),
                     *((k, k) for k in IDENTIFIED_ACTUATOR_TERMS)))
        if act:
            cfg = replace(cfg, actuator=replace(cfg.actuator, **act))
        ff = set_draws((("foot_force_noise_std_n", "noise_std_n"),
                    ("foot_force_bias_std_n", "bias_std_n")))
        if ff:
            cfg = replace(cfg, foot_force=replace(cfg.foot_force, **ff))
        imu = set_draws((("imu_orientation_noise_std_rad", "orientation_noise_std_rad"),
                     ("imu_orientation_bias_std_rad", "orientation_bias_std_rad"),
                     ("imu_rate_noise_std_rad_s", "rate_noise_std_rad_s"),
                     ("imu_rate_bias_std_rad_s", "rate_bias_std_rad_s")))
        if imu:
            cfg = replace(cfg, imu=replace(cfg.imu, **imu))
        if self.command_latency_steps is not None:
            lo, hi = (int(v) for v in self.command_latency_steps)
            lat = int(rng.integers(lo, hi + 1))
            drawn["command_latency_steps"] = lat
            cfg = replace(cfg, command_latency_steps=lat)
        tau = u("imu_accel_tilt_time_constant_s")  # last: the other draws stay as they were
        if tau is not None:
            cfg = replace(cfg, imu=replace(cfg.imu, accel_tilt_time_constant_s=tau))
        zero = u("servo_zero_error_std_ticks")  # after it, for the same reason
        if zero is not None:
            seed = int(rng.integers(0, 2**31))
            drawn["servo_zero_error_seed"] = seed
            cfg = replace(cfg, servo_zero_error_std_ticks=zero, servo_zero_error_seed=seed)
        return cfg, drawn
