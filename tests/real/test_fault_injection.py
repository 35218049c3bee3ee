"""Fault injection per device and fault kind, at several rates: every reading a driver (or the
RealBackend) passes as valid is compared with the emulator's ground truth. Goal: no wrong
value passed as valid. Runs are short (a few hundred transactions); scripts/fault_sweep.py runs
the long sweep."""

from __future__ import annotations

import time

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import numpy as np
import pytest
import serial  # noqa: F401

from hexapod_gym.real.bus import BusConfig, DynamixelBus
from hexapod_gym.real.emulators import ServoBusEmulator

IDS = list(range(1, 19))


def _truth(k: int) -> dict[int, int]:
    """Present positions at tick k [ticks]: every servo moves 1..9 ticks per tick (within the
    AX-12A's ~11 ticks per 10 ms), so a reply from another tick carries other values."""
    return {i: 300 + (k * (1 + i % 9)) % 400 for i in IDS}


def run_bus(faults: dict, n: int, *, period_s: float = 0.01, timeout_ms: float = 34.0,
            timing: bool = True, adapter: str = "usb2ax") -> dict:
    """n reads at ``period_s`` on the wall clock; counts of valid, wrong and invalid readings."""
    emu = ServoBusEmulator(IDS, timing=timing, usb2ax=True).start()
    for k, v in faults.items():
        setattr(emu.faults, k, v)
    wrong = valid = 0
    max_err = 0
    try:
        with DynamixelBus(BusConfig(emu.path, timeout_ms=timeout_ms, adapter=adapter)) as bus:
            nxt = time.monotonic()
            for k in range(n):
                truth = _truth(k)
                emu.set_present(truth)
                r = bus.read_present_positions(IDS)
                want = np.array([truth[i] for i in IDS])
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
    return {"valid": valid, "wrong": wrong, "max_err": max_err, "of": n * len(IDS),
            "stats": stats, "faults": emu.fault_counts}


@pytest.mark.parametrize("rate", [0.05, 0.2])
def test_late_servo_replies_never_pass_an_old_position(rate):
    out = run_bus({"late_rate": rate, "late_range_s": (0.036, 0.12), "seed": 1}, 150)
    assert out["wrong"] == 0, out
    assert out["faults"].late > 0 and out["stats"]["stale"] > 0
    assert out["valid"] > (0.5 if rate < 0.1 else 0.2) * out["of"]  # still reads most ticks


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
