"""The height step's worst steady-state error over run seeds, per candidate plant (issue 29).

The reproduction's height-step criterion (largest steady-state error <= 2 mm, §6.3.1.1) is
decided at the lowest setpoint, and today's plant meets it on seed 0 (1.93 mm) but not on most
other run seeds (docs/reports/identify_plant/height_sse_seeds_pybullet.md). A candidate plant is only worse than today's
on this figure if it is worse over seeds too, so this runs the full height step (the
reproduction report's form, compensated) on run seeds 0..N-1 for each plant and reports each
seed's largest error and the median.

    PYTHONPATH=. python studies/height_sse_seeds.py --seeds 5 --plants today '{"actuator__backlash_ticks": 12, "actuator__torque_limit": 576}'
"""

from __future__ import annotations

import argparse
import json
import statistics

from _report import add_out, tee

#: The criterion (§6.3.1.1) [mm].
CRITERION_MM = 2.0


def worst_errors(plant: str, seeds: int, engine: str) -> list[float]:
    """The height step's largest steady-state error [mm] on run seeds 0..seeds-1; ``plant``:
    "today" (the nominal plant) or a JSON object of plant-search knobs."""
    from hexapod_gym.scenarios.runner import run_scenario

    opts = {} if plant == "today" else {"plant": plant}
    return [float(run_scenario("height_step", "compensated", seed=s, engine=engine,
                               **opts).metrics["sse_max_abs_mm"]) for s in range(seeds)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", nargs="+", default=["today"], metavar="PLANT",
                    help='"today" or JSON objects of plant-search knobs')
    ap.add_argument("--seeds", type=int, default=5, help="run seeds 0..N-1 (default 5)")
    ap.add_argument("--engine", default="pybullet", choices=("pybullet", "mujoco"))
    add_out(ap, "height_sse_seeds")
    args = ap.parse_args(argv)
    if args.seeds < 1:
        ap.error("--seeds must be >= 1")
    for p in args.plants:
        if p != "today":
            try:
                json.loads(p)
            except json.JSONDecodeError as exc:
                ap.error(f"plant {p!r} is not JSON: {exc}")
    with tee(args.out, f"height_sse_seeds_{args.engine}.md"):
        print(f"The height step's largest steady-state error [mm] ({args.engine}, compensated, "
              f"the reproduction's full form), run seeds 0-{args.seeds - 1}; criterion <= "
              f"{CRITERION_MM:g} mm.\n")
        print("| plant | per seed | median | seeds within the criterion |")
        print("|---|---|---|---|")
        out = {}
        for p in args.plants:
            errs = worst_errors(p, args.seeds, args.engine)
            med = statistics.median(errs)
            ok = sum(e <= CRITERION_MM for e in errs)
            out[p] = errs
            print(f"| {p} | {', '.join(f'{e:.2f}' for e in errs)} | {med:.2f} | "
                  f"{ok} of {len(errs)} |")
        (args.out / f"height_sse_seeds_{args.engine}.json").write_text(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
