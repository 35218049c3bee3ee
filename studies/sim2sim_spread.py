"""Are the sim-to-sim disagreements larger than what a physically insignificant change does
within one engine? (issue 17, docs/reports/sim2sim/disagreements.md)

``hexapod-gym sim2sim`` compares one run per variant in each engine. For the metrics that came
out of tolerance (``docs/reports/sim2sim/sim2sim.json``, ``ok: false``), this reruns the variant in
both engines under small perturbations that no experiment controls:

- the run seed (sensor noise and bias of the IMU and the foot-force DAQ);
- for the walks, the start position moved by +-2 mm forward and sideways (a foot placement
  change of the same size; the terrain stays the same).

and reports, per engine, each metric's spread (min..max over the perturbations) beside the
cross-engine difference. A disagreement no larger than the within-engine spread is a property
of the scenario (a foot that lands on a block edge or just beside it), not a modelling bug.

    PYTHONPATH=. python studies/sim2sim_spread.py [--seeds 3] [--jobs 2]
        [--out docs/reports/sim2sim/disagreements]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.engines import ENGINES, engine_versions
from hexapod_gym.benchmark.sim2sim import _terrain_seed_of, extra_metrics
from hexapod_gym.episode.experiments import plan
from hexapod_gym.scenarios.runner import RunRequest, plan_runs, run_many, variant_label

#: Start offsets [m] of the walking perturbations (dx, dy), added to the variant's own.
START_OFFSETS_M = ((0.0, 0.0), (0.002, 0.0), (0.004, 0.0), (0.0, 0.002), (0.0, -0.002))


def off_cases(path: Path) -> dict[tuple[str, str], list[str]]:
    """(scenario, variant) -> metrics that sim2sim judged off, from its JSON."""
    rows = json.loads(path.read_text())
    out: dict[tuple[str, str], list[str]] = {}
    for r in rows:
        if r["ok"] is False:
            out.setdefault((r["scenario"], r["variant"]), []).append(r["metric"])
    return out


def variant_request(name: str, variant: str, seed: int = 0) -> RunRequest:
    """The compensated run of ``name``'s variant labelled ``variant`` (terrain of run seed
    ``seed``, as sim2sim runs it)."""
    for r in plan_runs(name, "compensated", seed, all_variants=True):
        spec, opts, _ = plan(r.name, r.seed, **r.options)
        if variant_label(spec, opts, r.seed) == variant:
            return replace(r, options={**_terrain_seed_of(r, seed), **r.options})
    raise SystemExit(f"no variant {variant!r} of {name}")


def perturbed(base: RunRequest, seeds: int) -> list[tuple[str, RunRequest]]:
    """(label, request) of every perturbation of ``base``."""
    out = [(f"seed{k}", replace(base, seed=base.seed + k)) for k in range(seeds)]
    if base.name.startswith("walk_"):
        dx0 = float(base.options.get("start_dx_m", 0.0))
        dy0 = float(base.options.get("start_dy_m", 0.0))
        for dx, dy in START_OFFSETS_M[1:]:
            opts = {**base.options, "start_dx_m": dx0 + dx, "start_dy_m": dy0 + dy}
            out.append((f"start{1000 * dx:+.0f}mm,{1000 * dy:+.0f}mm", replace(base, options=opts)))
    return out


def shank_split(res) -> dict[str, float]:
    """Leg links other than the feet resting on the terrain (block edges), and the roll then:
    the fraction of the run a shank carries > 1 N, its share of the support, and the RMS roll
    [deg] with and without a loaded shank."""
    t = np.asarray(res.trace.t_s)
    roll = np.rad2deg(np.asarray(res.trace.roll_rad))
    shank = np.interp(t, res.signals["t_s"], res.signals["shank_load_n"])
    on = shank > 1.0
    k = int(np.argmax(np.abs(roll)))
    window = np.abs(t - t[k]) <= 0.3
    return {"shank_time_frac": float(on.mean()),
            "shank_load_share": float(res.metrics.get("shank_load_share", np.nan)),
            "rms_roll_shank_loaded_deg": float(np.sqrt(np.mean(roll[on] ** 2))) if on.any()
            else float("nan"),
            "rms_roll_otherwise_deg": float(np.sqrt(np.mean(roll[~on] ** 2))),
            "max_roll_t_s": float(t[k]),
            "shank_load_max_within_0.3s_of_max_roll_n": float(shank[window].max())}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--report", type=Path, default=Path("docs/reports/sim2sim/sim2sim.json"),
                    help="sim2sim JSON whose off metrics are studied")
    ap.add_argument("--seeds", type=int, default=3, help="run seeds per variant and engine")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path("results/sim2sim/disagreements"))
    args = ap.parse_args(argv)
    cases = off_cases(args.report)
    if not cases:
        print("no metric off in the report: nothing to study")
        return 0
    plan_list: list[tuple[tuple[str, str], str, str, RunRequest]] = []
    for (name, variant) in cases:
        base = variant_request(name, variant)
        for label, req in perturbed(base, args.seeds):
            for e in ENGINES:
                plan_list.append(((name, variant), label, e, replace(req, engine=e)))
    print(f"{len(plan_list)} runs", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    results = run_many([p[3] for p in plan_list], jobs=args.jobs, progress=True)
    table: dict = {}
    shanks: dict = {}
    for (case, label, engine, _), res in zip(plan_list, results):
        if label == "seed0" and case[0].startswith("walk_"):
            shanks.setdefault(f"{case[0]}/{case[1]}", {})[engine] = shank_split(res)
        metrics = {**res.metrics, **extra_metrics(res)}
        for m in cases[case]:
            table.setdefault(f"{case[0]}/{case[1]}", {}).setdefault(m, {}).setdefault(
                engine, {})[label] = float(metrics[m])
    command = " ".join(argv if argv is not None else sys.argv[1:])
    versions = ", ".join(f"{e} {v}" for e, v in engine_versions().items())
    lines = ["# Sim-to-sim disagreements against within-engine spread", "",
             f"`PYTHONPATH=. python studies/sim2sim_spread.py {command}`", "",
             f"Engines: {versions}.", "",
             (f"Perturbations per engine: run seeds 0..{args.seeds - 1} (sensor noise), and for "
              "the walks the start moved 2 and 4 mm back and 2 mm to either side (seed 0)."), ""]
    verdicts, metric_rows = {}, []
    for run, mets in table.items():
        for m, per in mets.items():
            pb, mj = per["pybullet"], per["mujoco"]
            pv, mv = np.array(list(pb.values())), np.array(list(mj.values()))
            diff = mj["seed0"] - pb["seed0"]
            spread = max(np.ptp(pv), np.ptp(mv))
            overlap = bool(pv.min() <= mv.max() and mv.min() <= pv.max())
            verdicts[f"{run} {m}"] = {"pybullet": pb, "mujoco": mj, "difference": diff,
                                      "spread": spread, "overlap": overlap}
            metric_rows.append([run, m, f"{pb['seed0']:.3g}", f"{pv.min():.3g}..{pv.max():.3g}",
                                f"{mj['seed0']:.3g}", f"{mv.min():.3g}..{mv.max():.3g}",
                                f"{diff:+.3g}", f"{spread:.3g}", "yes" if overlap else "no"])
    lines.append(markdown_table(["run", "metric", "PyBullet nominal", "PyBullet min..max",
                                 "MuJoCo nominal", "MuJoCo min..max", "engine difference",
                                 "spread within an engine", "ranges overlap"], metric_rows))
    lines += ["", "Shanks on block edges (seed 0; a leg link other than the foot carrying > 1 N):",
              "", markdown_table(
                  ["run", "engine", "time with a shank loaded", "shank share of the support",
                   "RMS roll, shank loaded [deg]", "RMS roll otherwise [deg]", "max roll at [s]",
                   "max shank load within 0.3 s of it [N]"],
                  [(run, engine, f"{100 * v['shank_time_frac']:.1f} %",
                    f"{100 * v['shank_load_share']:.1f} %", f"{v['rms_roll_shank_loaded_deg']:.2f}",
                    f"{v['rms_roll_otherwise_deg']:.2f}", f"{v['max_roll_t_s']:.2f}",
                    f"{v['shank_load_max_within_0.3s_of_max_roll_n']:.1f}")
                   for run, per in shanks.items() for engine, v in per.items()])]
    lines += ["", f"{len(plan_list)} runs, wall {time.perf_counter() - t0:.0f} s."]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "spread.md").write_text("\n".join(lines) + "\n")
    (args.out / "spread.json").write_text(json.dumps({"metrics": verdicts, "shanks": shanks},
                                                     indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
