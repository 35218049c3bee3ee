"""Posture control without foot force sensors (issue 18 item 3, §8.3.2/§8.3.3): each force source
against the sensor-based controller and the uncompensated one, on the step tests and walks.

    PYTHONPATH=. python studies/force_source_sweep.py [--scenarios ...] [--sources ...]
        [--seeds 20000 20001 20002] [--filter-hz 15] [--jobs 2] [--seconds S]

A source ``NAME@HZ`` (e.g. ``estimated_load@15``) is that estimated source with a HZ low-pass
(``force_source_options={"filter_hz": HZ}``). Runs ``PhantomXPostureEnv(task, force_source=..., controller_mode=...)`` with zero residual
(the classical controller) and records the ground truth every period: roll and pitch (the
simulator's), and the body height from the present ticks over all six feet (independent of the
force source; the step tests stand on flat ground). Per source and scenario it prints max and
RMS of the roll, pitch and height errors from the setpoints, and the fraction of the
sensor-based controller's improvement over the uncompensated one that the source keeps,

    kept = (uncompensated - source) / (uncompensated - sensor)

on the scenario's primary metric: RMS height error (height_step), RMS roll error (roll_step),
RMS pitch error (pitch_step), RMS tilt sqrt(mean(roll^2 + pitch^2)) (walks; walk_random_blocks
averaged over the TEST seeds). Writes results/force_source_sweep.{json,md}. Takes minutes.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from hexapod_gym._tables import markdown_table

STEP_TESTS = ("height_step", "roll_step", "pitch_step")
WALKS = ("walk_table_e1", "walk_random_blocks")
SOURCES = ("uncompensated", "sensor", "sensor_z", "estimated_load", "estimated_position")
PRIMARY = {"height_step": "rms_height_err_mm", "roll_step": "rms_roll_err_deg",
           "pitch_step": "rms_pitch_err_deg", "walk_table_e1": "rms_tilt_deg",
           "walk_random_blocks": "rms_tilt_deg"}
#: The same on the largest error: max height error, max roll / pitch error, and for the walks
#: the mean of max |roll| and max |pitch|.
PRIMARY_MAX = {"height_step": "max_height_err_mm", "roll_step": "max_roll_err_deg",
               "pitch_step": "max_pitch_err_deg", "walk_table_e1": "max_tilt_mean_deg",
               "walk_random_blocks": "max_tilt_mean_deg"}
GOAL = {"height_step": 0.5, "roll_step": 0.5, "pitch_step": 0.5, "walk_table_e1": 0.7,
        "walk_random_blocks": 0.7}


def run_one(job: tuple) -> dict:
    """One episode: (scenario, source, terrain seed or None, filter_hz, weight_cal, seconds)."""
    from hexapod_gym.control.posture import body_height
    from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
    from hexapod_gym.robot.kinematics import forward_kinematics
    from hexapod_gym.robot.servo_map import ticks_to_radians

    scenario, label, seed, filter_hz, weight_cal, seconds = job
    source, _, hz = label.partition("@")  # "estimated_load@15": that source, 15 Hz low-pass
    filter_hz = float(hz) if hz else filter_hz
    kw: dict = {"controller_mode": "uncompensated" if source == "uncompensated" else "compensated",
                "force_source": "sensor" if source == "uncompensated" else source}
    if kw["force_source"].startswith("estimated") and (filter_hz or weight_cal):
        kw["force_source_options"] = {"filter_hz": filter_hz, "weight_calibration": weight_cal}
    if seed is not None:
        kw["terrain_seed"] = seed
    if seconds is not None:
        kw["episode_seconds"] = seconds
    t0 = time.perf_counter()
    env = PhantomXPostureEnv(scenario, **kw)
    try:
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape)
        rows = []
        done = False
        info: dict = {}
        while not done:
            _, _, term, trunc, info = env.step(zero)
            done = term or trunc
            q = ticks_to_radians(env.backend.read_present_ticks()).reshape(6, 3)
            h = body_height(forward_kinematics(q))
            sp = info["setpoints"]
            rows.append((info["roll_rad"] - sp[1], info["pitch_rad"] - sp[2], h - sp[0]))
        fell = bool(info.get("fell", False))
    finally:
        env.close()
    e = np.asarray(rows)
    roll, pitch, dh = np.degrees(e[:, 0]), np.degrees(e[:, 1]), 1e3 * e[:, 2]
    return {
        "scenario": scenario, "source": label, "seed": seed, "fell": fell, "steps": len(e),
        "max_roll_err_deg": float(np.abs(roll).max()), "rms_roll_err_deg": float(np.sqrt(np.mean(roll**2))),
        "max_pitch_err_deg": float(np.abs(pitch).max()),
        "rms_pitch_err_deg": float(np.sqrt(np.mean(pitch**2))),
        "max_height_err_mm": float(np.abs(dh).max()), "rms_height_err_mm": float(np.sqrt(np.mean(dh**2))),
        "rms_tilt_deg": float(np.sqrt(np.mean(roll**2 + pitch**2))),
        "max_tilt_mean_deg": float(0.5 * (np.abs(roll).max() + np.abs(pitch).max())),
        "wall_s": time.perf_counter() - t0,
    }


def aggregate(runs: list[dict]) -> dict:
    """(scenario, source) -> mean of each metric over seeds."""
    out: dict = {}
    for r in runs:
        out.setdefault((r["scenario"], r["source"]), []).append(r)
    agg = {}
    for key, rs in out.items():
        agg[key] = {k: float(np.mean([r[k] for r in rs])) for k in rs[0]
                    if isinstance(rs[0][k], float)}
        agg[key]["fell"] = sum(r["fell"] for r in rs)
        agg[key]["n"] = len(rs)
    return agg


def kept(agg: dict, scenario: str, source: str, metric: dict = PRIMARY) -> float:
    m = metric[scenario]
    u = agg[(scenario, "uncompensated")][m]
    s = agg[(scenario, "sensor")][m]
    return float((u - agg[(scenario, source)][m]) / (u - s)) if u != s else float("nan")


def table(agg: dict, scenarios, sources) -> str:
    lines = []
    for sc in scenarios:
        for so in sources:
            a = agg.get((sc, so))
            if a is None:
                continue
            k = kept(agg, sc, so) if so not in ("uncompensated",) and (sc, "sensor") in agg \
                and (sc, "uncompensated") in agg else float("nan")
            km = kept(agg, sc, so, PRIMARY_MAX) if np.isfinite(k) else float("nan")
            ok = "" if so in ("uncompensated", "sensor") or not np.isfinite(k) else (
                "met" if k >= GOAL[sc] else "NOT met")
            lines.append([sc, so, f"{a['max_roll_err_deg']:.2f}", f"{a['rms_roll_err_deg']:.3f}",
                          f"{a['max_pitch_err_deg']:.2f}", f"{a['rms_pitch_err_deg']:.3f}",
                          f"{a['rms_height_err_mm']:.2f}", f"{a[PRIMARY[sc]]:.3f}", f"{k:.2f}",
                          f"{GOAL[sc]:.0%} {ok}", f"{km:.2f}", f"{a['fell']}/{a['n']}"])
    return markdown_table(["scenario", "source", "max roll [deg]", "RMS roll [deg]",
                           "max pitch [deg]", "RMS pitch [deg]", "RMS height [mm]", "primary",
                           "kept", "goal", "kept (max)", "falls"], lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", nargs="+", default=list(STEP_TESTS + WALKS))
    ap.add_argument("--sources", nargs="+", default=list(SOURCES),
                    help="force sources; NAME@HZ gives an estimated source a HZ low-pass")
    ap.add_argument("--seeds", nargs="+", type=int, default=[20000, 20001, 20002],
                    help="TEST terrain seeds of walk_random_blocks")
    ap.add_argument("--filter-hz", type=float, default=None,
                    help="low-pass of the estimated sources [Hz] (default none)")
    ap.add_argument("--weight-calibration", action="store_true",
                    help="scale the estimates to the robot's weight at the first reading")
    ap.add_argument("--seconds", type=float, default=None, help="cut every episode [s]")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="results/force_source_sweep")
    ap.add_argument("--from-json", default=None, metavar="JSON",
                    help="tabulate the runs of an earlier sweep's JSON instead of simulating")
    ap.add_argument("--baseline", default=None, metavar="JSON",
                    help="take the runs of sources not in --sources (e.g. uncompensated, "
                         "sensor) from an earlier sweep's JSON with the same scenarios/seeds")
    args = ap.parse_args(argv)
    jobs = []
    for sc in args.scenarios:
        seeds = args.seeds if sc == "walk_random_blocks" else [None]
        for so in args.sources:
            for sd in seeds:
                jobs.append((sc, so, sd, args.filter_hz, args.weight_calibration, args.seconds))
    runs = []
    if args.from_json:  # re-tabulate earlier runs, no simulation
        runs = json.loads(Path(args.from_json).read_text())["runs"]
        for r in runs:
            r.setdefault("max_tilt_mean_deg", 0.5 * (r["max_roll_err_deg"] + r["max_pitch_err_deg"]))
        jobs = []
    with ProcessPoolExecutor(max_workers=args.jobs) as ex:
        for r in ex.map(run_one, jobs):
            runs.append(r)
            print(f"  {r['scenario']} {r['source']} seed={r['seed']}: {PRIMARY[r['scenario']]} "
                  f"{r[PRIMARY[r['scenario']]]:.3f}, fell {r['fell']} ({r['wall_s']:.0f} s)",
                  flush=True)
    if args.baseline:
        # only the sources whose code this sweep cannot have changed
        old = json.loads(Path(args.baseline).read_text())["runs"]
        runs += [r for r in old if r["source"] in ("uncompensated", "sensor", "sensor_z")
                 and r["source"] not in args.sources and r["scenario"] in args.scenarios]
    agg = aggregate(runs)
    sources = list(dict.fromkeys([r["source"] for r in runs if r["source"] == "uncompensated"]
                                 + [r["source"] for r in runs if r["source"] == "sensor"]
                                 + [r["source"] for r in runs]))
    text = table(agg, args.scenarios, sources)
    note = (f"filter_hz={args.filter_hz}, weight_calibration={args.weight_calibration}, "
            f"seeds={args.seeds}, seconds={args.seconds}")
    if args.from_json:
        o = json.loads(Path(args.from_json).read_text())["options"]
        note = (f"runs of {args.from_json}: seeds={o.get('seeds')}, seconds={o.get('seconds')}; "
                f"NAME@HZ = that source with a HZ low-pass")
    print(note)
    print(text)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".json").write_text(json.dumps({"options": vars(args), "runs": runs}, indent=1))
    out.with_suffix(".md").write_text(note + "\n\n" + text + "\n")
    print(f"wrote {out}.json and {out}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
