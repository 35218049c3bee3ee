"""Fault-injection sweep (issues 13, 27): wrong values passed as valid per device, fault kind
and rate, longer than the test suite runs. Uses the harness of tests/real/test_fault_injection.py.

    PYTHONPATH=. python studies/fault_sweep.py [--ticks 500] [--seconds 3]

Prints one line per run: device, fault, rate, readings passed as valid, wrong ones, the largest
error. Servos: any tick off. IMU and foot forces (issue 27) are judged against the truth at
the reading's stated sample time (its device clock mapped onto the host clock,
hexapod_gym/real/sample_clock.py): an orientation more than the 3DM-GX3-25's +-0.5 deg
accuracy off, or a force more than the OMD-20's accuracy (2 % of capacity: 0.2 N shear,
0.8 N normal) off on any axis, or any reading older than its bound (IMU 30 ms, forces 20 ms)
when it was read, is wrong; the largest error is in deg / N.

* "servo bus ..." and "servo backend ..." rows: as in issue 13. The backend rows run the
  shipped config (``redundant_reads: auto``, which reads twice in lockstep); "servo backend,
  alternate" runs ``redundant_reads: alternate`` (what auto picks at 100 Hz on a USB2AX: half
  the servos twice per tick, in turns) and "servo backend, 1 read" ``redundant_reads: false``.
  "servo bus, halves 100 Hz" is the bus side of alternate in real time at 100 Hz. The bus rows
  run with return delay 0 (as the rollout's configure_servos sets it) and print the median
  read time.
* "imu backend" / "force backend", lockstep and real time: the RealBackend on the HIL rig,
  servos moving, the fault on the IMU and both DAQs at once (drop, late (5-50 ms), reorder,
  valid-checksum noise); "valid" counts IMU ticks / leg force readings.
* "imu stream" / "daq stream": the drivers alone against free-running emulators (body rolling
  at up to 31 deg/s; Fz = 5 + 2 sin(pi t) N), polled every ~5 ms.
* Rows with rate "-": no random fault: a stalled stream (lockstep), and the real-time runs
  under a CPU hog (a busy loop on every core for the run).

Takes several minutes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "real"))

import test_fault_injection as fi
from _report import add_out, tee

RATES = (0.01, 0.05, 0.2)


def _row(*r) -> None:
    rate = f"{r[2]:5.2f}" if isinstance(r[2], float) else f"{r[2]:>5s}"
    print(f"{r[0]:28s} {r[1]:13s} {rate}  valid {int(r[3]):6d}  wrong {int(r[4]):4d}  "
          f"max err {r[5]:.3g}" + (f"  {r[6]}" if len(r) > 6 else ""), flush=True)


def _sensor_rows(label: str, rate, o: dict) -> None:
    kind = label.split("|")[1]
    where = label.split("|")[0]
    _row(f"imu backend, {where}", kind, rate, o["valid"]["imu"], o["wrong"]["imu"],
         o["max_err"]["imu_deg"], f"of {o['ticks']}, max age {1e3 * o['max_age_s']['imu']:.1f} ms")
    _row(f"force backend, {where}", kind, rate, o["valid"]["force"], o["wrong"]["force"],
         o["max_err"]["force_n"], f"of {6 * o['ticks']}, max age "
         f"{1e3 * o['max_age_s']['force']:.1f} ms, pty dropped {o['dropped_bytes']} B")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=500, help="lockstep ticks / bus reads per run")
    ap.add_argument("--seconds", type=float, default=3.0, help="real-time stream runs [s]")
    ap.add_argument("--only", choices=("servo", "sensors"), default=None,
                    help="run only the servo rows or only the IMU / force rows")
    add_out(ap, "fault_sweep")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    from dataclasses import replace

    from hexapod_gym.real.config import load_config

    base = load_config()
    one_read = replace(base, bus=replace(base.bus, redundant_reads=False))
    alternate = replace(base, bus=replace(base.bus, redundant_reads="alternate"))
    servo, sensors = args.only in (None, "servo"), args.only in (None, "sensors")
    realtime_ticks = round(args.seconds * 100)
    for rate in RATES:
        if servo:
            for kind, extra in (("late_rate", {"late_range_s": (0.036, 0.12)}), ("drop_rate", {}),
                                ("reorder_rate", {})):
                o = fi.run_bus({kind: rate, "seed": 1, **extra}, args.ticks)
                _row("servo bus, real time", kind, rate, o["valid"], o["wrong"], o["max_err"],
                     f"read {o['read_ms']:.1f} ms")
                o = fi.run_bus({kind: rate, "seed": 1, **extra}, args.ticks, redundant=True,
                               halves=True)
                _row("servo bus, halves 100 Hz", kind, rate, o["valid"], o["wrong"], o["max_err"],
                     f"read {o['read_ms']:.1f} ms")
            # line noise in real time with two reads, at 50 Hz (where "auto" keeps them)
            o = fi.run_bus({"noise_rate": rate, "seed": 1}, args.ticks // 2, period_s=0.02,
                           redundant=True)
            _row("servo bus, 2 reads 50 Hz", "noise_rate", rate, o["valid"], o["wrong"],
                 o["max_err"], f"read {o['read_ms']:.1f} ms")
            # line noise in real time at 100 Hz, half the servos twice per tick (alternate)
            o = fi.run_bus({"noise_rate": rate, "seed": 1}, args.ticks, period_s=0.01,
                           redundant=True, halves=True)
            _row("servo bus, halves 100 Hz", "noise_rate", rate, o["valid"], o["wrong"],
                 o["max_err"], f"read {o['read_ms']:.1f} ms")
            o = fi.run_backend("servo", {"noise_rate": rate, "seed": 5}, args.ticks)
            _row("servo backend, lockstep", "noise_rate", rate, o["valid"]["servo"],
                 o["wrong"]["servo"], o["max_err"]["servo"])
            # the servo bus with one read per tick (redundant_reads: false; what "auto" falls
            # back to when the bus has no time for two)
            o = fi.run_backend("servo", {"noise_rate": rate, "seed": 5}, args.ticks,
                               config=one_read)
            _row("servo backend, 1 read", "noise_rate", rate, o["valid"]["servo"],
                 o["wrong"]["servo"], o["max_err"]["servo"])
            o = fi.run_backend("servo", {"noise_rate": rate, "seed": 5}, args.ticks,
                               config=alternate)
            _row("servo backend, alternate", "noise_rate", rate, o["valid"]["servo"],
                 o["wrong"]["servo"], o["max_err"]["servo"],
                 f"max age {1e3 * o['max_age_s']['servo']:.0f} ms")
        if sensors:
            for mode, n in (("lockstep", args.ticks), ("realtime", realtime_ticks)):
                for kind, extra in fi.SENSOR_FAULTS.items():
                    o = fi.run_backend("sensors", {kind: rate, "seed": 5, **extra}, n, mode=mode)
                    _sensor_rows(f"{mode}|{kind}", rate, o)
            for kind, extra in fi.SENSOR_FAULTS.items():
                o = fi.run_imu_realtime({kind: rate, "seed": 7, **extra}, args.seconds)
                _row("imu stream, real time", kind, rate, o["valid"], o["wrong"],
                     o["max_err_deg"], f"max age {1e3 * o['max_age_s']:.1f} ms")
                o = fi.run_daq_realtime({kind: rate, "seed": 8, **extra}, args.seconds)
                _row("daq stream, real time", kind, rate, o["valid"], o["wrong"], o["max_err_n"],
                     f"max age {1e3 * o['max_age_s']:.1f} ms, pty dropped {o['dropped_bytes']} B")
    if sensors:
        o = fi.run_backend("sensors", {"stall": True}, 100)
        _sensor_rows("lockstep|stall", "-", o)
        for name, kw in (("servo bus, real time", {}),
                         ("servo bus, halves 100 Hz", {"redundant": True, "halves": True})):
            o = fi.run_bus({}, args.ticks, hog=True, **kw)
            _row(name, "cpu hog", "-", o["valid"], o["wrong"], o["max_err"],
                 f"read {o['read_ms']:.1f} ms")
        o = fi.run_backend("sensors", {}, realtime_ticks, mode="realtime", hog=True)
        _sensor_rows("realtime|cpu hog", "-", o)
        o = fi.run_imu_realtime({}, args.seconds, hog=True)
        _row("imu stream, real time", "cpu hog", "-", o["valid"], o["wrong"], o["max_err_deg"],
             f"max age {1e3 * o['max_age_s']:.1f} ms")
        o = fi.run_daq_realtime({}, args.seconds, hog=True)
        _row("daq stream, real time", "cpu hog", "-", o["valid"], o["wrong"], o["max_err_n"],
             f"max age {1e3 * o['max_age_s']:.1f} ms, pty dropped {o['dropped_bytes']} B")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
