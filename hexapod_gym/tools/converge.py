"""Physics-rate convergence study: which physics rate is fine enough?

Runs the same open-loop tripod shuffle (``hexapod_gym.tools.scripted``) on flat ground at several
physics rates with noiseless sensors and compares the trajectories with the finest rate:
body height [mm], roll and pitch [deg] and the foot-force readings [N], RMS over the run.
The default physics rate of :class:`hexapod_gym.backends.config.SimConfig` is the coarsest rate whose
errors stay below 0.5 mm, 0.1 deg and 0.2 N.

``--back-emf explicit implicit`` runs each rate with the AX-12A's speed term in the explicit
torque and as MuJoCo's implicitly integrated joint damping (:attr:`SimConfig.back_emf`, MuJoCo
only). The reference is always the finest rate with the explicit term (the model both modes
approximate; run once more when ``explicit`` is not among the modes).

Rates are given as ``--rates`` [Hz] or as ``--steps-ms`` (physics step [ms], rate = 1000 /
step). The servo loop advances whole physics steps (``SimConfig``: ``control_period_s x
physics_hz`` must be a whole number, the substeps of one control period), so with the 10 ms
control period a step must be 10 ms / n: 5, 3.33, 2.5, 2, ... ms (200, 300, 400, 500, ... Hz).
A step that does not divide it (4 ms: 2.5 substeps) is refused before anything runs.

    python -m hexapod_gym.tools.converge [--seconds 4] [--rates 200 500 1000 2000 4000 |
                                         --steps-ms 5 2 0.25] [--engine pybullet|mujoco]
                                         [--back-emf explicit [implicit]] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from hexapod_gym._command import UsageError, positive_float, standalone
from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.config import BACK_EMF_MODES, SimConfig
from hexapod_gym.backends.engines import ENGINES, make_sim_backend
from hexapod_gym.control.posture import roll_pitch_from_quaternion
from hexapod_gym.tools.scripted import shuffle_goal_ticks

THRESHOLDS = {"height_mm": 0.5, "tilt_deg": 0.1, "force_n": 0.2}
#: A run whose body tilts beyond this [deg] fell (the shuffle itself tilts < 1 deg).
FELL_TILT_DEG = 45.0


def roll_pitch_deg(quat_wxyz: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (nose down positive) of {B} [deg]."""
    roll, pitch = roll_pitch_from_quaternion(quat_wxyz)
    return float(np.degrees(roll)), float(np.degrees(pitch))


def shuffle_at_rate(physics_hz: float, seconds: float, seed: int = 0,
                    engine: str = "pybullet", back_emf: str = "explicit",
                    ) -> tuple[dict[str, np.ndarray], float, float]:
    """The tripod shuffle at ``physics_hz``: body height [m], roll/pitch [deg] and foot z forces
    [N] per control tick, and the simulated s per wall s and per CPU s (this process)."""
    cfg = SimConfig(physics_hz=physics_hz, back_emf=back_emf).noiseless()
    backend = make_sim_backend(engine, cfg, seed=seed)
    n = round(seconds / cfg.control_period_s)
    h, rp, f = np.empty(n), np.empty((n, 2)), np.empty((n, 6))
    h[:], rp[:], f[:] = np.nan, np.nan, np.nan
    t0, c0 = time.perf_counter(), time.process_time()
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
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    backend.close()
    return {"height": h, "tilt": rp, "force": f}, seconds / wall, seconds / max(cpu, 1e-9)


def physics_rate_error(hz: float, control_period_s: float = 0.01) -> str | None:
    """Why ``hz`` is not a physics rate SimConfig takes (None if it is): the control period
    must be a whole number of physics steps; names the nearest steps that divide it."""
    try:
        SimConfig(physics_hz=hz, control_period_s=control_period_s)
    except ValueError as exc:
        ratio = control_period_s * hz
        lo, hi = max(1, math.floor(ratio)), max(1, math.ceil(ratio))
        near = sorted({1e3 * control_period_s / k for k in (lo, hi)}, reverse=True)
        return (f"{exc}: a {1e3 / hz:g} ms step is {ratio:g} physics steps per "
                f"{1e3 * control_period_s:g} ms control period, and the servo loop advances "
                f"whole steps; the nearest steps that divide it are "
                f"{' and '.join(f'{s:.4g} ms' for s in near)}")
    return None


def rms_errors(run: dict[str, np.ndarray], ref: dict[str, np.ndarray]) -> dict[str, float]:
    """RMS differences of one run to the reference: height [mm], roll/pitch [deg], foot z [N]
    (NaN where the run diverged)."""
    return {
        "height_mm": float(1e3 * np.sqrt(np.mean((run["height"] - ref["height"]) ** 2))),
        "tilt_deg": float(np.sqrt(np.mean((run["tilt"] - ref["tilt"]) ** 2))),
        "force_n": float(np.sqrt(np.mean((run["force"] - ref["force"]) ** 2))),
    }


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym converge``."""
    ap.add_argument("--seconds", type=positive_float, default=4.0, help="simulated s per rate")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--rates", type=positive_float, nargs="+", default=None,
                       help="physics rates [Hz] (default 200 500 1000 2000 4000)")
    which.add_argument("--steps-ms", type=positive_float, nargs="+", default=None,
                       help="physics steps [ms] instead of rates (each must divide the 10 ms "
                            "control period)")
    ap.add_argument("--engine", choices=ENGINES, default="pybullet", help="physics engine")
    ap.add_argument("--back-emf", choices=BACK_EMF_MODES, nargs="+", default=["explicit"],
                    help="the servos' back-EMF as explicit torque and/or implicit joint "
                         "damping (MuJoCo only; SimConfig.back_emf)")
    ap.add_argument("--json", default=None, metavar="PATH", help="also write the rows as JSON")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.tools.converge``: the same as ``hexapod-gym converge``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym converge",
                      description="physics-rate convergence study")


def _snap_rate(hz: float, control_period_s: float = 0.01) -> float:
    """``hz`` moved onto the rate of a whole number of substeps per control period when it is
    within 0.1 % of a substep of one (a step in ms typed to a few digits), else unchanged."""
    n = control_period_s * hz
    return round(n) / control_period_s if abs(n - round(n)) < 1e-3 * max(1.0, n) else hz


def _rates(args: argparse.Namespace) -> list[float]:
    if args.steps_ms is not None:
        # a step given to a few digits (3.333 ms) is the whole-substep rate it rounds to
        rates, option = [_snap_rate(1e3 / ms) for ms in args.steps_ms], "--steps-ms"
    else:
        rates, option = list(args.rates or [200, 500, 1000, 2000, 4000]), "--rates"
    for hz in rates:  # bad rates fail before anything runs
        why = physics_rate_error(hz)
        if why is not None:
            raise UsageError(f"{option}: {why}")
    return sorted(set(rates))


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym converge``: one tripod shuffle per rate (and back-EMF mode), RMS
    differences to the finest rate with the explicit back-EMF."""
    rates = _rates(args)
    modes = list(dict.fromkeys(args.back_emf))
    if "implicit" in modes and args.engine != "mujoco":
        raise UsageError("--back-emf implicit needs --engine mujoco (PyBullet has no "
                         "implicitly integrated joint damping)")
    results: dict[tuple[str, float], tuple] = {}
    ref_key = ("explicit", rates[-1])
    runs = [(m, hz) for m in modes for hz in rates]
    if ref_key not in runs:
        runs.insert(0, ref_key)
    for mode, hz in runs:
        print(f"running {hz:.0f} Hz, back-EMF {mode} ...", flush=True)
        results[(mode, hz)] = shuffle_at_rate(hz, args.seconds, engine=args.engine,
                                              back_emf=mode)
    ref = results[ref_key][0]
    print(f"\n{args.engine}, reference: {rates[-1]:.0f} Hz with explicit back-EMF; RMS "
          f"differences over {args.seconds:g} s of tripod shuffle")
    rows, table = [], []
    for mode in modes:
        for hz in rates:
            r, speed, cpu_speed = results[(mode, hz)]
            row = {"physics_hz": hz, "step_ms": 1e3 / hz, "back_emf": mode,
                   "sim_s_per_wall_s": speed, "sim_s_per_cpu_s": cpu_speed,
                   "diverged": not bool(np.all(np.isfinite(r["height"]))),
                   # tipped over (MuJoCo's explicit 5 ms step flips the robot without a
                   # divergence warning): a tilt no shuffle on flat ground comes near
                   "fell": bool(np.nanmax(np.abs(r["tilt"]), initial=0.0) > FELL_TILT_DEG)}
            head = [f"{hz:.0f}", f"{1e3 / hz:.3g}", mode]
            speeds = [f"{speed:.2f}", f"{cpu_speed:.2f}"]
            if row["diverged"]:
                row.update(converged=False)
                table.append([*head, "diverged", "", "", *speeds, "diverged"])
            else:
                err = rms_errors(r, ref)
                ok = all(err[k] < THRESHOLDS[k] for k in THRESHOLDS)
                row.update(err, converged=ok)
                verdict = " ".join(w for w, c in (("converged", ok), ("fell", row["fell"])) if c)
                table.append([*head, f"{err['height_mm']:.3f}", f"{err['tilt_deg']:.3f}",
                              f"{err['force_n']:.3f}", *speeds, verdict])
            rows.append(row)
    print(markdown_table(["physics [Hz]", "step [ms]", "back-EMF", "height [mm]",
                          "roll/pitch [deg]", "foot force z [N]", "sim s / wall s",
                          "sim s / CPU s", "verdict"], table))
    if args.json:
        out = {"engine": args.engine, "seconds": args.seconds,
               "reference": {"physics_hz": rates[-1], "back_emf": "explicit"},
               "thresholds": THRESHOLDS,
               "command": "hexapod-gym converge " + " ".join(getattr(args, "command_argv", [])),
               "rows": rows}
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
            fh.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
