"""Fault injection per device and fault kind, at several rates: every reading a driver (or the
RealBackend) passes as valid is compared with the emulator's ground truth. Goal: no wrong
value passed as valid. Runs are short (a few hundred transactions); studies/fault_sweep.py runs
the long sweep.

IMU and foot forces (issue 27) are judged at the force / orientation level against the truth
at the reading's stated sample time (its device clock mapped onto the host clock): within the
sensor's accuracy (3DM-GX3-25: 0.5 deg; OMD-20: 2 % of capacity, 0.2 N shear and 0.8 N
normal) and within its age bound (30 ms, 20 ms), under every random fault kind of the
emulators (drop, late, reorder, valid-checksum noise) at 1, 5 and 20 %, in lockstep and in real
time, and with no fault under a CPU hog. The real-time tests assert that invariant only: how
many readings are valid depends on the machine's load."""

from __future__ import annotations

import contextlib
import time

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import numpy as np
import pytest
import serial  # noqa: F401

from hexapod_gym.perf.load import cpu_hog
from hexapod_gym.real.bus import BusConfig, DynamixelBus
from hexapod_gym.real.emulators import ServoBusEmulator

IDS = list(range(1, 19))


def _truth(k: int) -> dict[int, int]:
    """Present positions at tick k [ticks]: every servo moves 1..9 ticks per tick (within the
    AX-12A's ~11 ticks per 10 ms), so a reply from another tick carries other values."""
    return {i: 300 + (k * (1 + i % 9)) % 400 for i in IDS}


def run_bus(faults: dict, n: int, *, period_s: float = 0.01, timeout_ms: float = 34.0,
            timing: bool = True, adapter: str = "usb2ax", redundant: bool = False,
            halves: bool = False, return_delay: int | None = 0, hog: bool = False) -> dict:
    """n reads at ``period_s`` on the wall clock; counts of valid, wrong and invalid readings,
    and the median read time [ms]. ``halves``: each read takes every other servo, in turns
    (the bus side of ``redundant_reads: alternate``). ``return_delay``: written to every servo
    first, as the rollout's configure_servos does (0; None: the factory 250, 0.5 ms each).
    ``hog``: busy loops on every core meanwhile."""
    if hog:
        with cpu_hog():
            return run_bus(faults, n, period_s=period_s, timeout_ms=timeout_ms, timing=timing,
                           adapter=adapter, redundant=redundant, halves=halves,
                           return_delay=return_delay)
    emu = ServoBusEmulator(IDS, timing=timing, usb2ax=True).start()
    for k, v in faults.items():
        setattr(emu.faults, k, v)
    wrong = valid = 0
    max_err = 0
    took = []
    try:
        with DynamixelBus(BusConfig(emu.path, timeout_ms=timeout_ms, adapter=adapter,
                                    redundant_reads=redundant)) as bus:
            if return_delay is not None:
                bus.set_return_delay(IDS, return_delay)
            nxt = time.monotonic()
            for k in range(n):
                truth = _truth(k)
                emu.set_present(truth)
                ids = IDS[k % 2::2] if halves else IDS
                r = bus.read_present_positions(ids)
                took.append(r.duration_s)
                want = np.array([truth[i] for i in ids])
                bad = r.valid & (r.values != want)
                valid += int(r.valid.sum())
                wrong += int(bad.sum())
                if bad.any():
                    max_err = max(max_err, int(np.abs(r.values - want)[bad].max()))
                nxt += period_s
                time.sleep(max(0.0, nxt - time.monotonic()))
            stats = bus.stats.as_dict()
    finally:
        emu.close()
    return {"valid": valid, "wrong": wrong, "max_err": max_err,
            "of": n * len(IDS) // (2 if halves else 1), "read_ms": 1e3 * float(np.median(took)),
            "stats": stats, "faults": emu.fault_counts}


def test_servo_positions_under_a_cpu_hog_pass_no_wrong_value():
    """No fault, busy loops on both cores: reads time out or come late, and whatever passes as
    valid is the position the servos held when it was read."""
    out = run_bus({}, 150, redundant=True, halves=True, hog=True)
    assert out["valid"] > 0 and out["wrong"] == 0, out


@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_late_servo_replies_never_pass_an_old_position(rate):
    out = run_bus({"late_rate": rate, "late_range_s": (0.036, 0.12), "seed": 1}, 150)
    assert out["wrong"] == 0, out
    assert out["faults"].late > 0 and out["stats"]["stale"] > 0
    assert out["valid"] > (0.5 if rate < 0.1 else 0.2) * out["of"]  # still reads most ticks


def test_line_noise_in_real_time_with_two_reads_at_a_period_that_fits_them():
    """With the USB2AX timing model two reads (+ the tie-breaks) fit a 20 ms period: at 20 %
    valid-checksum line noise no wrong position passes in real time either."""
    out = run_bus({"noise_rate": 0.2, "seed": 9}, 60, period_s=0.02, redundant=True)
    assert out["faults"].noisy > 0
    assert out["wrong"] == 0, out
    assert out["valid"] > 0.7 * out["of"]


@pytest.mark.parametrize("kind", ["late_rate", "reorder_rate"])
def test_late_and_reordered_replies_reading_alternate_halves_at_100_hz(kind):
    """Alternate reads (what auto picks at 100 Hz) send two requests of the same reply size
    in turns, each for other servos: a late or reordered reply is matched to its own request,
    never taken for the other half's."""
    extra = {"late_range_s": (0.036, 0.12)} if kind == "late_rate" else {}
    out = run_bus({kind: 0.2, "seed": 1, **extra}, 150, redundant=True, halves=True)
    assert out["wrong"] == 0, out
    assert out["stats"]["stale"] > 0
    assert out["valid"] > 0.5 * out["of"], out


def test_late_reply_fault_without_timing_in_lockstep_order():
    # Late by more than the timeout, one request after another with no pause.
    out = run_bus({"late_rate": 0.2, "late_range_s": (0.012, 0.05), "seed": 2}, 150,
                  period_s=0.0, timeout_ms=10, timing=False)
    assert out["faults"].late > 0 and out["wrong"] == 0, out


@pytest.mark.parametrize("kind", ["drop_rate", "reorder_rate"])
def test_dropped_and_reordered_servo_replies(kind):
    out = run_bus({kind: 0.2, "seed": 3}, 120, period_s=0.0, timeout_ms=10, timing=False)
    assert out["wrong"] == 0, out
    assert out["valid"] > 0.5 * out["of"]  # one lost reply does not poison later ones


def test_generic_adapter_late_replies():
    out = run_bus({"late_rate": 0.05, "late_range_s": (0.006, 0.02), "seed": 4}, 20,
                  period_s=0.0, timeout_ms=5, timing=False, adapter="generic")
    assert out["faults"].late > 0 and out["wrong"] == 0, out


# ---------------------------------------------------------------------- RealBackend on the HIL rig
#: The fault kinds of the emulators' Faults, with the parameters a sensor run uses: late
#: replies held 5-50 ms (so that some are within the age bounds and pass, honestly stamped).
SENSOR_FAULTS = {"drop_rate": {}, "late_rate": {"late_range_s": (0.005, 0.05)},
                 "reorder_rate": {}, "noise_rate": {}}


def _quat_angle_deg(a, b) -> float:
    return float(np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(a, b)))))))


def _leg_force_truth(rig, config, t: float) -> np.ndarray:
    """What the DAQ emulators were given for their samples at sensor time t, per leg (6, 3)
    [N] in the backend's axes (the rig's channel force is the leg force times axis_signs)."""
    out = np.full((6, 3), np.nan)
    for e, d in zip(rig.daq_emus, config.force.daqs):
        f = e.forces_at(t)
        for c, ch in enumerate(d.channels):
            if ch is not None:
                out[ch.leg] = f[c] * np.asarray(ch.axis_signs)
    return out


def _stamp_instants(t: float) -> tuple[float, ...]:
    """The instants a reading stamped t may have been sampled at: the sample-clock mapping is
    late by at most MAPPING_TOL_S, never early (sample_clock; the truth steps at most once in
    that interval: the rig pushes every 10 ms)."""
    from hexapod_gym.real.sample_clock import MAPPING_TOL_S

    return (t, t - 0.5 * MAPPING_TOL_S, t - MAPPING_TOL_S)


#: Tries of the first foot force reading in real time (each waits up to the DAQ's timeout).
FIRST_READ_TRIES = 5


def _first_forces(be) -> np.ndarray:
    """The first foot force reading in real time. With late frames on a loaded machine no
    fresh frame may arrive within the DAQ's timeout: the backend then raises SensorError (no
    reading, not a wrong one; a rollout ends such a start as lost communication). The test of
    the readings' invariant tries again, up to FIRST_READ_TRIES times."""
    from hexapod_gym.real.backend import SensorError

    for attempt in range(FIRST_READ_TRIES):
        try:
            return be.read_foot_forces_n()
        except SensorError:
            if attempt == FIRST_READ_TRIES - 1:
                raise
    raise AssertionError("unreachable")


def run_backend(device: str, faults: dict, n: int, seed: int = 0, config=None, *,
                mode: str = "lockstep", hog: bool = False) -> dict:
    """n ticks of the RealBackend on the HIL rig (``mode`` "lockstep" or "realtime": n ticks of
    10 ms on the wall clock), servos moving (+-15 ticks at 2 Hz), with ``faults`` on one
    emulator ("servo", "imu", "daq": both DAQs; "sensors": the IMU and both DAQs) and
    ``hog``: busy loops on every core meanwhile.

    Every reading passed as valid is judged against the truth at its stated sample time
    (``RealBackend.reading_stamps``, sensor clock; the emulators keep what they were given
    against their device clock, which is simulated time in lockstep and the monotonic clock
    in real time; the stamp is exact to the mapping's tolerance, :func:`_stamp_instants`): an
    orientation more than the GX3's accuracy (ORIENTATION_ACCURACY_DEG) from the true one, or
    a force more than the OMD-20's accuracy (OMD20_ACCURACY_N, per axis) from the true one, or
    any reading older than its device's bound when it was read, is wrong. Servos (lockstep
    only): the value the emulated servos held at the tick the value was read."""
    from hexapod_gym.real import imu as gx3
    from hexapod_gym.real.hil import HilRig
    from hexapod_gym.real.optoforce import OMD20_ACCURACY_N

    acc_n = np.asarray(OMD20_ACCURACY_N)
    out = {"valid": {"servo": 0, "imu": 0, "force": 0},
           "wrong": {"servo": 0, "imu": 0, "force": 0, "imu_rate": 0, "too_old": 0},
           "max_err": {"servo": 0.0, "imu_deg": 0.0, "force_n": 0.0, "imu_rate": 0.0},
           "max_age_s": {"imu": 0.0, "force": 0.0, "servo": 0.0}, "ticks": 0}
    with (cpu_hog() if hog else contextlib.nullcontext()), \
            HilRig(config, seed=seed, mode=mode) as rig:
        sim = rig.sim
        emus = {"servo": [rig.bus_emu], "imu": [rig.imu_emu], "daq": rig.daq_emus,
                "sensors": [rig.imu_emu, *rig.daq_emus]}[device]
        mounting = np.array(rig.config.imu.mounting)
        with rig.make_backend() as be:
            be.choose_redundant_reads()  # as the rollout's pre-flight (auto: on in lockstep)
            for e in emus:
                for k, v in faults.items():
                    setattr(e.faults, k, v)
            goal0 = rig.sim.initial_goal_ticks.astype(float)
            imu_bound = min(be.config.imu.stale_s, gx3.MAX_SAMPLE_AGE_S)
            force_bound = max(d.max_age_s for d in be.daqs)
            stamps = be.reading_stamps["servos"].copy()
            truth_at_stamp = np.zeros(len(stamps))
            for k in range(n):
                tp = sim.read_present_ticks()  # what the emulated servos hold now
                p = be.read_present_ticks()
                imu = be.read_imu()
                f = _first_forces(be) if k == 0 and mode == "realtime" else \
                    be.read_foot_forces_n()
                v = be.validity
                ages = be.ages_at_read  # as of the validity judgement
                if mode == "lockstep":
                    fresh = be.reading_stamps["servos"] != stamps  # read (and accepted) now
                    stamps = be.reading_stamps["servos"].copy()
                    truth_at_stamp = np.where(fresh, tp, truth_at_stamp)
                    err = np.abs(p - truth_at_stamp)[v.servos]
                    if v.servos.any():
                        out["max_age_s"]["servo"] = max(out["max_age_s"]["servo"],
                                                        float(ages["servos"][v.servos].max()))
                    out["valid"]["servo"] += int(v.servos.sum())
                    out["wrong"]["servo"] += int(np.count_nonzero(err))
                    out["max_err"]["servo"] = max(out["max_err"]["servo"],
                                                  float(err.max(initial=0)))
                if v.imu:
                    out["valid"]["imu"] += 1
                    t = be.reading_stamps["imu"]
                    a = min(_quat_angle_deg(imu.quaternion_wxyz, gx3.quaternion_wxyz_from_matrix(
                        gx3.body_rotation_in_world(rig.imu_emu.body_state_at(ti), mounting)))
                            for ti in _stamp_instants(t))
                    r = min(float(np.abs(imu.angular_rate_rad_s
                                         - mounting @ rig.imu_emu.rate_at(ti)).max())
                            for ti in _stamp_instants(t))
                    old = ages["imu"] > imu_bound + 1e-9
                    out["wrong"]["imu"] += bool(a > gx3.ORIENTATION_ACCURACY_DEG or old)
                    out["wrong"]["too_old"] += bool(old)
                    out["wrong"]["imu_rate"] += r > 0.01
                    out["max_err"]["imu_deg"] = max(out["max_err"]["imu_deg"], a)
                    out["max_err"]["imu_rate"] = max(out["max_err"]["imu_rate"], r)
                    out["max_age_s"]["imu"] = max(out["max_age_s"]["imu"], float(ages["imu"]))
                for leg in np.flatnonzero(v.forces):
                    t = be.reading_stamps["forces"][leg]
                    errs = [np.abs(f[leg] - _leg_force_truth(rig, be.config, ti)[leg])
                            for ti in _stamp_instants(t)]
                    e = min(errs, key=lambda x: float(np.max(x / acc_n)))
                    old = ages["forces"][leg] > force_bound + 1e-9
                    out["valid"]["force"] += 1
                    out["wrong"]["force"] += bool(np.any(e > acc_n) or old)
                    out["wrong"]["too_old"] += bool(old)
                    out["max_err"]["force_n"] = max(out["max_err"]["force_n"], float(e.max()))
                    out["max_age_s"]["force"] = max(out["max_age_s"]["force"],
                                                    float(ages["forces"][leg]))
                be.write_goal_ticks(np.rint(goal0 + 15 * np.sin(2 * np.pi * 2.0 * k * 0.01)))
                be.step()
                out["ticks"] += 1
            out["status"] = be.status()
        out["faults"] = [e.fault_counts for e in emus]
        out["dropped_bytes"] = sum(e.dropped_bytes for e in (rig.imu_emu, *rig.daq_emus))
    return out


@pytest.mark.parametrize("rate", [0.01, 0.05, 0.2])
@pytest.mark.parametrize("kind", list(SENSOR_FAULTS))
def test_sensor_faults_lockstep_pass_no_wrong_value(kind, rate):
    """Every fault kind on the IMU and both DAQs at once, lockstep: every orientation and
    force passed as valid is within the sensor's accuracy of the truth at its stated sample
    time and within its device's age bound."""
    out = run_backend("sensors", {kind: rate, "seed": 5, **SENSOR_FAULTS[kind]}, 100)
    assert out["wrong"]["imu"] == 0 and out["wrong"]["force"] == 0, out
    hit = sum(getattr(c, {"drop_rate": "dropped", "late_rate": "late", "reorder_rate": "reordered",
                          "noise_rate": "noisy"}[kind]) for c in out["faults"])
    assert hit > 0, out
    if rate < 0.1 and kind != "late_rate":
        assert out["valid"]["imu"] > 0.5 * 100 and out["valid"]["force"] > 0.5 * 600, out


@pytest.mark.parametrize("rate", [0.01, 0.05, 0.2])
@pytest.mark.parametrize("kind", list(SENSOR_FAULTS))
def test_sensor_faults_realtime_pass_no_wrong_value(kind, rate):
    """As above on the wall clock (the HIL rig in real time, 0.6 s): on a loaded machine the
    counts of valid readings vary, the invariant does not."""
    out = run_backend("sensors", {kind: rate, "seed": 5, **SENSOR_FAULTS[kind]}, 60,
                      mode="realtime")
    assert out["wrong"]["imu"] == 0 and out["wrong"]["force"] == 0, out
    assert out["valid"]["imu"] + out["valid"]["force"] > 0, out


def test_sensors_in_real_time_under_a_cpu_hog_pass_no_wrong_value():
    """No fault, the HIL rig in real time with a busy loop on every core: the loop stalls and
    the emulators fall behind; nothing old or wrong passes as valid (issue 27: forces four
    ticks old did), and the drained ports do not overflow."""
    out = run_backend("sensors", {}, 150, mode="realtime", hog=True)
    assert out["wrong"]["imu"] == 0 and out["wrong"]["force"] == 0, out
    assert out["valid"]["imu"] + out["valid"]["force"] > 0, out


def test_backend_ages_are_sample_ages_in_lockstep():
    """In lockstep the IMU sample is taken at the tick (age 0) and a DAQ reading's newest
    frame too (the frames of a tick are its last ten 1 ms slots); ImuReading.stamp_s is the
    sample's time on the backend clock."""
    from hexapod_gym.real.hil import HilRig

    with HilRig(seed=0) as rig, rig.make_backend() as be:
        for _ in range(5):
            be.read_present_ticks()
            imu = be.read_imu()
            be.read_foot_forces_n()
            assert be.validity.all_valid
            assert be.ages["imu"] == pytest.approx(0.0, abs=1e-9)
            np.testing.assert_allclose(be.ages["forces"], 0.0, atol=1e-9)
            assert imu.stamp_s == pytest.approx(be.time_s, abs=1e-9)
            be.step()


@pytest.mark.parametrize("rate", [0.05, 0.2])
@pytest.mark.parametrize("device", ["imu", "daq"])
def test_valid_checksum_noise_never_passes_a_wrong_sensor_value(device, rate):
    out = run_backend(device, {"noise_rate": rate, "seed": 5}, 150)
    assert sum(c.noisy for c in out["faults"]) > 0
    key = "imu" if device == "imu" else "force"
    assert out["wrong"][key] == 0, out  # beyond the sensor's accuracy at the sample time
    assert out["valid"][key] > 0.5 * 150 * (1 if device == "imu" else 6), out
    if device == "imu":
        assert sum(out["status"]["imu_implausible"].values()) > 0  # the checks caught some


@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_valid_checksum_noise_on_servo_positions_is_bounded(rate):
    """A two-byte error that cancels in the checksum and moves a position by less than an
    AX-12A can move in one tick cannot be told from motion: it is bounded (counted), every
    larger one is flagged invalid."""
    from dataclasses import replace

    from hexapod_gym.real.backend import AX12A_MAX_TICKS_PER_S, POSITION_SLACK_TICKS
    from hexapod_gym.real.config import load_config

    cfg = load_config()
    cfg = replace(cfg, bus=replace(cfg.bus, redundant_reads=False))  # one read per tick
    out = run_backend("servo", {"noise_rate": rate, "seed": 6}, 150, config=cfg)
    assert out["faults"][0].noisy > 0
    assert out["max_err"]["servo"] <= AX12A_MAX_TICKS_PER_S * 0.01 + POSITION_SLACK_TICKS, out
    assert out["status"]["invalid"]["implausible_positions"] > 0


@pytest.mark.parametrize("setting", [True, "auto"])
@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_redundant_position_reads_pass_no_wrong_position(rate, setting):
    """With bus.redundant_reads every position is read twice per tick; equal readings pass,
    readings a tick apart go to a third read that must equal one of them: no position off by
    even one tick passes (the motion bound alone lets 15-19 ticks through at 20 %). "auto"
    (the default) does the same where the bus has the time, as in lockstep."""
    from dataclasses import replace

    from hexapod_gym.real.config import load_config

    cfg = load_config()
    cfg = replace(cfg, bus=replace(cfg.bus, redundant_reads=setting))
    out = run_backend("servo", {"noise_rate": rate, "seed": 6}, 150, config=cfg)
    assert out["status"]["redundant_reads"] is True
    assert out["faults"][0].noisy > 0
    assert out["wrong"]["servo"] == 0 and out["max_err"]["servo"] == 0, out
    assert out["valid"]["servo"] > 0.9 * 150 * 18
    assert out["status"]["bus"]["disagreeing"] > 0
    if rate == 0.2:
        assert out["status"]["bus"]["tie_breaks"] > 0  # one-tick errors were read a third time


@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_alternate_reads_pass_no_wrong_position_and_hold_for_one_tick_only(rate):
    """bus.redundant_reads: alternate (what auto picks at 100 Hz on a USB2AX): half the servos
    are read twice per tick, in turns; the others keep the verified value of the tick before.
    Every value passed as valid equals the truth of the tick it was read, and none is older
    than one control period."""
    from dataclasses import replace

    from hexapod_gym.real.config import load_config

    cfg = load_config()
    cfg = replace(cfg, bus=replace(cfg.bus, redundant_reads="alternate"))
    out = run_backend("servo", {"noise_rate": rate, "seed": 6}, 150, config=cfg)
    assert out["status"]["position_reads"] == "alternate"
    assert out["faults"][0].noisy > 0
    assert out["wrong"]["servo"] == 0 and out["max_err"]["servo"] == 0, out
    assert out["max_age_s"]["servo"] <= cfg.control_period_s + 1e-9, out
    assert out["valid"]["servo"] > (0.85 if rate < 0.1 else 0.6) * 150 * 18, out


def test_line_noise_in_real_time_at_100_hz_reading_half_the_servos_twice():
    """The bus side of alternate reads at 100 Hz under the USB2AX timing model: every other
    servo twice per tick (18 slots, one read's bus time); at 20 % line noise no wrong position
    passes."""
    out = run_bus({"noise_rate": 0.2, "seed": 9}, 100, period_s=0.01, redundant=True,
                  halves=True)
    assert out["faults"].noisy > 0
    assert out["wrong"] == 0, out
    assert out["valid"] > 0.6 * out["of"], out


def test_stalled_streams_go_invalid():
    """A stalled stream repeats its last frame (same timer / counter): the repeats are not new
    samples, and the reading goes invalid once its sample is older than the bound (IMU 30 ms:
    ages 0, 10, 20, 30 ms pass; DAQ 20 ms: 2, 12 ms) instead of passing as fresh (old code:
    for ever; host arrival times kept it fresh)."""
    for device, ticks_valid in (("imu", 3 + 1), ("daq", 2 + 1)):
        out = run_backend(device, {"stall": True}, 40)
        key = "imu" if device == "imu" else "force"
        assert sum(c.stalled for c in out["faults"]) > 0
        assert out["wrong"][key] == 0, (device, out)
        n = out["valid"][key] / (1 if device == "imu" else 6)
        assert n <= ticks_valid, (device, out)
        rep = out["status"]["imu_repeated_frames" if device == "imu" else "daq_repeated_frames"]
        assert (rep if device == "imu" else sum(rep)) > 0


def test_imu_zero_and_nan_frames_are_flagged_not_level_or_raising():
    from hexapod_gym.real import imu as gx3
    from hexapod_gym.real.emulators import Gx3Emulator

    zero = gx3.decode_reply(gx3.encode_c8([0, 0, -1], [0, 0, 0], np.zeros((3, 3)), 625))
    assert gx3.static_problem(zero) == "orientation matrix not a rotation"
    nan_m = np.eye(3)
    nan_m[1, 1] = np.nan
    nan = gx3.decode_reply(gx3.encode_c8([0, 0, -1], [0, 0, 0], nan_m, 625))
    assert gx3.static_problem(nan) == "non-finite value"
    with Gx3Emulator(rate_hz=None) as emu:
        imu = gx3.Gx3Imu(emu.path, timeout_s=1.0)
        try:
            imu.probe()
            imu.start()
            good = imu.latest
            emu.set_body_state(np.array([np.nan, 0, 0, 0]), stamp_s=0.01)  # a NaN frame
            assert emu.wait_client_queued(1)
            time.sleep(0.01)
            assert imu.poll() is good  # no LinAlgError; the last plausible sample stays
            assert imu.implausible == {"non-finite value": 1}
            tilt = np.array([np.cos(np.radians(5)), np.sin(np.radians(5)), 0, 0])  # 10 deg roll
            emu.set_body_state(tilt, stamp_s=0.02)  # a 10 deg jump in 10 ms (gyro: 3 deg max)
            time.sleep(0.02)
            assert imu.poll() is good and imu.implausible["orientation jump faster than the gyro range"] == 1
        finally:
            imu.close()


# ---------------------------------------------------------------------- drivers, real time
def run_imu_realtime(faults: dict, seconds: float = 1.0, hog: bool = False) -> dict:
    """The IMU streaming at 100 Hz on the wall clock, the body rolling +-10 deg at 0.5 Hz
    (31 deg/s, within the gyro range), the driver polled every ~5 ms. A sample passes when the
    driver accepts it and it is at most MAX_SAMPLE_AGE_S old; it is wrong when its orientation
    is more than the GX3's accuracy from the emulator's truth at its stated sample time."""
    from hexapod_gym.real import imu as gx3
    from hexapod_gym.real.emulators import Gx3Emulator

    out = {"accepted": 0, "valid": 0, "wrong": 0, "max_err_deg": 0.0, "max_age_s": 0.0}
    with cpu_hog() if hog else contextlib.nullcontext(), Gx3Emulator(rate_hz=100.0) as emu:
        imu = gx3.Gx3Imu(emu.path, timeout_s=1.0)
        try:
            imu.probe()
            imu.start()
            for k, v in faults.items():
                setattr(emu.faults, k, v)
            t0 = time.monotonic()
            seen = imu.samples
            while time.monotonic() - t0 < seconds:
                a = np.radians(10) * np.sin(2 * np.pi * 0.5 * (time.monotonic() - t0))
                emu.set_body_state(np.array([np.cos(a / 2), np.sin(a / 2), 0, 0]))
                s = imu.poll()
                if imu.samples != seen:
                    seen = imu.samples
                    out["accepted"] += 1
                age = imu.age_s()
                if s is not None and age <= gx3.MAX_SAMPLE_AGE_S:
                    err = min(np.degrees(gx3.rotation_angle_rad(s.raw.m, emu.body_state_at(ti)))
                              for ti in _stamp_instants(s.raw.sample_s))
                    out["valid"] += 1
                    out["wrong"] += err > gx3.ORIENTATION_ACCURACY_DEG
                    out["max_err_deg"] = max(out["max_err_deg"], float(err))
                    out["max_age_s"] = max(out["max_age_s"], age)
                time.sleep(0.005)
            out["implausible"] = dict(imu.implausible)
            out["repeated"] = imu.repeated_frames
        finally:
            imu.close()
        out["faults"] = emu.fault_counts
        out["dropped_bytes"] = emu.dropped_bytes
    return out


def run_daq_realtime(faults: dict, seconds: float = 1.0, hog: bool = False) -> dict:
    """A DAQ streaming at 1000 Hz on the wall clock, Fz = 5 + 2 sin(pi t) N, the driver polled
    every ~5 ms; every reading passed as valid is compared with the emulator's truth at the
    reading's stated sample time (wrong: beyond the OMD-20's accuracy on any axis)."""
    from hexapod_gym.real.emulators import OptoForceDaqEmulator
    from hexapod_gym.real.optoforce import OMD20_ACCURACY_N, OptoForceDaq

    sens = np.full((4, 3), 400.0)
    acc_n = np.asarray(OMD20_ACCURACY_N)
    out = {"valid": 0, "wrong": 0, "max_err_n": 0.0, "max_age_s": 0.0}
    with cpu_hog() if hog else contextlib.nullcontext(), OptoForceDaqEmulator(sens) as emu:
        daq = OptoForceDaq(emu.path, sens, timeout_s=1.0)
        try:
            daq.start()
            for k, v in faults.items():
                setattr(emu.faults, k, v)
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                fz = 5 + 2 * np.sin(np.pi * (time.monotonic() - t0))
                emu.set_forces(np.tile([0.0, 0.0, fz], (4, 1)))
                now = daq.clock()
                f, ok = daq.forces_n(now)
                if ok:
                    e = min((np.abs(f - emu.forces_at(ti))
                             for ti in _stamp_instants(daq.verified.sample_s)),
                            key=lambda x: float(np.max(x / acc_n)))
                    out["valid"] += 1
                    out["wrong"] += bool(np.any(e > acc_n))
                    out["max_err_n"] = max(out["max_err_n"], float(e.max()))
                    out["max_age_s"] = max(out["max_age_s"], daq.reading_age_s(now))
                time.sleep(0.005)
            out["disagreements"] = daq.disagreements
        finally:
            daq.close()
        out["faults"] = emu.fault_counts
        out["dropped_bytes"] = emu.dropped_bytes
    return out


REALTIME_FAULTS = [{"noise_rate": 0.05}, {"noise_rate": 0.2}, {"drop_rate": 0.2},
                   {"late_rate": 0.2, "late_range_s": (0.005, 0.05)}, {"reorder_rate": 0.2}]


@pytest.mark.parametrize("faults", REALTIME_FAULTS,
                         ids=lambda f: ",".join(f"{k}={v}" for k, v in f.items() if k != "late_range_s"))
def test_realtime_imu_stream_faults(faults):
    from hexapod_gym.real import imu as gx3

    out = run_imu_realtime({**faults, "seed": 7}, 0.8)
    assert out["wrong"] == 0, out
    assert out["valid"] > 0 and out["max_age_s"] <= gx3.MAX_SAMPLE_AGE_S, out
    if "noise_rate" in faults:
        assert sum(out["implausible"].values()) > 0


@pytest.mark.parametrize("faults", REALTIME_FAULTS,
                         ids=lambda f: ",".join(f"{k}={v}" for k, v in f.items() if k != "late_range_s"))
def test_realtime_daq_stream_faults(faults):
    from hexapod_gym.real.optoforce import STALL_FRAMES

    out = run_daq_realtime({**faults, "seed": 8}, 0.8)
    assert out["wrong"] == 0, out
    assert out["valid"] > 0 and out["max_age_s"] <= STALL_FRAMES / 1000, out


def test_realtime_streams_under_a_cpu_hog():
    """Both drivers polled every ~5 ms with a busy loop on every core: the emulator threads
    and the poll loop stall, nothing old or wrong passes."""
    imu = run_imu_realtime({}, 1.0, hog=True)
    daq = run_daq_realtime({}, 1.0, hog=True)
    assert imu["wrong"] == 0 and daq["wrong"] == 0, (imu, daq)
class _MovingServos(ServoBusEmulator):
    """Servo 1 moves a tick on every read of it; servo 2 moves once, between the first two."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.reads = {1: 0, 2: 0}

    def _read(self, sid, addr, n):
        if sid in self.reads and addr == 36:
            k = self.reads[sid]
            self.reads[sid] += 1
            step = k if sid == 1 else min(k, 1)
            pos = 500 + step
            with self._state_lock:
                t = self._tables[sid]
                t[36], t[37] = pos & 0xFF, pos >> 8
        return super()._read(sid, addr, n)


def test_a_tick_of_disagreement_is_settled_by_a_third_read():
    """Readings a tick apart are read once more: the servo that moved once (500, 501, 501)
    reads 501; the one still moving (500, 501, 502) is invalid for this tick; the others
    agree at once and get no third read."""
    emu = _MovingServos(IDS, usb2ax=True).start()
    try:
        emu.set_present({i: 300 for i in IDS})
        with DynamixelBus(BusConfig(emu.path, redundant_reads=True)) as bus:
            r = bus.read_present_positions(IDS)
            assert r.values[1] == 501 and r.valid[1]
            assert not r.valid[0]
            assert r.valid[2:].all() and (r.values[2:] == 300).all()
            assert bus.stats.tie_breaks == 1 and bus.stats.disagreeing == 2
            assert emu.reads == {1: 3, 2: 3}
    finally:
        emu.close()
