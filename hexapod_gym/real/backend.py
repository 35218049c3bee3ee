"""The real PhantomX behind the :class:`~hexapod_gym.backends.base.ServoBackend` interface.

One YAML file (:mod:`hexapod_gym.real.config`) configures the Dynamixel bus
(:mod:`~hexapod_gym.real.bus`), the 3DM-GX3-25 (:mod:`~hexapod_gym.real.imu`) and the OptoForce
DAQs (:mod:`~hexapod_gym.real.optoforce`). :func:`make_real_backend` is the factory the
Gymnasium environment calls for ``backend="real"``.

Readings never pass a wrong number on as valid. The interface returns plain arrays, so an
invalid reading (a servo that did not answer or moved faster than an AX-12A can, a stale or
implausible IMU sample, a DAQ error or disagreeing frames, a sensor the config does not have)
repeats the last valid value and is flagged in :attr:`RealBackend.validity` (this tick) and
counted in :attr:`RealBackend.invalid_counts`; :attr:`RealBackend.ages` gives the age of each
value. A sensor that has never given a valid reading raises.

Sample times and ages. Every value carries the time it was sampled on the sensor clock
(``clock.sensor_time`` where the clock has one, else time.monotonic): the IMU's from its timer
and the DAQs' from their frame counters, mapped onto the host clock
(:mod:`~hexapod_gym.real.sample_clock`); the servos', which have no clock, the time the read
was requested. :attr:`RealBackend.ages` is now minus that (not minus the arrival), and
``ImuReading.stamp_s`` is the IMU sample's time on the backend clock (:attr:`time_s`). A value
older than its device's bound is invalid, not valid-and-old: the IMU
:data:`~hexapod_gym.real.imu.MAX_SAMPLE_AGE_S` (30 ms), the forces the DAQ's ``max_age_s``
(:data:`~hexapod_gym.real.optoforce.STALL_FRAMES`, 20 ms), each capped by the config's
``stale_s``. While :meth:`RealBackend.step` waits for the next tick on a :class:`WallClock` it
drains the IMU and DAQ ports every :data:`SENSOR_POLL_S`, so no backlog builds up between
ticks and a frame's arrival is known to about a millisecond. :mod:`hexapod_gym.rollout.run`
holds the last goal on a tick with an invalid reading and stops the run after
``safety.max_invalid_ticks`` consecutive ones.

:meth:`RealBackend.step` waits for the next control period on the clock (:class:`WallClock`;
the hardware-in-the-loop rig of :mod:`hexapod_gym.real.hil` substitutes one that advances the
simulator). :meth:`RealBackend.reset` cannot put a real robot back anywhere: it restarts the
clock and the counters only. :meth:`RealBackend.close` switches the torque off.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from hexapod_gym.backends.base import ImuReading, ServoBackend
from hexapod_gym.real import dynamixel_protocol as dp
from hexapod_gym.real.bus import BusConfig, BusError, DynamixelBus, ServoNotAnswering
from hexapod_gym.real.config import RealConfig, load_config
from hexapod_gym.real.imu import MAX_SAMPLE_AGE_S, Gx3Imu, ImuError
from hexapod_gym.real.optoforce import OptoForceDaq, OptoForceError
from hexapod_gym.robot import geometry
from hexapod_gym.robot.ax12 import decode_present_load

#: AX-12A no-load speed: 59 rpm at 12 V (ROBOTIS e-manual) = 354 deg/s. A present position
#: that moved faster than 1.5 x that (back-driven by the robot's weight, the 12.6 V top of the
#: supply window) between two readings is not a reading [ticks/s].
AX12A_MAX_TICKS_PER_S = 1.5 * math.radians(59.0 * 360.0 / 60.0) * geometry.TICKS_PER_RAD
#: Position change always allowed on top of that [ticks] (quantisation and the servo's own
#: +-1 tick dither; design choice).
POSITION_SLACK_TICKS = 3
#: Bytes a servo of the present-load SYNC_READ (registers 40..48): longer than every
#: present-position tag length (bus.SYNC_READ_TAG_LENGTHS, 2..8), so the replies cannot be
#: confused; 18 x 9 = 162 bytes, within the USB2AX's 229.
LOAD_READ_LENGTH = 9
#: Reads the first position read may take to find two consecutive consistent readings per
#: servo (a bound, 80 ms at 100 Hz; design choice: enough at 20 % noisy replies in the fault
#: suite).
FIRST_READ_ATTEMPTS = 8
#: More attempts each pre-flight ping / register read gets (a bound; design choice: a
#: transaction fails all 8 at 20 % lost replies with probability 3e-6).
PREFLIGHT_RETRIES = 7
#: Share of the control period the two present-position reads of ``redundant_reads: auto`` may
#: take (design choice: the rest is for the goal SYNC_WRITE, the IMU and DAQ reads and the
#: controller; their time: docs/running_on_the_robot.md).
REDUNDANT_READ_BUDGET = 0.6
#: Doubled reads timed by :meth:`RealBackend.choose_redundant_reads` (their median counts).
REDUNDANT_READ_PROBES = 5
#: ``redundant_reads: alternate`` reads half the servos (every other one, in turns) twice per
#: tick; the other half keep the verified value of the tick before, valid while it is at most
#: this many control periods old (design choice: one period plus half a period of loop
#: jitter). A servo invalid on the tick before is read again at once (with the half whose
#: turn it is), and after a longer gap (a late tick, pre-flight) every servo is read.
ALTERNATE_HOLD_PERIODS = 1.5
#: How often :meth:`RealBackend.step` drains the IMU and DAQ ports while it waits on a
#: :class:`WallClock` [s]: the DAQ's frame period at 1000 Hz, so that a frame's arrival (and
#: through it the sample-clock mapping, :mod:`~hexapod_gym.real.sample_clock`) is known to
#: about a frame period. Design choice.
SENSOR_POLL_S = 0.001
#: RealBackend.position_reads per ``bus.redundant_reads`` setting ("auto": twice until
#: choose_redundant_reads() has timed the bus, the safe side).
_POSITION_READS = {True: "twice", False: "once", "auto": "twice", "alternate": "alternate"}


class TickClock(Protocol):
    """What :meth:`RealBackend.step` waits on."""

    def start(self) -> None: ...

    def wait(self) -> float:
        """Block until the next tick; return how late the previous tick's work ended [s]."""
        ...

    def now(self) -> float:
        """Seconds since :meth:`start`."""
        ...

    # Optional: ``sensor_time() -> float`` [s], a monotonic clock that stamps sensor samples
    # and judges their staleness (default time.monotonic; the lockstep HIL clock gives the
    # simulator's time).


class WallClock:
    """Fixed-rate deadlines on time.monotonic(). A tick whose work overran its period is
    counted and the schedule restarts from now (no burst of catch-up ticks)."""

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self.overruns = 0
        self.start()

    def start(self) -> None:
        self._t0 = time.monotonic()
        self._next = self._t0 + self.period_s

    def wait(self, idle=None, idle_period_s: float = SENSOR_POLL_S) -> float:
        """Block until the next tick; return how late the previous tick's work ended [s].
        idle: called at once and then every ``idle_period_s`` while waiting (the backend drains
        its sensor ports)."""
        now = time.monotonic()
        late = now - self._next
        if late > 0:
            self.overruns += 1
            self._next = now + self.period_s
            if idle is not None:
                idle()
            return late
        if idle is None:
            time.sleep(self._next - now)
        else:
            while True:
                idle()
                rem = self._next - time.monotonic()
                if rem <= 0:
                    break
                time.sleep(min(rem, idle_period_s))
        self._next += self.period_s
        return 0.0

    def now(self) -> float:
        return time.monotonic() - self._t0


class SensorError(RuntimeError):
    """A sensor that has never given a valid reading, or that went away."""


@dataclass
class Validity:
    """Validity of this tick's readings. A sensor that the config does not have
    (``imu_fitted`` / ``forces_fitted`` False) reads invalid; :attr:`all_valid` then judges the
    fitted ones only (the rollout refuses torque on without the sensors its policy needs)."""

    servos: np.ndarray = field(default_factory=lambda: np.ones(geometry.N_SERVOS, dtype=bool))
    imu: bool = True
    forces: np.ndarray = field(default_factory=lambda: np.ones(geometry.N_LEGS, dtype=bool))
    imu_fitted: bool = True
    forces_fitted: bool = True

    @property
    def all_valid(self) -> bool:
        return bool(np.all(self.servos) and (self.imu or not self.imu_fitted)
                    and (np.all(self.forces) or not self.forces_fitted))


class RealBackend(ServoBackend):
    """The PhantomX MK-II on its USB2AX, 3DM-GX3-25 and OptoForce DAQs.

    config: a :class:`RealConfig` or a YAML path.
    clock: what :meth:`step` waits on (default :class:`WallClock` at the config's period).
    start_sensors: probe and start the IMU and DAQs now (else call :meth:`start_sensors`).

    Opening the backend pings nothing and writes nothing to the servos; :meth:`check_servos`,
    :meth:`configure_servos` and :meth:`torque_on` are explicit steps (the rollout's pre-flight).
    """

    def __init__(
        self,
        config: RealConfig | str | Path,
        *,
        clock: TickClock | None = None,
        start_sensors: bool = True,
    ) -> None:
        self.config = config if isinstance(config, RealConfig) else load_config(config)
        cfg = self.config
        self.control_period_s = cfg.control_period_s
        self.clock: TickClock = clock if clock is not None else WallClock(cfg.control_period_s)
        self._sensor_time = getattr(self.clock, "sensor_time", time.monotonic)
        self.ids = list(cfg.bus.servo_ids)
        self.validity = Validity(imu_fitted=cfg.imu is not None, forces_fitted=cfg.force is not None)
        self.invalid_counts = {"servo_readings": 0, "imu_readings": 0, "force_readings": 0,
                               "implausible_positions": 0}
        self._raw_ref: np.ndarray | None = None
        self._raw_ref_t = np.zeros(len(self.ids))
        self._raw_cand = np.zeros(len(self.ids))
        self._raw_cand_t = np.zeros(len(self.ids))
        self._cand_valid = np.zeros(len(self.ids), dtype=bool)
        #: Sensor-clock time [s] of the last accepted reading of each servo, the IMU and each
        #: leg's force (-inf: never); :attr:`ages` turns them into ages.
        self.reading_stamps = {"servos": np.full(len(self.ids), -np.inf), "imu": -np.inf,
                               "forces": np.full(geometry.N_LEGS, -np.inf)}
        #: Sensor-clock time [s] at which the last read of each kind judged its validity
        #: (:attr:`ages_at_read`).
        self.read_times = {"servos": -np.inf, "imu": -np.inf, "forces": -np.inf}
        self.torque_is_on = False
        self._closed = False
        self._present: np.ndarray | None = None
        self._load: np.ndarray | None = None
        #: Validity (18,) of the last :meth:`read_present_load`, and the invalid load
        #: readings so far (kept apart from ``invalid_counts``: loads are an optional read).
        self.load_validity = np.zeros(len(self.ids), dtype=bool)
        self.invalid_load_readings = 0
        self._imu: ImuReading | None = None
        self._imu_seen = -1
        self._forces = np.zeros((geometry.N_LEGS, 3))
        self._forces_seen = np.zeros(geometry.N_LEGS, dtype=bool)
        self.imu: Gx3Imu | None = None
        self.daqs: list[OptoForceDaq] = []
        # "auto" reads twice until choose_redundant_reads() has timed the bus (the safe side)
        self.bus = DynamixelBus(BusConfig(cfg.bus.port, cfg.bus.baudrate, cfg.bus.adapter,
                                          cfg.bus.timeout_ms, cfg.bus.redundant_reads is not False))
        #: How the present positions are read per tick: "twice" (every servo twice), "alternate"
        #: (half of them twice, in turns; ALTERNATE_HOLD_PERIODS) or "once".
        self.position_reads = _POSITION_READS[cfg.bus.redundant_reads]
        self._alternate_half = 0
        self._last_position_read_t = -np.inf
        #: What choose_redundant_reads() decided (None: not yet).
        self.redundant_reads_choice: str | None = None
        try:
            if cfg.imu is not None:
                self.imu = Gx3Imu(cfg.imu.port, np.array(cfg.imu.mounting), baudrate=cfg.imu.baudrate,
                                  clock=self._sensor_time)
            if cfg.force is not None:
                for d in cfg.force.daqs:
                    sens = np.ones((4, 3))
                    for c, ch in enumerate(d.channels):
                        if ch is not None:
                            sens[c] = ch.sensitivity
                    self.daqs.append(OptoForceDaq(d.port, sens, speed_hz=cfg.force.speed_hz,
                                                  filter_hz=cfg.force.filter_hz, stale_s=cfg.force.stale_s,
                                                  clock=self._sensor_time,
                                                  used=tuple(ch is not None for ch in d.channels)))
            if start_sensors:
                self.start_sensors()
        except BaseException:
            self._close_ports()
            raise
        self.clock.start()

    # ------------------------------------------------------------------ bring-up
    def start_sensors(self, tare: str | None = None) -> None:
        """Probe and start the IMU stream; configure and start the DAQs (1000 Hz, 15 Hz filter).

        tare: override the config's ``force.tare`` ("none", "software", "daq"); tare only with
        every foot in the air.
        """
        if self.imu is not None:
            self.imu.probe()
            self.imu.start()
        mode = tare if tare is not None else (self.config.force.tare if self.config.force else "none")
        for daq in self.daqs:
            daq.start(zero_in_daq=(mode == "daq"))
            if mode == "software":
                daq.tare()

    def check_servos(self) -> list[str]:
        """Pre-flight: ping every servo (raises ServoNotAnswering naming the silent ones), then
        read model, status return level, voltage and temperature. Returns the problems found
        (empty: ready for torque on)."""
        self.bus.require_all(self.ids, retries=PREFLIGHT_RETRIES)
        problems = []
        safety = self.config.safety
        for leg_joint, i in zip(geometry.SERVO_NAMES, self.ids):
            s = self.bus.read_settings(i, retries=PREFLIGHT_RETRIES)
            if s is None:
                problems.append(f"servo {i} ({leg_joint}): settings could not be read twice alike "
                                f"in {PREFLIGHT_RETRIES + 2} attempts ({self._bus_faults()})")
                continue
            if s["model_number"] != dp.AX12A_MODEL_NUMBER:
                problems.append(f"servo {i} ({leg_joint}): model {s['model_number']}, expected AX-12A (12)")
            if s["status_return_level"] < 1:
                problems.append(f"servo {i} ({leg_joint}): status return level 0 (no replies to READ)")
            h = self.bus.read_health(i, retries=PREFLIGHT_RETRIES)
            lo, hi = safety.voltage_range_v
            if not lo <= h.voltage_v <= hi:
                problems.append(f"servo {i} ({leg_joint}): supply {h.voltage_v:.1f} V outside {lo}-{hi} V")
            if not h.temperature_c <= safety.max_temperature_c:
                problems.append(f"servo {i} ({leg_joint}): temperature {h.temperature_c:.0f} C above "
                                f"{safety.max_temperature_c:.0f} C")
        return problems

    def configure_servos(self) -> list[str]:
        """Write the config's return delay, compliance, torque limit and moving speed, then read
        them back; returns the servos whose registers did not take."""
        s = self.config.bus.settings
        ids = self.ids
        self.bus.set_return_delay(ids, s.return_delay)
        self.bus.set_compliance(ids, s.compliance_margin, s.compliance_slope)
        self.bus.set_torque_limit(ids, s.torque_limit)
        self.bus.set_moving_speed(ids, s.moving_speed)
        problems = []
        want = {"return_delay": s.return_delay, "cw_compliance_margin": s.compliance_margin,
                "ccw_compliance_margin": s.compliance_margin, "cw_compliance_slope": s.compliance_slope,
                "ccw_compliance_slope": s.compliance_slope, "torque_limit": s.torque_limit,
                "moving_speed": s.moving_speed}
        for name, i in zip(geometry.SERVO_NAMES, self.ids):
            got = self.bus.read_settings(i, retries=PREFLIGHT_RETRIES)
            if got is None:
                problems.append(f"servo {i} ({name}): settings could not be read back twice "
                                f"alike in {PREFLIGHT_RETRIES + 2} attempts ({self._bus_faults()})")
                continue
            bad = {k: got[k] for k, v in want.items() if got[k] != v}
            if bad:
                problems.append(f"servo {i} ({name}): registers did not take: {bad} (wanted {want})")
        return problems

    def choose_redundant_reads(self) -> str:
        """Resolve ``bus.redundant_reads: auto`` on the bus as it is now (after
        :meth:`configure_servos` has set the return delay): time :data:`REDUNDANT_READ_PROBES`
        doubled present-position reads of every servo and keep them ("twice") when their
        median fits :data:`REDUNDANT_READ_BUDGET` of the control period; else time doubled
        reads of half the servos and read in turns ("alternate") when those fit; else read
        once per tick (valid-checksum errors within the motion bound can then pass). True,
        false and alternate in the config are kept as they are. Returns the decision as a line
        for the log."""
        setting = self.config.bus.redundant_reads
        period_ms = 1e3 * self.control_period_s
        if setting != "auto":
            self.position_reads = _POSITION_READS[setting]
            self.bus.set_redundant_reads(setting is not False)
            self.redundant_reads_choice = {
                "twice": "redundant position reads on (config)",
                "once": "redundant position reads off (config)",
                "alternate": "redundant position reads alternate (config): half the servos "
                             "twice per tick, in turns"}[self.position_reads]
            return self.redundant_reads_choice

        def median_ms(ids) -> float:
            return 1e3 * float(np.median([self.bus.read_present_positions(ids).duration_s
                                          for _ in range(REDUNDANT_READ_PROBES)]))

        self.bus.set_redundant_reads(True)
        two_ms = median_ms(self.ids)
        budget_ms = REDUNDANT_READ_BUDGET * period_ms
        fit_s = two_ms / REDUNDANT_READ_BUDGET / 1e3
        if two_ms <= budget_ms:
            self.position_reads = "twice"
            self.redundant_reads_choice = (
                f"redundant position reads on (auto): both reads take {two_ms:.1f} ms of the "
                f"{period_ms:g} ms period (budget {budget_ms:.1f} ms)")
            return self.redundant_reads_choice
        half_ms = median_ms(self.ids[0::2])
        over = (f"both reads take {two_ms:.1f} ms, over the budget of {budget_ms:.1f} ms "
                f"({100 * REDUNDANT_READ_BUDGET:.0f} % of the {period_ms:g} ms period)")
        if half_ms <= budget_ms:
            self.position_reads = "alternate"
            self.redundant_reads_choice = (
                f"redundant position reads alternate (auto): {over}; half the servos twice "
                f"take {half_ms:.1f} ms, so each tick reads half of them twice, in turns (the "
                f"others hold a verified value one tick old). control_period_s >= {fit_s:.3f} "
                f"would leave room for both reads of every servo")
        else:
            self.position_reads = "once"
            self.bus.set_redundant_reads(False)
            self.redundant_reads_choice = (
                f"redundant position reads off (auto): {over}, and half the servos twice take "
                f"{half_ms:.1f} ms; one read per tick, so a valid-checksum error within the "
                f"motion bound can pass. control_period_s >= {fit_s:.3f} would leave room "
                f"for both")
        return self.redundant_reads_choice

    def _bus_faults(self) -> str:
        st = self.bus.stats
        return (f"bus so far: {st.timeouts} timeouts, {st.corrupt} corrupt, {st.stale} stale "
                f"replies of {st.transactions} transactions")

    def missing_sensors(self, needed=("imu", "force")) -> list[str]:
        """Which of ``needed`` ("imu", "force") the config does not have."""
        have = {"imu": self.imu is not None, "force": bool(self.daqs)}
        unknown = set(needed) - set(have)
        if unknown:
            raise ValueError(f"unknown sensor(s) {sorted(unknown)}; known: {sorted(have)}")
        return [s for s in needed if not have[s]]

    def torque_on(self) -> None:
        """Set every goal to the present position, then enable torque (no jump)."""
        present = self._read_present(every_servo=True)
        if not np.all(self.validity.servos):
            bad = [self.ids[k] for k in np.flatnonzero(~self.validity.servos)]
            raise ServoNotAnswering(f"cannot enable torque: no present position from servo(s) {bad}", bad)
        self.write_goal_ticks(present)
        self.bus.set_torque(self.ids, True)
        self.torque_is_on = True

    def torque_off(self) -> None:
        """Disable torque on every servo: a SYNC_WRITE to the configured ids and a broadcast."""
        try:
            self.bus.set_torque(self.ids, False)
            self.bus.torque_off_all()
        finally:
            self.torque_is_on = False

    # ------------------------------------------------------------------ ServoBackend
    def reset(self, seed: int | None = None) -> None:
        """Restart the clock and the counters (a real robot cannot be reset; ``seed`` unused)."""
        self.invalid_counts = dict.fromkeys(self.invalid_counts, 0)
        self.clock.start()

    def _write_goal_ticks(self, goal_ticks: np.ndarray) -> None:
        self.bus.write_goal_positions(self.ids, self.config.to_raw_ticks(goal_ticks))

    def _plausible_positions(self, raw: np.ndarray, valid: np.ndarray, t: float,
                             read: np.ndarray) -> np.ndarray:
        """Valid readings that the servo can have reached (AX12A_MAX_TICKS_PER_S) from the last
        accepted one; a reading consistent with the previous rejected one instead re-anchors
        (so one wrong reference cannot lock a servo out). ``read`` (18,) bool: the servos read
        this tick (the others keep their rejected candidate)."""
        ok = valid.copy()
        if self._raw_ref is None:
            return ok
        ref, t_ref = self._raw_ref, self._raw_ref_t
        bound = AX12A_MAX_TICKS_PER_S * np.maximum(t - t_ref, 0.0) + POSITION_SLACK_TICKS
        near_ref = np.abs(raw - ref) <= bound
        c, t_c = self._raw_cand, self._raw_cand_t
        near_cand = (np.abs(raw - c) <= AX12A_MAX_TICKS_PER_S * np.maximum(t - t_c, 0.0)
                     + POSITION_SLACK_TICKS) & self._cand_valid
        ok = valid & (near_ref | near_cand)
        rejected = valid & ~ok
        self.invalid_counts["implausible_positions"] += int(rejected.sum())
        self._raw_cand = np.where(rejected, raw, self._raw_cand)
        self._raw_cand_t = np.where(rejected, t, self._raw_cand_t)
        self._cand_valid = np.where(read, rejected, self._cand_valid)
        return ok

    def read_present_ticks(self) -> np.ndarray:
        """Present positions (18,) [package ticks]. A servo that did not answer, answered
        outside 0..1023 or moved implausibly fast holds its last accepted value and is flagged
        in :attr:`validity`. The first read takes two consecutive reads that agree (per servo,
        at most FIRST_READ_ATTEMPTS reads). With ``position_reads == "alternate"`` half the
        servos are read (twice) per tick, with every servo that was invalid on the tick before;
        a servo not read this tick keeps its verified value of the tick before, valid while it
        is at most ALTERNATE_HOLD_PERIODS control periods old (:attr:`ages` says how old)."""
        return self._read_present(every_servo=False)

    def _read_present(self, every_servo: bool) -> np.ndarray:
        first = self._present is None
        n = len(self.ids)
        hold_s = ALTERNATE_HOLD_PERIODS * self.control_period_s
        alternate = self.position_reads == "alternate"
        read = np.ones(n, dtype=bool)
        if alternate and not first and not every_servo and (
                self._sensor_time() - self._last_position_read_t <= hold_s):
            read[:] = False
            read[self._alternate_half::2] = True
            self._alternate_half ^= 1
            read |= ~self.validity.servos  # invalid last tick: too old to hold through this one
        t = self._sensor_time()  # the read request's time: the servos have no clock
        if read.all():
            r = self.bus.read_present_positions(self.ids)
            raw, got = r.values.astype(np.int64), r.valid
        else:
            r = self.bus.read_present_positions([self.ids[j] for j in np.flatnonzero(read)])
            raw = np.rint(self._raw_ref).astype(np.int64)  # not read: the last accepted value
            raw[read] = r.values
            got = np.zeros(n, dtype=bool)
            got[read] = r.valid
        valid = got & (raw >= geometry.MIN_TICK) & (raw <= geometry.MAX_TICK)
        if first:
            # No reference yet: the next read must agree (one noisy reply cannot set it);
            # up to FIRST_READ_ATTEMPTS reads, each servo's last two consistent ones win.
            agreed = np.zeros(len(self.ids), dtype=bool)
            result = raw.copy()
            prev, prev_ok, t_prev = raw, valid, t
            for _ in range(FIRST_READ_ATTEMPTS - 1):
                t2 = self._sensor_time()
                r2 = self.bus.read_present_positions(self.ids)
                raw2 = r2.values.astype(np.int64)
                ok2 = r2.valid & (raw2 >= geometry.MIN_TICK) & (raw2 <= geometry.MAX_TICK)
                bound = AX12A_MAX_TICKS_PER_S * max(t2 - t_prev, 0.0) + POSITION_SLACK_TICKS
                now = ~agreed & prev_ok & ok2 & (np.abs(raw2 - prev) <= bound)
                result = np.where(now, raw2, result)
                agreed |= now
                prev, prev_ok, t_prev = raw2, ok2, t2
                if agreed.all():
                    break
            raw, t = result, t_prev
            valid = agreed
            if not np.all(valid):
                bad = [self.ids[k] for k in np.flatnonzero(~valid)]
                raise ServoNotAnswering(
                    f"{self.config.bus.port}: no consistent present position from servo(s) {bad} "
                    f"in {FIRST_READ_ATTEMPTS} reads (two consecutive reads must agree; check "
                    "ids, cables and power)", bad)
        else:
            valid = self._plausible_positions(raw, valid, t, read)
        self._last_position_read_t = t
        self.read_times["servos"] = t
        if self._raw_ref is None:
            self._raw_ref = raw.astype(float)
            self._raw_ref_t = np.full(len(raw), t)
        else:
            self._raw_ref = np.where(valid, raw, self._raw_ref)
            self._raw_ref_t = np.where(valid, t, self._raw_ref_t)
        self.reading_stamps["servos"] = np.where(valid, t, self.reading_stamps["servos"])
        ticks = self.config.from_raw_ticks(np.clip(raw, geometry.MIN_TICK, geometry.MAX_TICK))
        if first:
            self._present = ticks.copy()
        else:
            self._present = np.where(valid, ticks, self._present)
        if alternate:  # a verified value of the tick before is still a valid reading
            valid = (t - self.reading_stamps["servos"]) <= hold_s
        n_bad = int(np.count_nonzero(~valid))
        self.invalid_counts["servo_readings"] += n_bad
        self.validity.servos = valid
        return self._present.copy()

    def read_imu(self) -> ImuReading:
        if self.imu is None:  # not fitted: level, and flagged invalid (never taken as a reading)
            self.validity.imu = False
            return ImuReading(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), self.time_s)
        s = self.imu.poll()
        if s is None:
            raise SensorError(f"IMU at {self.imu.port}: no sample received yet")
        now = self._sensor_time()
        self.read_times["imu"] = now
        age = self.imu.age_s(now)
        fresh = age <= min(self.config.imu.stale_s, MAX_SAMPLE_AGE_S)
        self.reading_stamps["imu"] = s.raw.sample_s
        if self.imu.samples != self._imu_seen:
            self._imu_seen = self.imu.samples
            self._imu = s.reading(self.time_s - age)  # the sample's time on the backend clock
        valid = fresh and self._imu is not None
        if not valid:
            self.invalid_counts["imu_readings"] += 1
        self.validity.imu = bool(valid)
        assert self._imu is not None
        return self._imu

    def read_foot_forces_n(self) -> np.ndarray:
        if self.config.force is None:  # not fitted: zeros, flagged invalid
            self.validity.forces = np.zeros(geometry.N_LEGS, dtype=bool)
            return self._forces.copy()
        valid = self._read_forces()
        if not np.all(self._forces_seen):
            # The first reading: wait for one as fresh as the bound (a DAQ that has streamed
            # unread since its start needs a few frames after the drain), then give up.
            t_end = time.monotonic() + max(d.timeout_s for d in self.daqs)
            while not np.all(self._forces_seen) and time.monotonic() < t_end:
                time.sleep(0.001)
                valid = self._read_forces()
        if not np.all(self._forces_seen):
            missing = [geometry.LEG_NAMES[k] for k in np.flatnonzero(~self._forces_seen)]
            raise SensorError(f"no valid foot force reading yet for leg(s) {missing}")
        self.invalid_counts["force_readings"] += int(np.count_nonzero(~valid))
        self.validity.forces = valid
        return self._forces.copy()

    def _read_forces(self) -> np.ndarray:
        """Drain the DAQs, then take each one's reading, judged at one sensor-clock time;
        returns the validity per leg (6,)."""
        valid = np.zeros(geometry.N_LEGS, dtype=bool)
        for daq in self.daqs:
            daq.poll()
        now = self._sensor_time()
        for daq, section in zip(self.daqs, self.config.force.daqs):
            f, ok = daq.forces_n(now)
            for c, ch in enumerate(section.channels):
                if ch is None:
                    continue
                if ok:
                    self._forces[ch.leg] = f[c] * np.asarray(ch.axis_signs)
                    self._forces_seen[ch.leg] = True
                    self.reading_stamps["forces"][ch.leg] = daq.verified.sample_s
                valid[ch.leg] = ok
        self.read_times["forces"] = now
        return valid

    #: The AX-12A's Present Load is read on request (:meth:`read_present_load`).
    has_present_load = True

    def read_present_load(self) -> np.ndarray:
        """Present Load (register 40-41) of the 18 servos as signed fractions in [-1, 1] of full
        drive, package tick direction (the bus direction times the config's servo sign),
        leg-major. One SYNC_READ of registers 40..48 (9 bytes a servo: a length no
        present-position read uses, so its reply cannot be taken for one of theirs; the load is
        its first word). A servo that did not answer, or answered a word outside 0..2047, holds
        its last valid value (0 before any) and is flagged False in :attr:`load_validity`."""
        r = self.bus.sync_read(self.ids, dp.ADDR_PRESENT_LOAD, LOAD_READ_LENGTH)
        raw = r.values.astype(np.int64)
        valid = r.valid & (raw >= 0) & (raw <= 2047)
        load = np.asarray(self.config.bus.signs, dtype=float) * decode_present_load(
            np.where(valid, raw, 0))
        if self._load is None:
            self._load = np.zeros(len(self.ids))
        self._load = np.where(valid, load, self._load)
        self.load_validity = valid
        self.invalid_load_readings += int(np.count_nonzero(~valid))
        return self._load.copy()

    @property
    def last_validity(self) -> Validity:
        """Validity of the readings of the last read_* calls (same object as :attr:`validity`)."""
        return self.validity

    @property
    def ages(self) -> dict:
        """Age [s] on the sensor clock of the value each reading returned last, now minus its
        sample time (module docstring): "servos" (18,), "imu" (float), "forces" (6,) (inf:
        never read). A held value's age grows; a valid one is at most the device's bound."""
        now = self._sensor_time()
        st = self.reading_stamps
        return {"servos": now - st["servos"], "imu": now - st["imu"], "forces": now - st["forces"]}

    @property
    def ages_at_read(self) -> dict:
        """As :attr:`ages`, at the moment each read_* call judged its validity (what
        :attr:`validity` is about: a valid value's age here is within its device's bound)."""
        st, rt = self.reading_stamps, self.read_times
        return {k: rt[k] - st[k] for k in ("servos", "imu", "forces")}

    def step(self) -> None:
        if self._closed:
            raise RuntimeError("backend is closed")
        if isinstance(self.clock, WallClock) and (self.imu is not None or self.daqs):
            self.last_overrun_s = self.clock.wait(idle=self._drain_sensors)
        else:
            self.last_overrun_s = self.clock.wait()

    def _drain_sensors(self) -> None:
        """Read whatever the IMU and DAQs have sent (their drivers keep the newest reading). A
        port error is left for the next read_* call to raise."""
        for dev in (self.imu, *self.daqs):
            if dev is not None:
                try:
                    dev.poll()
                except (ImuError, OptoForceError):
                    pass

    @property
    def time_s(self) -> float:
        return self.clock.now()

    def status(self) -> dict:
        """Counters for the log: bus statistics, invalid readings, IMU/DAQ frame counts."""
        return {
            "bus": self.bus.stats.as_dict(),
            "redundant_reads": bool(self.bus.config.redundant_reads),
            "position_reads": self.position_reads,
            "invalid": dict(self.invalid_counts),
            "imu_bad_frames": self.imu.bad_frames if self.imu else 0,
            "imu_implausible": dict(self.imu.implausible) if self.imu else {},
            "imu_repeated_frames": self.imu.repeated_frames if self.imu else 0,
            "daq_implausible": [d.implausible for d in self.daqs],
            "daq_disagreements": [d.disagreements for d in self.daqs],
            "daq_repeated_frames": [d.repeated_frames for d in self.daqs],
            "daq_bad_frames": [d.bad_frames for d in self.daqs],
            "daq_error_frames": [d.error_frames for d in self.daqs],
        }

    def close(self) -> None:
        """Torque off (best effort: the bus may be gone), then close every port."""
        if self._closed:
            return
        self._closed = True
        try:
            if not self.bus.closed:
                self.torque_off()
        except BusError:
            pass
        finally:
            self._close_ports()

    def _close_ports(self) -> None:
        for dev in [self.imu, *self.daqs, self.bus]:
            if dev is not None:
                try:
                    dev.close()
                except Exception:  # noqa: BLE001, S110 - closing must not mask the original error
                    pass


def make_real_backend(config_path: str | Path | RealConfig | None = None, **kwargs) -> RealBackend:
    """Factory for ``backend="real"``: a :class:`RealBackend` from a YAML config file.

    config_path: the YAML file (None: the shipped example, whose /dev paths fit the
    dissertation's setup), or an already loaded :class:`RealConfig`. Keyword arguments go to
    :class:`RealBackend`. Raises ConfigError for a bad file, BusError / ImuError /
    OptoForceError naming a missing device.
    """
    cfg = config_path if isinstance(config_path, RealConfig) else load_config(config_path)
    return RealBackend(cfg, **kwargs)


__all__ = [
    "BusError",
    "ImuError",
    "OptoForceError",
    "RealBackend",
    "SensorError",
    "TickClock",
    "Validity",
    "WallClock",
    "make_real_backend",
]
