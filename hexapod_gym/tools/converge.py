"""Physics-rate convergence study: which physics rate is fine enough?

Runs the same open-loop tripod shuffle (``hexapod_gym.tools.scripted``) on flat ground at several
physics rates with noiseless sensors and compares the trajectories with the finest rate:
body height [mm], roll and pitch [deg] and the foot-force readings [N], RMS over the run.
The default physics rate of :class:`hexapod_gym.backends.sim.SimConfig` is the coarsest rate whose
errors stay below 0.5 mm, 0.1 deg and 0.2 N.

    python -m hexapod_gym.tools.converge [--seconds 4] [--rates 200 500 1000 2000 4000]
                                         [--engine pybullet|mujoco]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hexapod_gym._command import UsageError, positive_float, standalone
from hexapod_gym.backends.engines import ENGINES, make_sim_backend
from hexapod_gym.backends.sim import SimConfig
from hexapod_gym.control.posture import roll_pitch_from_quaternion
from hexapod_gym.tools.scripted import shuffle_goal_ticks

THRESHOLDS = {"height_mm": 0.5, "tilt_deg": 0.1, "force_n": 0.2}


def roll_pitch_deg(quat_wxyz: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (nose down positive) of {B} [deg]."""
    roll, pitch = roll_pitch_from_quaternion(quat_wxyz)
    return float(np.degrees(roll)), float(np.degrees(pitch))


def shuffle_at_rate(physics_hz: float, seconds: float, seed: int = 0,
                    engine: str = "pybullet") -> tuple[dict[str, np.ndarray], float]:
    """The tripod shuffle at ``physics_hz``: body height [m], roll/pitch [deg] and foot z forces
    [N] per control tick, and the simulated s per wall s."""
    cfg = SimConfig(physics_hz=physics_hz).noiseless()
    backend = make_sim_backend(engine, cfg, seed=seed)
    n = round(seconds / cfg.control_period_s)
    h, rp, f = np.empty(n), np.empty((n, 2)), np.empty((n, 6))
    h[:], rp[:], f[:] = np.nan, np.nan, np.nan
    t0 = time.perf_counter()
    for i in range(n):
        backend.write_goal_ticks(shuffle_goal_ticks(backend.time_s))
        try:
            backend.step()
        except RuntimeError:  # MuJoCo: the state blew up (and was reset): diverged
            break
        pos, quat = backend.true_base_pose()
        h[i] = pos[2]
        rp[i] = roll_pitch_deg(quat)
        f[i] = backend.read_foot_forces_n()[:, 2]
    wall = time.perf_counter() - t0
    backend.close()
    return {"height": h, "tilt": rp, "force": f}, seconds / wall


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym converge``."""
    ap.add_argument("--seconds", type=positive_float, default=4.0, help="simulated s per rate")
    ap.add_argument("--rates", type=positive_float, nargs="+",
                    default=[200, 500, 1000, 2000, 4000], help="physics rates [Hz]")
    ap.add_argument("--engine", choices=ENGINES, default="pybullet", help="physics engine")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.tools.converge``: the same as ``hexapod-gym converge``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym converge",
                      description="physics-rate convergence study")


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym converge``: one tripod shuffle per rate, RMS differences to the fastest."""
    rates = sorted(args.rates)
    for hz in rates:  # bad rates fail before anything runs
        try:
            SimConfig(physics_hz=hz)
        except ValueError as exc:
            raise UsageError(f"--rates: {exc}") from None
    results = {}
    for hz in rates:
        print(f"running {hz:.0f} Hz ...", flush=True)
        results[hz] = shuffle_at_rate(hz, args.seconds, engine=args.engine)
    ref = results[rates[-1]][0]
    print(f"\n{args.engine}, reference: {rates[-1]:.0f} Hz; RMS differences over {args.seconds:g} s of tripod shuffle")
    print("| physics [Hz] | height [mm] | roll/pitch [deg] | foot force z [N] | sim s / wall s |")
    print("|---|---|---|---|---|")
    for hz in rates:
        r, speed = results[hz]
        if not np.all(np.isfinite(r["height"])):
            print(f"| {hz:.0f} | diverged | | | {speed:.2f} |")
            continue
        dh = 1e3 * np.sqrt(np.mean((r["height"] - ref["height"]) ** 2))
        dt = np.sqrt(np.mean((r["tilt"] - ref["tilt"]) ** 2))
        df = np.sqrt(np.mean((r["force"] - ref["force"]) ** 2))
        ok = dh < THRESHOLDS["height_mm"] and dt < THRESHOLDS["tilt_deg"] and df < THRESHOLDS["force_n"]
        print(f"| {hz:.0f} | {dh:.3f} | {dt:.3f} | {df:.3f} | {speed:.2f} |{' converged' if ok else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
