"""The perf package: shared timing helpers, the simulator speed table, the bus loop rate and
the benchmark's performance section (figures are machine-bound: only their form is checked)."""

import math
import os
import re
import time

import numpy as np
import pytest

from hexapod_gym import cli
from hexapod_gym.benchmark import perf as report
from hexapod_gym.perf import bare_pybullet, bus_speed, sim_speed, timing


def test_since_measures_wall_and_cpu_time():
    t0 = timing.clock()
    end = time.perf_counter() + 0.05
    while time.perf_counter() < end:  # busy: CPU time advances with wall time
        pass
    wall, cpu = timing.since(t0)
    # CPU time is this process's: positive, never more than the wall time (on a shared,
    # loaded machine the process may get little of it, so no lower bound beyond 0)
    assert wall >= 0.05 and 0.0 < cpu <= wall + 0.01


@pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="no CPU affinity here")
def test_one_core_pins_and_restores_the_affinity():
    before = os.sched_getaffinity(0)
    with timing.one_core():
        assert os.sched_getaffinity(0) == {min(before)}
    assert os.sched_getaffinity(0) == before


def test_loop_stats():
    s = timing.loop_stats([0.001, 0.003, 0.002, 0.002])
    assert s["iterations"] == 4 and s["rate_hz"] == pytest.approx(500.0)
    assert s["mean_ms"] == pytest.approx(2.0) and 2.9 < s["p99_ms"] <= 3.0
    with pytest.raises(ValueError, match="no loop iterations"):
        timing.loop_stats([])


def test_speed_table_via_the_cli(capsys):
    assert cli.main(["speed", "--seconds", "0.1", "--repeats", "1"]) == 0
    out = re.sub(" +", " ", capsys.readouterr().out)  # the table's padding squeezed
    assert "| bare PyBullet stepping |" in out and "| SimBackend (AX-12A + sensors) |" in out
    rows = sim_speed.measure(["--seconds", "0.1", "--repeats", "1"])
    assert set(rows) == {"bare PyBullet stepping", "SimBackend (AX-12A + sensors)"}
    assert all(v > 0 and math.isfinite(v) for v in rows.values())


def test_bare_standing_row_holds_the_robot_up():
    wall, cpu = bare_pybullet.standing_flat(0.2, 500.0)
    assert wall > 0 and cpu > 0
    assert bare_pybullet.HOLD_TORQUE_NM == pytest.approx(1.3875, abs=0.005)


def test_bus_loop_rate_against_the_emulator():
    s = bus_speed.bench_bus(0.2)
    assert s["iterations"] > 5 and s["rate_hz"] > 10
    assert s["p99_ms"] >= s["mean_ms"] * 0.5


def test_performance_section_markdown():
    perf = {
        "rows": {"bare PyBullet, walking replay": {"sim_s_per_wall_s": 40.0, "sim_s_per_cpu_s": 50.0},
                 "env residual, zero action": {"sim_s_per_wall_s": 8.0, "sim_s_per_cpu_s": 10.0},
                 "env residual + trained policy p": {"sim_s_per_wall_s": 6.0,
                                                      "sim_s_per_cpu_s": float("nan")}},
        "controller_us_per_tick": 123.4, "scaling": {1: 10.0, 2: 19.0}, "seconds": 5.0,
        "repeats": 2,
    }
    md = " ".join(report.markdown(perf).split())  # the tables' padding squeezed
    assert "| env residual, zero action | 8.00 | 10.00 | 5.00x |" in md
    assert "| env residual + trained policy p | 6.00 | - | - |" in md
    assert "123 us of CPU" in md and "| 2 | 19.00 | 1.90x |" in md
    assert np.isfinite(perf["controller_us_per_tick"])


def test_performance_section_has_the_batched_env_in_each_engine():
    from hexapod_gym.perf import env_speed

    rows = report.batched_rows(0.2, n=2)
    assert rows["batched env, N = 2, zero action"]["sim_s_per_cpu_s"] > 0
    if env_speed.mujoco_available():
        assert rows["MuJoCo: batched env, N = 2, zero action"]["sim_s_per_wall_s"] > 0


def test_backend_loop_rate_with_one_and_two_position_reads():
    one = bus_speed.bench_backend(0.3, redundant_reads=False)
    two = bus_speed.bench_backend(0.3)  # auto: two reads where the emulator adds no bus time
    alt = bus_speed.bench_backend(0.3, redundant_reads="alternate")
    assert one["rate_hz"] > 20 and two["rate_hz"] > 20 and alt["rate_hz"] > 20
    # unthrottled ticks are far shorter than 1.5 periods: alternating never lets a value go old
    assert (one["invalid"]["servo_readings"] == two["invalid"]["servo_readings"]
            == alt["invalid"]["servo_readings"] == 0)
