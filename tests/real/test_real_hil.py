"""Hardware-in-the-loop: the classical controller through RealBackend, dynamixel-sdk and the
IMU/DAQ drivers over ptys against the PyBullet robot, compared with the same run on the
SimBackend.

Tolerances. In lockstep mode the simulated time is exact and the present positions cross the
wire as the same integer ticks, so the runs differ only by what the wire does to the sensor
numbers: the IMU matrix goes out as float32 (~1e-7 rad) and the foot forces as integer DAQ
counts (1/400 N). The standing controller's PI law (K_P = 5e-3 m/N) turns 1/400 N into
~1e-5 m, below half a servo tick (0.3 mm at the foot), so standing runs agree to round-off;
walking's contact switching lets the count rounding change a tick now and then (seen: 0.02 deg,
0.4 mm after 3 s). The bounds - 0.3 deg for roll/pitch, 2 mm for height, 5 mm for the body's
end position - are an order of magnitude above that and still well inside what the scenarios
measure (the dissertation's standing errors are 0.3 deg and 2 mm, walking ±2 deg).
The realtime run checks that the same stack keeps the robot standing when serial timing, the
100 Hz IMU stream and the 1000 Hz DAQ streams run on the wall clock.
"""

from __future__ import annotations

from dataclasses import replace

import dynamixel_sdk  # noqa: F401  (the real extra; make test installs it: no silent skip)
import numpy as np
import pytest
import serial  # noqa: F401

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control import PostureController
from hexapod_gym.control.posture import roll_pitch_from_quaternion
from hexapod_gym.episode.core import run_controller
from hexapod_gym.real.hil import HilRig
from hexapod_gym.robot import geometry

SECONDS = 2.0


def _trace(log):
    return (np.degrees([d.posture.roll_rad for d in log]),
            np.degrees([d.posture.pitch_rad for d in log]),
            np.array([d.posture.height_m for d in log]))


@pytest.mark.parametrize(("params", "command"), [("standing", None), ("walking", (0.08, 0.0, 0.0))])
def test_hil_lockstep_matches_sim(params, command):
    sc = SimConfig()
    if params == "walking":
        sc = replace(sc, initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M)
    with HilRig(sim_config=sc, seed=3) as rig:
        with rig.make_backend() as be:
            hil_log = run_controller(PostureController(params), be, SECONDS, command)
            status = be.status()
        hil_pos, hil_q = rig.sim.true_base_pose()
        # One SYNC_READ per tick, and a second one on the first tick (two reads must agree).
        assert rig.bus_emu.sync_reads == len(hil_log) + 1
        assert rig.bus_emu.goal_writes == 18 * len(hil_log)
    with SimBackend(sc, seed=3) as sim:
        sim_log = run_controller(PostureController(params), sim, SECONDS, command)
        sim_pos, sim_q = sim.true_base_pose()
    assert status["invalid"] == {"servo_readings": 0, "imu_readings": 0, "force_readings": 0,
                                 "implausible_positions": 0}
    assert status["bus"]["timeouts"] == 0 and status["bus"]["corrupt"] == 0
    hr, hp, hh = _trace(hil_log)
    sr, sp, sh = _trace(sim_log)
    assert np.abs(hr - sr).max() < 0.3 and np.abs(hp - sp).max() < 0.3
    assert 1e3 * np.abs(hh - sh).max() < 2.0
    assert 1e3 * np.linalg.norm(hil_pos - sim_pos) < 5.0
    assert np.degrees(np.abs(np.subtract(roll_pitch_from_quaternion(hil_q),
                                         roll_pitch_from_quaternion(sim_q)))).max() < 0.3
    if params == "walking":
        assert hil_pos[0] > 0.05  # it walked forward, through the serial stack


def test_hil_realtime_stands():
    with HilRig(seed=1, mode="realtime") as rig:
        with rig.make_backend() as be:
            log = run_controller(PostureController("standing"), be, 1.0)
            status = be.status()
        pos, q = rig.sim.true_base_pose()
    roll, pitch = np.degrees(roll_pitch_from_quaternion(q))
    assert abs(roll) < 1.0 and abs(pitch) < 1.0
    assert abs(pos[2] - 0.123) < 0.006
    assert len(log) == 100
    # On a loaded machine a read can miss its timeout now and then: that must show up as
    # invalid readings (never as numbers: tests/real/test_fault_injection.py judges every
    # value passed as valid against the truth), and stay rare. How many slots one failed
    # SYNC_READ makes invalid depends on the read (36 for the doubled read of 18 servos that
    # redundant_reads auto starts with, 18 or 9 for single or alternate reads, a few for a
    # tie-break), so no fixed multiple is asserted (it was 18, and a loaded run's 3 doubled
    # reads gave 108): invalid slots beyond the adapter's 0xFF slots come only with failed
    # transactions, at most 36 a failure.
    bus = status["bus"]
    failed = bus["timeouts"] + bus["corrupt"]
    assert failed <= max(10, 0.05 * bus["transactions"]), bus
    assert bus["invalid_readings"] == bus["ff_slots"] or failed > 0, bus
    assert bus["invalid_readings"] - bus["ff_slots"] <= 36 * failed, bus
