"""Invalid readings never reach the policy as held values: RealBackend reports validity and
the age of every value; the rollout holds the last goal while a reading is missing and stops
safely when it stays missing."""

from __future__ import annotations

import time
from dataclasses import replace

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import numpy as np

from hexapod_gym.real.config import load_config
from hexapod_gym.real.hil import HilRig
from hexapod_gym.rollout.log import TICK_TOPIC, McapLogger, read_log
from hexapod_gym.rollout.policies import load_rollout_policy
from hexapod_gym.rollout.run import run_rollout


def _run(tmp_path, outage_ticks: int, device: str = "imu"):
    cfg = load_config()
    cfg = replace(cfg, safety=replace(cfg.safety, sit_down_s=0.1))
    policy = load_rollout_policy("classical", "walking")
    calls = []
    act = policy.act

    def counting(*a):
        calls.append(a)
        return act(*a)

    policy.act = counting
    with HilRig(cfg, seed=0) as rig:
        emu = rig.imu_emu if device == "imu" else rig.daq_emus[1]

        def on_tick(res):
            if res.control_ticks == 20:
                emu.faults.no_answer = True
            if res.control_ticks == 20 + outage_ticks:
                emu.faults.no_answer = False

        be = rig.make_backend()
        try:
            res = run_rollout(be, policy, seconds=0.6, command=(0.05, 0, 0),
                              log=McapLogger(tmp_path / "d.mcap"), on_tick=on_tick)
        finally:
            be.close()
        t_end = time.monotonic() + 2
        while rig.bus_emu.any_torque_on() and time.monotonic() < t_end:
            time.sleep(0.005)
        torque_on = rig.bus_emu.any_torque_on()
    return res, read_log(tmp_path / "d.mcap")[TICK_TOPIC], calls, torque_on


def test_short_imu_outage_holds_the_goal_and_resumes(tmp_path):
    res, ticks, calls, torque_on = _run(tmp_path, 6)
    assert res.exit_code == 0 and not torque_on
    hold = [t for t in ticks if t["phase"] == "hold"]
    assert 3 <= len(hold) <= 6 and res.held_ticks == len(hold)
    assert all(not t["imu_valid"] for t in hold)
    assert all(t["goal_ticks"] == hold[0]["goal_ticks"] for t in hold)  # standing still
    # the policy never saw those ticks: one act per non-held control tick
    assert len(calls) == sum(t["phase"] == "control" for t in ticks)
    ages = [t["ages_s"]["imu"] for t in hold]
    assert ages == sorted(ages) and ages[-1] > 0.03  # the held value's age grows ...
    assert max(t["ages_s"]["imu"] for t in ticks if t["imu_valid"]) <= 0.03  # ... valid ones are fresh
    assert ticks[-1]["phase"] == "sit_down"


def test_long_force_outage_stops_safely(tmp_path):
    res, ticks, _calls, torque_on = _run(tmp_path, 1000, device="daq")
    assert res.exit_code == 3 and "10 consecutive ticks" in res.stop_reason and "LR" in res.stop_reason
    assert not torque_on and res.torque_off_sent
    assert res.held_ticks == 10 and ticks[-1]["phase"] == "hold"
    assert not np.any([t["forces_valid"][3] for t in ticks[-10:]])
