"""The control-rate guard (issue 27, item 3): the rollout measures its period on the backend's
clock; off its target it stands, then stops safely (sit down, torque off) with a ``rate`` stop;
``--seconds`` is time, not a tick count."""

from __future__ import annotations

import math
import time

import dynamixel_sdk  # noqa: F401  (the real extra: no silent skip)
import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.perf.load import cpu_hog
from hexapod_gym.policies.robot import load_rollout_policy
from hexapod_gym.real.hil import HilRig
from hexapod_gym.real.safety import (
    RATE_DEGRADE_AFTER_S,
    RATE_STOP_AFTER_S,
    RateGuard,
    RateStop,
)
from hexapod_gym.rollout.log import EVENT_TOPIC, read_log
from hexapod_gym.rollout.run import (
    EXIT_LOST_COMMUNICATION,
    EXIT_OK,
    EXIT_SAFETY_STOP,
    McapLogger,
    run_rollout,
)

PERIOD = 0.01


def _feed(guard: RateGuard, times) -> list[bool]:
    return [guard.update(t) for t in times]


def test_on_rate_never_trips_and_jitter_is_allowed():
    g = RateGuard(PERIOD)
    rng = np.random.default_rng(0)
    t = np.cumsum(PERIOD + rng.uniform(-0.002, 0.002, 1000))  # +-2 ms jitter
    t[500] += 0.03  # one tick 30 ms late: the mean over 0.25 s stays on rate
    t[501:] += 0.03
    assert not any(_feed(g, t)) and not g.degraded


def test_slow_rate_degrades_then_stops():
    g = RateGuard(PERIOD)
    _feed(g, np.arange(50) * PERIOD)  # on rate for 0.5 s
    t0 = 49 * PERIOD
    slow = t0 + np.arange(1, 200) * 0.03  # then 33 Hz
    states = []
    with pytest.raises(RateStop, match=r"^rate: .*limit 12\.5 ms, nominal 10\.0 ms"):
        for t in slow:
            states.append((t, g.update(t), g.degraded))
    degraded_at = next(t for t, _, d in states if d)
    assert 0.0 < degraded_at - t0 - RATE_DEGRADE_AFTER_S < 0.1
    stopped_at = states[-1][0] + 0.03
    assert RATE_STOP_AFTER_S <= stopped_at - t0 < RATE_STOP_AFTER_S + 0.1


def test_a_long_gap_is_off_at_once_and_resume_has_hysteresis():
    g = RateGuard(PERIOD)
    _feed(g, np.arange(30) * PERIOD)
    t = 29 * PERIOD + 0.5  # a 500 ms stall: one gap beyond 10 periods
    assert g.update(t) and g.degraded  # off for the stall itself (> degrade_after_s)
    back = t + np.arange(1, 100) * PERIOD
    flags = [(g.update(x), g.degraded) for x in back]
    first_on = next(k for k, (off, _) in enumerate(flags) if not off)
    resumed = next(k for k, (_, d) in enumerate(flags) if not d)
    assert (resumed - first_on) * PERIOD == pytest.approx(0.5, abs=0.015)


def test_bad_arguments():
    for kw, match in (({"control_period_s": 0.0}, "control_period_s"),
                      ({"control_period_s": PERIOD, "tolerance": 0.5}, "tolerance"),
                      ({"control_period_s": PERIOD, "degrade_after_s": 2.0}, "degrade_after_s")):
        with pytest.raises(ValueError, match=match):
            RateGuard(**kw)
    g = RateGuard(PERIOD)
    g.update(1.0)
    with pytest.raises(ValueError, match="must not go back"):
        g.update(0.5)


class _SlowClockSim(SimBackend):
    """A simulator whose clock runs ``factor`` x: each control period takes factor x its
    nominal time on the clock the rollout reads (as a loop that overruns on a real robot)."""

    factor = 2.0

    @property
    def time_s(self) -> float:
        return self.factor * super().time_s


def _events(path):
    return [(e["event"], e.get("detail", "")) for e in read_log(path)[EVENT_TOPIC]]


def test_seconds_is_time_and_a_slow_loop_stands(tmp_path):
    """At half the rate, --seconds 0.6 runs 0.6 s (30 ticks, not 60) and stands after
    RATE_DEGRADE_AFTER_S; no stop yet."""
    be = _SlowClockSim(SimConfig(), seed=0)
    log = McapLogger(tmp_path / "slow.mcap", time_source="sim")
    res = run_rollout(be, load_rollout_policy("classical", "walking"), seconds=0.6,
                      command=(0.05, 0.0, 0.0), log=log)
    be.close()
    assert res.exit_code == EXIT_OK and res.control_ticks == 30
    names = [n for n, _ in _events(tmp_path / "slow.mcap")]
    assert "rate_degraded" in names and "rate_stop" not in names
    assert res.rate_degraded_ticks >= 30 - math.ceil((RATE_DEGRADE_AFTER_S + 0.05) / 0.02)
    # On the nominal clock the same run walks all the way: 60 ticks, no rate event.
    be = SimBackend(SimConfig(), seed=0)
    res = run_rollout(be, load_rollout_policy("classical", "walking"), seconds=0.6,
                      command=(0.05, 0.0, 0.0))
    be.close()
    assert res.control_ticks == 60 and res.rate_degraded_ticks == 0


def test_a_slow_loop_stops_with_a_rate_stop(tmp_path):
    be = _SlowClockSim(SimConfig(), seed=0)
    log = McapLogger(tmp_path / "stop.mcap", time_source="sim")
    res = run_rollout(be, load_rollout_policy("classical", "walking"), seconds=5.0,
                      command=(0.05, 0.0, 0.0), log=log)
    be.close()
    assert res.exit_code == EXIT_SAFETY_STOP and res.stop_reason.startswith("rate: ")
    # off from the first period on: stopped after RATE_STOP_AFTER_S of the slow clock
    assert res.control_ticks * 0.02 == pytest.approx(RATE_STOP_AFTER_S, abs=0.05)
    events = _events(tmp_path / "stop.mcap")
    assert events[-1][0] == "stop" and events[-1][1].startswith("rate: ")


class _SlowPolicy:
    """A policy whose every act takes ``delay_s`` of wall time (a loop starved of CPU)."""

    def __init__(self, inner, delay_s: float) -> None:
        self.inner, self.delay_s = inner, delay_s
        self.name, self.sensors = f"slow {inner.name}", inner.sensors

    def reset(self):
        self.inner.reset()

    def act(self, *args, **kwargs):
        time.sleep(self.delay_s)
        return self.inner.act(*args, **kwargs)

    @property
    def degraded(self):
        return self.inner.degraded

    def standing_goal_ticks(self):
        return self.inner.standing_goal_ticks()


def test_realtime_hil_slow_loop_sits_down_and_turns_torque_off(tmp_path):
    """The emulated robot in real time with a loop that takes 30 ms a tick (33 Hz): the guard
    stands the robot, then sits it down and turns torque off with a rate stop, well before
    --seconds."""
    policy = _SlowPolicy(load_rollout_policy("classical", "standing"), 0.03)
    path = tmp_path / "hil.mcap"
    t0 = time.monotonic()
    with HilRig(seed=1, mode="realtime") as rig:
        be = rig.make_backend()
        try:
            res = run_rollout(be, policy, seconds=20.0, log=McapLogger(path, time_source="sim"),
                              stand_up=False)
        finally:
            be.close()
        torque = rig.torque_states()
    wall = time.monotonic() - t0
    assert res.exit_code == EXIT_SAFETY_STOP, res.stop_reason
    assert res.stop_reason.startswith("rate: ") and res.torque_off_sent
    assert not any(torque.values()), "torque still on"
    names = [n for n, _ in _events(path)]
    assert names.index("rate_degraded") < names.index("rate_stop") < names.index("sit_down") \
        < names.index("torque_off") < names.index("stop")
    assert wall < 15.0  # stopped by the guard, not by --seconds 20


def test_under_a_cpu_hog_the_guard_acts_or_the_rate_holds(tmp_path):
    """scripts/rate_guard_hog.py in small: the emulated robot in real time with a busy loop on
    every core. Whatever rate the machine gives the loop, torque ends off, and either the run
    kept its rate for --seconds, or the guard stood the robot and stopped it with a rate stop
    (the order of its events checked), or - under a heavier load than the hog's own - the
    readings went stale first and the watchdog stopped it. What holds under any load is
    asserted, not a rate."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "rate_guard_hog", Path(__file__).resolve().parents[2] / "scripts" / "rate_guard_hog.py")
    hog = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(hog)
    with cpu_hog(2):
        r = hog.run_once(2.0, 0.05, tmp_path / "hog.mcap")
    assert "torque on for 0 of 18" in r["torque"], r
    names = [n for n, _ in r["rate_events"]]
    if r["exit_code"] == EXIT_SAFETY_STOP and r["stop"].startswith("rate: "):
        assert names[0] == "rate_degraded" and names[-1] == "rate_stop", r
        assert r["control_s"] < 2.0
    elif r["exit_code"] == EXIT_LOST_COMMUNICATION:
        # So loaded that the readings went stale (IMU > 30 ms, forces > 20 ms) on 10 ticks in a
        # row before the rate had been off for 1 s: the watchdog's stop, as safe.
        assert r["stop"].startswith("lost communication"), r
        assert "rate_stop" not in names
    else:
        assert r["exit_code"] == EXIT_OK, r
        # it ran for --seconds; its last period may start just before the end and stretch
        # under the hog (CI on 54546c3: 2.31 s, 75 ticks)
        assert 2.0 - 0.25 <= r["control_s"] <= 2.0 + 0.25 + r["max_period_s"], r
        assert "rate_stop" not in names
