"""Pre-flight under faults: at 20 % lost or noisy replies on every device, bring-up (IMU
probe and stream, DAQ configuration, pings, settings, configuration read-back, torque-on
position read) retries within a bound and succeeds; when it does fail, the message says what
failed and how often, not only 'check the wiring'."""

from __future__ import annotations

from dataclasses import replace

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import pytest

from hexapod_gym.real.backend import RealBackend
from hexapod_gym.real.hil import HilRig


def _bring_up(seed: int, faults: dict) -> str | None:
    """None on success, else the error message. Lockstep rig, but the bus timeout back at
    20 ms (the rig raises it to 500 ms), so that lost replies cost little test time."""
    with HilRig(seed=0) as rig:
        cfg = replace(rig.config, bus=replace(rig.config.bus, timeout_ms=20.0))
        for k, e in enumerate([rig.bus_emu, rig.imu_emu, *rig.daq_emus]):
            for name, v in faults.items():
                setattr(e.faults, name, v)
            e.faults.seed = 100 * seed + k
        try:
            clock = rig.clock()
            with RealBackend(cfg, clock=clock) as be:
                clock.bus = be.bus
                problems = be.check_servos() + be.configure_servos()
                if problems:
                    return "; ".join(problems)
                be.torque_on()
        except Exception as exc:  # noqa: BLE001 - the message is what is checked
            return f"{type(exc).__name__}: {exc}"
    return None


@pytest.mark.parametrize("kind", ["drop_rate", "noise_rate"])
def test_bring_up_survives_20_percent_faults(kind):
    failures = [m for m in (_bring_up(s, {kind: 0.2}) for s in range(8)) if m is not None]
    assert failures == [], failures


def test_bring_up_failure_says_what_failed():
    msg = _bring_up(0, {"drop_rate": 1.0})
    assert msg is not None and "attempts" in msg, msg
