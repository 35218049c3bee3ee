"""Timing helpers shared by the speed measurements: wall and CPU clocks, one-core pinning,
per-iteration loop statistics and a one-line machine summary."""

from __future__ import annotations

import contextlib
import os
import platform
import time
from collections.abc import Iterator, Sequence

import numpy as np


def clock() -> tuple[float, float]:
    """(wall, CPU of this process) time stamps [s] for :func:`since`."""
    return time.perf_counter(), time.process_time()


def since(t0: tuple[float, float]) -> np.ndarray:
    """(wall, CPU) seconds since ``t0`` (from :func:`clock`); speeds divide by both."""
    return np.array([time.perf_counter() - t0[0], time.process_time() - t0[1]])


def pin_to_one_core() -> set[int] | None:
    """Pin this process to its lowest allowed core; returns the previous affinity (None where
    the platform cannot pin)."""
    if hasattr(os, "sched_setaffinity"):
        try:
            before = os.sched_getaffinity(0)
            os.sched_setaffinity(0, {min(before)})
            return before
        except OSError:
            pass
    return None


@contextlib.contextmanager
def one_core() -> Iterator[None]:
    """Run the block pinned to one core, then restore the previous affinity."""
    affinity = pin_to_one_core()
    try:
        yield
    finally:
        if affinity is not None:
            os.sched_setaffinity(0, affinity)


def loop_stats(dts: Sequence[float]) -> dict:
    """Iterations, rate [Hz], mean and 99th-percentile duration [ms] of loop times [s]."""
    a = np.asarray(dts, dtype=float)
    if a.size == 0:
        raise ValueError("no loop iterations were timed")
    return {"iterations": int(a.size), "rate_hz": float(1.0 / a.mean()),
            "mean_ms": 1e3 * float(a.mean()), "p99_ms": 1e3 * float(np.percentile(a, 99))}


def machine_summary() -> str:
    """``<processor>, <n> cores, python <version>``."""
    return (f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
            f"python {platform.python_version()}")
