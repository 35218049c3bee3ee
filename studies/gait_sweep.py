"""Gait sweep (issue 18 item 3): every gait across Table E.1 and seeded random block fields,
forward and back, uncompensated against the classical posture controller.

    PYTHONPATH=. python studies/gait_sweep.py [--gaits tripod ripple wave tetrapod]
        [--fields 20000-20009] [--distribution auto|dissertation|general] [--jobs 1]
        [--out results/gait_sweep]

Per gait and terrain (walk_table_e1 at its default start, walk_random_blocks on each field
seed - TEST pool seeds by default, never TRAIN seeds) it runs the scenario in both modes and
records crossed (forward and back), fell, max |roll|, max |pitch| (ground truth, degrees) and
the distance walked. The classical controller uses the general foot force distribution for the
phase gaits (their 4-5 stance legs; ``--distribution auto``) and the dissertation's for the
tripod. It prints a table and writes ``<out>.csv`` (one row per run) and ``<out>.md`` (per gait:
runs without a fall, crossings, mean/worst max roll and pitch per mode, the reduction by
posture control). Takes ~1 min wall per gait and field on one free core; ``--max-duration-s``
cuts every run (then "crossed" may be false: use it only for smoke runs).
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.control.params import GAITS
from hexapod_gym.episode.experiments import plan
from hexapod_gym.episode.walking_operator import Walk
from hexapod_gym.scenarios.runner import run_scenario
from hexapod_gym.terrain.seeds import parse_seeds

FIELDS = ("table_e1",)
METRICS = ("fell", "crossed", "max_abs_roll_deg", "max_abs_pitch_deg", "distance_x_m")


def _one(job: tuple) -> dict:
    gait, terrain, seed, mode, dist, extra = job
    opts = dict(gait=gait, distribution=dist, **extra)
    t0 = time.perf_counter()
    if terrain == "flat":  # speed check: 6 s forward on flat ground
        r = run_scenario("walk_flat", mode, 0, directions="forward", walk_s=6.0, lead_s=1.0,
                         tail_s=1.0, **opts)
        row = {"gait": gait, "terrain": terrain, "seed": seed, "mode": mode,
               "distribution": dist, "wall_s": round(time.perf_counter() - t0, 1)}
        for k in METRICS:
            row[k] = float(r.metrics.get(k, np.nan))
        row["crossed"] = np.nan
        return row
    if terrain == "table_e1":
        name, kw = "walk_table_e1", {}
    else:
        name, kw = "walk_random_blocks", {"field_seed": seed}
    rp = plan(name, seed, **kw, **opts)[2]
    targets = [(s.direction, s.until_x_m) for s in rp.driver.segments
               if isinstance(s, Walk) and s.until_x_m is not None]
    r = run_scenario(name, mode, seed, **kw, **opts)
    m = dict(r.metrics)
    x = np.asarray(r.signals["x_m"])
    # crossed: every walk reached its target x (forward: beyond the far edge + approach;
    # back: the start again), 1 cm tolerance, and the robot did not fall
    reached = []
    for direction, x_t in targets:
        reached.append(bool(x.max() >= x_t - 0.01) if direction > 0
                       else bool(x[-1] <= x_t + 0.01))
    m["crossed_forward"] = float(reached[0]) if reached else np.nan
    m["crossed_back"] = float(reached[-1]) if len(reached) > 1 else np.nan
    m["crossed"] = float(all(reached) and m.get("fell", 1.0) == 0.0)
    row = {"gait": gait, "terrain": terrain, "seed": seed, "mode": mode, "distribution": dist,
           "wall_s": round(time.perf_counter() - t0, 1)}
    for k in METRICS:
        row[k] = float(m.get(k, np.nan))
    for k, v in m.items():
        if k.startswith(("crossed_", "reached_")):
            row[k] = float(v)
    return row


def _summary(rows: list[dict], gaits: list[str]) -> list[str]:
    table = []
    dist_tripod = None
    for g in gaits:
        gr = [r for r in rows if r["gait"] == g]
        if not gr:
            continue
        flat = [r for r in gr if r["mode"] == "compensated" and r["terrain"] == "flat"]
        u = [r for r in gr if r["mode"] == "uncompensated" and r["terrain"] != "flat"]
        c = [r for r in gr if r["mode"] == "compensated" and r["terrain"] != "flat"]

        def stat(rs: list[dict], k: str) -> tuple[float, float]:
            v = np.array([r[k] for r in rs], dtype=float)
            return (float(np.nanmean(v)), float(np.nanmax(v))) if len(v) else (np.nan, np.nan)

        ru, rc = stat(u, "max_abs_roll_deg"), stat(c, "max_abs_roll_deg")
        pu, pc = stat(u, "max_abs_pitch_deg"), stat(c, "max_abs_pitch_deg")
        d = float(flat[0]["distance_x_m"]) if flat else np.nan
        pairs = {(r["terrain"], str(r["seed"])): r for r in u}
        both = [r for r in c if (r["terrain"], str(r["seed"])) in pairs]
        n20 = sum(r["max_abs_roll_deg"] <= 0.8 * pairs[(r["terrain"], str(r["seed"]))][
            "max_abs_roll_deg"] and r["max_abs_pitch_deg"] <= 0.8 * pairs[
            (r["terrain"], str(r["seed"]))]["max_abs_pitch_deg"] for r in both)
        if g == "tripod":
            dist_tripod = d
        ratio = d / dist_tripod if dist_tripod else np.nan

        def ok(rs: list[dict], k: str, want: float) -> str:
            return f"{sum(r[k] == want for r in rs)}/{len(rs)}"

        table.append([
            g, c[0]["distribution"] if c else "-", len(c),
            f"{ok(u, 'fell', 0.0)} / {ok(c, 'fell', 0.0)}",
            f"{ok(u, 'crossed', 1.0)} / {ok(c, 'crossed', 1.0)}",
            f"{ru[0]:.2f}, {ru[1]:.2f} / {rc[0]:.2f}, {rc[1]:.2f}",
            f"{pu[0]:.2f}, {pu[1]:.2f} / {pc[0]:.2f}, {pc[1]:.2f}",
            f"{100 * (1 - rc[0] / ru[0]):.0f} %", f"{100 * (1 - pc[0] / pu[0]):.0f} %",
            f"{n20}/{len(both)}", f"{d:.3f} m, {ratio:.3f}"])
    return markdown_table(
        ["gait", "distribution", "runs", "no fall (unc / cls)", "crossed (unc / cls)",
         "max roll deg mean, worst (unc / cls)", "max pitch deg mean, worst (unc / cls)",
         "roll reduction", "pitch reduction", "runs with both >= 20 % lower",
         "flat 6 s distance, vs tripod"], table).splitlines()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--gaits", nargs="+", default=list(GAITS), choices=GAITS)
    ap.add_argument("--fields", default="20000-20009",
                    help="random field seeds (default the TEST pool's first ten); '' = none")
    ap.add_argument("--no-table-e1", action="store_true", help="skip Table E.1")
    ap.add_argument("--distribution", default="auto",
                    choices=("auto", "dissertation", "general"),
                    help="classical controller's distribution (auto: general for the phase "
                         "gaits, dissertation for the tripod)")
    ap.add_argument("--max-duration-s", type=float, default=None,
                    help="cut every run after this many simulated seconds (smoke runs)")
    ap.add_argument("--noiseless", action="store_true")
    ap.add_argument("--jobs", type=int, default=1, help="parallel processes")
    ap.add_argument("--out", default="results/gait_sweep", help="output path without suffix")
    ap.add_argument("--summarize", nargs="+", metavar="CSV",
                    help="only print the table of earlier sweeps' CSV files (merged)")
    args = ap.parse_args(argv)
    if args.summarize:
        rows = []
        for path in args.summarize:
            with open(path, newline="") as fh:
                for r in csv.DictReader(fh):
                    for k, v in r.items():
                        if k in METRICS or k.startswith("crossed") or k == "wall_s":
                            r[k] = float(v) if v not in ("", None) else np.nan
                    rows.append(r)
        print("\n".join(_summary(rows, args.gaits)))
        return 0
    seeds = list(parse_seeds(args.fields)) if args.fields else []
    terrains = [("flat", 0)] + ([] if args.no_table_e1 else [("table_e1", 0)]) + \
        [("random_blocks", s) for s in seeds]
    extra: dict = {}
    if args.max_duration_s is not None:
        extra["max_duration_s"] = args.max_duration_s
    if args.noiseless:
        extra["noiseless"] = True
    jobs = []
    for terrain, seed in terrains:  # terrain-major: a partial sweep covers every gait
        for g in args.gaits:
            dist = args.distribution
            if dist == "auto":
                dist = "dissertation" if g == "tripod" else "general"
            for mode in ("uncompensated", "compensated"):
                jobs.append((g, terrain, seed, mode, dist, extra))
    rows: list[dict] = []
    keys = ["gait", "terrain", "seed", "mode", "distribution", *METRICS, "wall_s"]
    print(" ".join(f"{k:>14s}" for k in keys), flush=True)

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = "python studies/gait_sweep.py " + " ".join(argv if argv is not None else sys.argv[1:])

    def write() -> list[str]:
        fields = sorted({k for r in rows for k in r}, key=lambda k: (k not in keys, k))
        with out.with_suffix(".csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=fields)
            w.writeheader()
            w.writerows(rows)
        summary = _summary(rows, args.gaits)
        done = f"{len(rows)}/{len(jobs)} runs"
        out.with_suffix(".md").write_text(
            "# Gait sweep\n\n`" + cmd.strip() + f"` ({done})\n\n" + "\n".join(summary) + "\n")
        return summary

    def show(row: dict) -> None:
        rows.append(row)
        print(" ".join(f"{row[k]:>14.3f}" if isinstance(row[k], float) else f"{row[k]!s:>14s}"
                       for k in keys), flush=True)
        write()  # after every run: an interrupted sweep keeps what it measured

    if args.jobs > 1:
        with ProcessPoolExecutor(args.jobs) as ex:
            for row in ex.map(_one, jobs):
                show(row)
    else:
        for job in jobs:
            show(_one(job))
    print("\n".join(write()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
