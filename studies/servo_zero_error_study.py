"""The servos' zero errors against the dissertation's figures (issue 29, session 15).

``SimConfig.servo_zero_error_std_ticks`` puts each servo's zero a fixed error off the kinematic
model's joint zero, one robot per ``servo_zero_error_seed``. The plant sensitivity shows one
robot at the knob's edge; this runs every figure of ``hexapod-gym identify-plant`` (the
reproduction report's quick forms) on two plants - the nominal one and the foam search's best
(``docs/reports/identify_plant/foam/plant_identification.json``) - each with no error and with two
robots at each of ``--stds``, and prints the fit and held-out distances and the figures the
errors move most.

    PYTHONPATH=. python studies/servo_zero_error_study.py [--workers 2] \
        [--out results/servo_zero_error/study.json]

(10 plants, about 3.5 minutes with 2 workers.)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOAM_BEST = ROOT / "docs" / "reports" / "identify_plant" / "foam" / "plant_identification.json"
#: Figures printed per plant (the rest are in the JSON).
SHOWN = ("height_step_overshoot_pct", "pitch_step_rise_s", "walk_flat_roll_deg",
         "walk_flat_uncompensated_roll_deg", "table_e1_pitch_deg")


def run_one(job: tuple[str, dict, float, int]) -> dict:
    """Every figure of the plant ``base`` with zero errors of ``std`` ticks of robot ``robot``."""
    from hexapod_gym.identification import figures as fig
    from hexapod_gym.identification import plant_search as ps
    from hexapod_gym.scenarios.runner import _run_request

    label, base, std, robot = job
    names = [f.name for f in fig.FIGURES]
    results = []
    for req in ps.plant_requests({**base, "servo_zero_error_std_ticks": std}, names):
        plant = {**json.loads(req.options["plant"]), "servo_zero_error_seed": robot}
        req = dataclasses.replace(req, options={**req.options, "plant": json.dumps(plant)})
        results.append(_run_request(req, False))
    figures = fig.simulated_figures(results, names)
    return {"plant": label, "std_ticks": std, "robot": robot, "figures": figures,
            "fit_distance": fig.distance(figures, fig.FIT),
            "held_out_distance": fig.distance(figures, fig.HELD_OUT)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stds", type=float, nargs="+", default=[1.5, 3.0],
                    help="zero-error standard deviations [ticks] besides 0")
    ap.add_argument("--robots", type=int, default=2, help="robots (seeds) per deviation")
    ap.add_argument("--workers", type=int, default=2, help="processes")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "servo_zero_error" /
                    "study.json", help="where the rows go (JSON)")
    args = ap.parse_args(argv)
    if args.robots < 1 or args.workers < 1 or any(not 0 < s <= 16 for s in args.stds):
        ap.error("--robots and --workers must be >= 1, --stds in (0, 16]")
    from hexapod_gym.identification import plant_search as ps

    best = json.loads(FOAM_BEST.read_text())["best"]
    bases = {"nominal": {k: v for k, v in ps.nominal_plant().items()
                         if k != "servo_zero_error_std_ticks"},
             f"foam trial {best['number']}": best["params"]}
    jobs = [(label, base, 0.0, 0) for label, base in bases.items()]
    jobs += [(label, base, std, robot) for label, base in bases.items()
             for std in args.stds for robot in range(args.robots)]
    print(f"{len(jobs)} plants, {args.workers} workers")
    print("| plant | std [ticks] | robot | fit | held out | " + " | ".join(SHOWN) + " |")
    print("|---|---|---|---|---|" + "---|" * len(SHOWN))
    rows, t0 = [], time.perf_counter()
    with ProcessPoolExecutor(args.workers) as pool:
        for row in pool.map(run_one, jobs):
            rows.append(row)
            f = row["figures"]
            print(f"| {row['plant']} | {row['std_ticks']:g} | {row['robot']} | "
                  f"{row['fit_distance']:.3f} | {row['held_out_distance']:.3f} | "
                  + " | ".join(f"{f[k]:.3g}" for k in SHOWN) + " |", flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps({"rows": rows, "wall_s": time.perf_counter() - t0},
                                   indent=1) + "\n")
    print(f"{time.perf_counter() - t0:.0f} s; {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
