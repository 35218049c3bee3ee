"""Can one controller-side term give the robot's three step responses at once? (issue 29)

The plant search meets neither the height step's rise (0.9 s measured, §6.3.1.1) nor the
attitude steps' (0.5 s, §6.3.1.2) with their overshoots: quasi-statically the height follows
the force controllers' integrators (rise ~ 1 / (K_I K_z), studies/height_rise_gains.py), and
each attitude step is a jump through the proportional path (K_P times the legs' stiffness)
and a creep through the integrators (K_I / K_P = 1.4 1/s, studies/attitude_step_traces.py).
The robot's loop integrated and stepped at a period of its own ("usually 50-100 Hz", §6.1.4.2),
so its effective K_I and K_P on our servos are a controller-side unknown. This runs the quick
height, roll and pitch steps with Table 6.2's standing K_I and K_P scaled over a grid, on the
nominal plant and (``--plant trial133``) on the foam search's best, and prints each run's
rise, overshoot and steady-state error beside the dissertation's, with the issue's goals
(rise within 1.3x, overshoot <= 5 %) marked. ``--full`` runs the report's full forms (every
setpoint of §6.3.1, the lowest height among them) instead of the quick ones, and marks the
reproduction criterion on the height step's worst steady-state error (<= 2 mm) too;
``--k-i`` / ``--k-p`` give the grid.

    PYTHONPATH=. python studies/standing_gain_scales.py [--plant nominal|trial133] [--workers 2]
        [--full] [--k-i 1.25 1.5] [--k-p 0.25 0.35]
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _report import add_out, tee

ROOT = Path(__file__).resolve().parents[1]
FOAM_BEST = ROOT / "docs" / "reports" / "identify_plant" / "foam" / "plant_identification.json"

#: K_I scales x K_P scales of Table 6.2's standing gains (K_I 7e-3 m/(N s), K_P 5e-3 m/N).
K_I_SCALES = (1.0, 1.25, 1.5, 2.0)
K_P_SCALES = (1.0, 0.5, 0.25)
#: The step tests and what the dissertation measured (rise [s], §6.3.1.1-2: "no overshoot",
#: "little overshoot"; the issue's goals: rise within 1.3x, overshoot <= 5 %).
STEPS = {"height_step": 0.9, "roll_step": 0.5, "pitch_step": 0.5}
RISE_FACTOR = 1.3
OVERSHOOT_PCT = 5.0
#: The reproduction criterion on the height step's worst steady-state error [mm] (§6.3.1.1,
#: hexapod_gym.scenarios.dissertation: "steady-state error <= 2 mm"), checked with --full.
HEIGHT_SSE_MM = 2.0


def _plant_text(name: str) -> str | None:
    if name == "nominal":
        return None
    best = json.loads(FOAM_BEST.read_text())["best"]
    if name != f"trial{best['number']}":
        raise SystemExit(f"--plant: nominal or trial{best['number']} (the foam search's best), "
                         f"got {name!r}")
    return json.dumps(best["params"], sort_keys=True)


def _run(job: tuple[str, str | None, float, float, str, bool]) -> dict[str, float]:
    from hexapod_gym.scenarios.report import QUICK_OPTIONS
    from hexapod_gym.scenarios.runner import _run_request, plan_runs

    name, plant, scale_i, scale_p, engine, full = job
    opts = {**({} if full else QUICK_OPTIONS[name]), "force_loop_scales": json.dumps(
        {"standing_k_i": scale_i, "standing_k_p": scale_p})}
    if plant is not None:
        opts["plant"] = plant
    req = plan_runs(name, "compensated", 0, opts, engine=engine)[0]
    m = _run_request(req, False).metrics
    sse = m["sse_max_abs_mm"] if name == "height_step" else m["sse_max_abs_deg"]
    return {"rise_s": m["rise_time_median_s"], "overshoot_pct": m["overshoot_max_pct"],
            "sse": sse}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="mujoco", choices=("mujoco", "pybullet"))
    ap.add_argument("--plant", default="nominal",
                    help="nominal, or trial<N>: the foam search's best plant")
    ap.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--full", action="store_true",
                    help="the report's full forms (every setpoint) instead of the quick ones")
    ap.add_argument("--k-i", type=float, nargs="+", default=list(K_I_SCALES), metavar="S",
                    help=f"K_I scales (default {' '.join(map(str, K_I_SCALES))})")
    ap.add_argument("--k-p", type=float, nargs="+", default=list(K_P_SCALES), metavar="S",
                    help=f"K_P scales (default {' '.join(map(str, K_P_SCALES))})")
    add_out(ap, "standing_gain_scales")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error("--workers must be >= 1")
    if not all(s > 0 for s in args.k_i + args.k_p):
        ap.error("--k-i / --k-p: scales must be > 0")
    plant = _plant_text(args.plant)
    form = "_full" if args.full else ""
    with tee(args.out, f"standing_gain_scales_{args.plant}_{args.engine}{form}.txt"):
        return _study(args, plant)


def _study(args, plant: str | None) -> int:
    grid = [(si, sp) for sp in args.k_p for si in args.k_i]
    jobs = [(name, plant, si, sp, args.engine, args.full) for si, sp in grid for name in STEPS]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(_run, jobs))
    by = {(j[0], j[2], j[3]): r for j, r in zip(jobs, results)}
    form = "full form" if args.full else "quick form"
    sse_goal = (f"; with the full forms the height step's worst steady-state error <= "
                f"{HEIGHT_SSE_MM:g} mm too (the reproduction criterion)" if args.full else "")
    print(f"standing step tests, {form}, {args.engine}, plant {args.plant}; K_I, K_P of "
          f"Table 6.2 scaled. Rise [s] / overshoot [%] / steady-state error [mm or deg]; "
          f"'*' marks a step within the goals (rise <= {RISE_FACTOR}x the robot's, overshoot "
          f"<= {OVERSHOOT_PCT:g} %{sse_goal})")
    print("| K_I scale | K_P scale | " + " | ".join(
        f"{n.replace('_', ' ')} (robot {r:g} s)" for n, r in STEPS.items()) + " | all |")
    print("|---|---|" + "---|" * (len(STEPS) + 1))
    for si, sp in grid:
        cells, ok_all = [], True
        for name, robot in STEPS.items():
            r = by[(name, si, sp)]
            ok = r["rise_s"] <= RISE_FACTOR * robot and r["overshoot_pct"] <= OVERSHOOT_PCT
            if args.full and name == "height_step":
                ok &= r["sse"] <= HEIGHT_SSE_MM
            ok_all &= ok
            cells.append(f"{r['rise_s']:.2f} / {r['overshoot_pct']:.1f} / {r['sse']:.2f}"
                         + (" *" if ok else ""))
        print(f"| {si:g} | {sp:g} | " + " | ".join(cells) + f" | {'yes' if ok_all else ''} |",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
