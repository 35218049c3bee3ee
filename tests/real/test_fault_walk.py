"""The walking robot under faults (issue 13), a short version of studies/fault_walk.py: with
``redundant_reads: alternate`` (what auto picks at 100 Hz on a USB2AX) and 5 % of every
device's replies hit by line noise and 5 % dropped, the classical walk completes with its
tilt near the fault-free walk's, and a servo that went invalid is back on the next tick."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "studies"))

import fault_walk


def test_alternate_reads_walk_under_faults_like_fault_free():
    base = fault_walk.walk(3.0, 0.0, reads="alternate")
    hit = fault_walk.walk(3.0, 0.05, reads="alternate")
    assert base["stop"] == hit["stop"] == "completed"
    assert base["held"] == 0 and base["ticks"] == hit["ticks"] == 300
    # about one held tick per fault (seen: 33 of 300); re-reading a servo only on its own
    # half's turn held it two ticks per fault
    assert 0 < hit["held"] < 0.15 * hit["ticks"], hit
    for k in ("rms_roll", "rms_pitch"):  # the full 8 s run: within 10 % (docs/reports/robot/fault_sweep.md)
        assert hit[k] < 1.2 * base[k], (k, base, hit)
    # A dropped reply's timeout runs on the wall clock, so the faulted walk takes one of a few
    # paths (seen: 0.211 and 0.251 m against 0.270 m fault-free, 78 and 93 %)
    assert hit["walked_m"] > 0.7 * base["walked_m"]
