"""The classical controller's Table E.1 walks over many run seeds in both engines: the run by
run distribution behind the sim-to-sim means (issue 17, docs/reports/sim2sim/disagreements.md).

``hexapod-gym sim2sim --repeats 5`` put 8 of the 72 goal metrics out of tolerance, all on
Table E.1, with PyBullet's means above MuJoCo's. A mean over five runs of a max tilt is the
mean of a heavy-tailed quantity: this runs the four Table E.1 starts (compensated) over
``--seeds`` run seeds in each engine and reports, per engine,

- every run's max and RMS roll and pitch, max yaw, whether it left the platform, and the time
  a shank carries load;
- the medians (all runs, and per start) with the engines' relative difference;
- the runs that tip beyond 8 deg (the dissertation's compensated maxima are 6.0/6.4 deg), with
  Fisher's exact test of the two engines' rates;
- ``--cones``: MuJoCo's runs again with pyramidal friction cones (PyBullet's multibody
  friction is its implicit cone, which MuJoCo's default elliptic cone models);
- ``--blocks foam`` (the default, the scenario's since issue 29): the SPX 45 foam blocks
  (Appendix E-2's material); ``--blocks rigid``: the rigid boxes of docs/reports/sim2sim/tails.

    PYTHONPATH=. python studies/sim2sim_tails.py [--seeds 10] [--jobs 2] [--cones]
        [--blocks rigid] [--out docs/reports/sim2sim/tails]
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import time
from pathlib import Path

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.engines import engine_versions
from hexapod_gym.benchmark.sim2sim import requests
from hexapod_gym.episode.experiments import plan
from hexapod_gym.scenarios.runner import run_many, variant_label

#: Per-run metrics of the report: (key in ScenarioResult.metrics, column title).
COLUMNS = (("max_abs_roll_deg", "max roll"), ("max_abs_pitch_deg", "max pitch"),
           ("rms_roll_deg", "RMS roll"), ("rms_pitch_deg", "RMS pitch"),
           ("max_abs_yaw_deg", "max yaw"), ("off_platform", "off platform"),
           ("shank_load_time_frac", "shank loaded"))
#: A run "tips" when its max roll or pitch exceeds this [deg].
TIP_DEG = 8.0


def _require_fork(jobs: int, option: str) -> None:
    """``option`` patches this process's modules, which only forked workers inherit."""
    import multiprocessing

    if jobs > 1 and multiprocessing.get_start_method() != "fork":
        raise SystemExit(f"{option} patches this process's modules: it needs forked workers "
                         "(Linux) or --jobs 1")


def _runs(seeds: int, engine: str, jobs: int, cone: str | None = None,
          blocks: str = "foam") -> list[dict]:
    reqs = [dataclasses.replace(r, options={**r.options, "blocks": blocks})
            for r in requests(0, names=["walk_table_e1"], mode="compensated", repeats=seeds)
            if r.engine == engine]
    if cone is not None:  # worker processes fork from here: they inherit the patched default
        from hexapod_gym.backends import mujoco_backend

        _require_fork(jobs, "--cones")

        original = mujoco_backend.MujocoOptions
        mujoco_backend.MujocoOptions = functools.partial(original, cone=cone)
    try:
        results = run_many(reqs, jobs=jobs, progress=False)
    finally:
        if cone is not None:
            mujoco_backend.MujocoOptions = original
    out = []
    for req, res in zip(reqs, results):
        spec, opts, _ = plan(req.name, req.seed, **req.options)
        out.append({"seed": req.seed, "start": variant_label(spec, opts, req.seed),
                    **{k: float(res.metrics[k]) for k, _ in COLUMNS}})
    return out


def _fisher_p(a: int, n_a: int, b: int, n_b: int) -> float:
    from scipy.stats import fisher_exact

    return float(fisher_exact([[a, n_a - a], [b, n_b - b]])[1])


def _tips(runs: list[dict]) -> int:
    return sum(max(r["max_abs_roll_deg"], r["max_abs_pitch_deg"]) > TIP_DEG for r in runs)


def _median_rows(sets: dict[str, list[dict]], ref: str) -> list[str]:
    names = list(sets)
    starts = sorted({r["start"] for r in sets[ref]})
    out = []
    for start in ["all", *starts]:
        for key, title in COLUMNS[:5]:
            med = {n: float(np.median([r[key] for r in runs if start in ("all", r["start"])]))
                   for n, runs in sets.items()}
            rel = [f"{100 * (med[n] - med[ref]) / med[ref]:+.0f} %" for n in names if n != ref]
            out.append([start, title, *(f"{med[n]:.3g}" for n in names), *rel])
    return markdown_table(["start", "metric", *(f"{n} median" for n in names),
                           *(f"{n} vs {ref}" for n in names if n != ref)], out).splitlines()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="run seeds per start and engine")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--cones", action="store_true",
                    help="also MuJoCo with pyramidal friction cones")
    ap.add_argument("--blocks", default="foam", choices=("rigid", "foam"),
                    help="Table E.1 blocks: SPX 45 foam (the scenario's default since issue "
                         "29) or rigid (docs/reports/sim2sim/tails)")
    ap.add_argument("--out", type=Path, default=Path("results/sim2sim/tails"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    sets = {"PyBullet": _runs(args.seeds, "pybullet", args.jobs, blocks=args.blocks),
            "MuJoCo": _runs(args.seeds, "mujoco", args.jobs, blocks=args.blocks)}
    if args.cones:
        sets["MuJoCo pyramidal"] = _runs(args.seeds, "mujoco", args.jobs, cone="pyramidal",
                                         blocks=args.blocks)
    n = {k: len(v) for k, v in sets.items()}
    versions = ", ".join(f"{e} {v}" for e, v in engine_versions().items())
    command = " ".join(argv if argv is not None else sys.argv[1:])
    lines = ["# Table E.1 walks run by run in both engines", "",
             f"`PYTHONPATH=. python studies/sim2sim_tails.py {command}`", "",
             (f"Engines: {versions}. Classical controller (compensated), the four Table E.1 "
             f"starts, run seeds 0..{args.seeds - 1} (sensor noise), {args.blocks} blocks."), "",
             "## Medians", "", *_median_rows(sets, "PyBullet"), "",
             f"## Runs that tip beyond {TIP_DEG:g} deg (max roll or pitch)", ""]
    for name, runs in sets.items():
        tips = [r for r in runs if max(r["max_abs_roll_deg"], r["max_abs_pitch_deg"]) > TIP_DEG]
        off = sum(r["off_platform"] > 0 for r in runs)
        lines.append(f"- {name}: {len(tips)} of {n[name]} runs"
                     + (": " + ", ".join(f"{r['start']} seed {r['seed']} "
                                         f"({r['max_abs_roll_deg']:.1f} / "
                                         f"{r['max_abs_pitch_deg']:.1f} deg)" for r in tips)
                        if tips else "")
                     + f"; {off} runs left the platform.")
    pb, mj = sets["PyBullet"], sets["MuJoCo"]
    lines += ["", (f"Fisher's exact test, PyBullet vs MuJoCo tip rates: p = "
              f"{_fisher_p(_tips(pb), n['PyBullet'], _tips(mj), n['MuJoCo']):.3g}."), "",
              "## Every run", "",
              markdown_table(["engine", "start", "seed", *(t for _, t in COLUMNS)],
                             [[name, r["start"], r["seed"], *(f"{r[k]:.3g}" for k, _ in COLUMNS)]
                              for name, runs in sets.items()
                              for r in sorted(runs, key=lambda r: (r["start"], r["seed"]))])]
    lines += ["", f"{sum(n.values())} runs, wall {time.perf_counter() - t0:.0f} s."]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tails.md").write_text("\n".join(lines) + "\n")
    (args.out / "tails.json").write_text(json.dumps(sets, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
