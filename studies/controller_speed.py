"""Issue 28: per-call cost of BatchPostureController.step before and after the numba port, in
one run, and the kernels' compile times.

"before" is the numpy/Python implementation of commit e0ff118 (``git show
e0ff118:hexapod_gym/control/batch.py``, loaded as a private module; it uses the unchanged
numpy blocks of hexapod_gym.control), "after" the package's BatchPostureController. Both are
stepped on the same sensor readings, recorded from ``PhantomXPosture-v0`` walking the default
Table E.1 scene (walking parameters, compensated), every robot with its own small foot z
residual; the goals of the two are checked equal. Time per call, wall (perf_counter) and CPU
(process_time, less disturbed by other load on the machine), each the best of ``--repeats``,
after a warm-up (the kernels compiled or loaded from the cache).

``--compile-times`` also measures, each in a fresh interpreter, the first step's time with an
empty NUMBA_CACHE_DIR (cold: numba compiles and writes the cache) and again with that cache
(cached start: the kernels are loaded).

    PYTHONPATH=$PWD python studies/controller_speed.py [--robots 1 16 64] [--compile-times]
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import add_out, tee

ROOT = Path(__file__).resolve().parents[1]
BEFORE_COMMIT = "e0ff118"


def load_before():
    """The BatchPostureController class of commit e0ff118, as a private module."""
    src = subprocess.run(["git", "show", f"{BEFORE_COMMIT}:hexapod_gym/control/batch.py"],
                         cwd=ROOT, check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "batch_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("_batch_before", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod.BatchPostureController


def record(steps: int):
    import gymnasium as gym

    import hexapod_gym.envs  # noqa: F401 - registers PhantomXPosture-v0

    env = gym.make("PhantomXPosture-v0").unwrapped
    env.reset(seed=0)
    readings = []
    for _ in range(steps):
        readings.append(env.last_sensor_reading)
        env.step(np.zeros(6, np.float32))
    out = (readings, env.controller_params, env.controller_mode, env.control_period_s,
           env.command)
    env.close()
    return out


def time_steps(cls, n: int, readings, params, mode, period, cmd, repeats: int):
    """Best (wall, CPU) seconds per step call of cls(params, mode, period, n) over the
    readings, and the goals of the last repeat."""
    res = [np.full(6, 1e-3 * i) for i in range(n)]
    wall = cpu = np.inf
    goals = []
    for _ in range(repeats):
        c = cls(params, mode, period, n)
        goals = []
        t0, c0 = time.perf_counter(), time.process_time()
        for ticks, imu, forces in readings:
            goals.append(c.step(np.broadcast_to(ticks, (n, 18)), [imu] * n,
                                np.broadcast_to(forces, (n, 6, 3)), [cmd] * n,
                                delta_z_residual_m=res))
        wall = min(wall, (time.perf_counter() - t0) / len(readings))
        cpu = min(cpu, (time.process_time() - c0) / len(readings))
    return (wall, cpu), np.asarray(goals)


_FIRST_STEP = """
import time
t0 = time.perf_counter()
import numpy as np
from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.posture_controller import BatchPostureController
from hexapod_gym.control import PostureController
t1 = time.perf_counter()
for params in ("walking", "standing"):
    b = BatchPostureController(params, "compensated", 0.01, 2)
    stand = PostureController(params).standing_goal_ticks()
    b.step(np.tile(stand, (2, 1)), [ImuReading(np.array([1.0, 0, 0, 0]), np.zeros(3), 0.0)] * 2,
           np.full((2, 6, 3), 3.0))
t2 = time.perf_counter()
print(f"{t1 - t0:.3f} {t2 - t1:.3f}")
"""


def compile_times() -> tuple[tuple[float, float], tuple[float, float]]:
    """((import s, first steps s) cold, (same) cached), each in a fresh interpreter."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        out = []
        for _ in range(2):
            r = subprocess.run([sys.executable, "-c", _FIRST_STEP], env=env, cwd=ROOT,
                               check=True, capture_output=True, text=True)
            a, b = r.stdout.split()[-2:]
            out.append((float(a), float(b)))
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--robots", type=int, nargs="+", default=[1, 16, 64])
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--compile-times", action="store_true")
    add_out(ap, "controller_speed")
    args = ap.parse_args()
    with tee(args.out):
        _study(args)


def _study(args) -> None:
    from hexapod_gym.control.posture_controller import BatchPostureController as After

    Before = load_before()
    readings, params, mode, period, cmd = record(args.steps)
    time_steps(After, 2, readings[:5], params, mode, period, cmd, 1)  # compile / load
    print(f"BatchPostureController.step, {params.mode} params, {mode}, {args.steps} ticks of "
          f"the recorded Table E.1 walk, best of {args.repeats}; us per call (per robot)")
    print(f"{'robots':>6} {'clock':>5} {'before e0ff118':>22} {'after (numba)':>20} "
          f"{'ratio':>7}")
    for n in args.robots:
        tb, gb = time_steps(Before, n, readings, params, mode, period, cmd, args.repeats)
        ta, ga = time_steps(After, n, readings, params, mode, period, cmd, args.repeats)
        np.testing.assert_array_equal(ga, gb)
        for j, clock in enumerate(("wall", "cpu")):
            b, a = 1e6 * tb[j], 1e6 * ta[j]
            print(f"{n:>6} {clock:>5} {b:>12.1f} ({b / n:>7.1f}) {a:>10.1f} ({a / n:>6.1f}) "
                  f"{b / a:>6.1f}x")
    if args.compile_times:
        (ci, cs), (wi, ws) = compile_times()
        print(f"load average {os.getloadavg()[0]:.2f}; first steps (walking + standing) in a "
          f"fresh interpreter: cold (empty "
              f"NUMBA_CACHE_DIR) {cs:.1f} s, cached {ws:.2f} s (imports {ci:.1f} / {wi:.1f} s)")


if __name__ == "__main__":
    main()
