"""What a robot's walking log identifies: sensitivity and recovery (issue 29, deliverable 4).

``hexapod-gym identify-plant --log`` fits the features of a rollout log
(:mod:`hexapod_gym.identification.log_objective`). This study asks the two questions the issue
asks of it, on the emulated robot (the real robot's stack over the pty emulators, lockstep):

1. **Sensitivity**: each plant knob of the search alone at its range's two edges (the rest
   nominal), replaying the walking run; each feature's term against the nominal plant's
   replica (in its tolerances). A knob whose largest term stays <= 1 at both edges is one the
   log cannot identify.
2. **Recovery**: plants drawn from the default domain-randomisation family's actuator ranges
   (command latency 0-5 periods, compliance slope 32-128; ``envs.randomization``), each run on
   the emulated robot as the walking rollout; the search over those two knobs on its log
   (``--trials`` each); the best plant and the spread of the consistent set (every term <= 1)
   against the truth.
3. **Joint recovery** (``--joint``): one truth with five knobs (latency, slope, setpoint lag,
   torque limit, backlash), searched together: which the log pins down beside the others -
   from the walking log alone, and from the log with the emulated robot's see-saw record
   (``identify-plant --log ... --record ...``).

    PYTHONPATH=. python studies/log_identification.py --draws 5 --trials 40 --joint 200
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from _report import add_out, tee

#: The walking run every log is of (the recovery test's, 4 s: 1 s to settle, 3 s read).
RUN = ["--policy", "classical", "--command", "0.05", "--seconds", "4"]
#: The family's actuator ranges (hexapod_gym.envs.randomization's default family).
FAMILY = {"command_latency_steps": (0, 5), "actuator__compliance_slope_ticks": (32.0, 128.0)}
#: The joint recovery's see-saw: the record recovery test's, 0.5 s holds [s].
SEESAW_HOLD_S = 0.5
#: The joint recovery's truth: a slow, worn servo inside every knob's range.
JOINT_TRUTH = {"command_latency_steps": 3, "actuator__compliance_slope_ticks": 48.0,
               "actuator__setpoint_time_constant_s": 0.03, "actuator__torque_limit": 700.0,
               "actuator__backlash_ticks": 8.0}


def emulated_log(path: Path, plant: dict) -> Path:
    from hexapod_gym import cli

    code = cli.main(["rollout", "--backend", "emulated", "--lockstep", *RUN, "--plant",
                     json.dumps(plant), "--log", str(path)])
    if code != 0:
        raise RuntimeError(f"the emulated rollout of {plant} exited {code}")
    return path


def sensitivity(out: Path) -> list[dict]:
    from hexapod_gym.identification import figures as fig
    from hexapod_gym.identification import log_objective as L
    from hexapod_gym.identification import plant_search as ps

    targets = L.log_targets([emulated_log(out / "nominal.mcap", {})])
    rows = []
    for k in ps.KNOBS:
        if k.name.startswith(ps.FORCE_LOOP_PREFIX):
            continue  # a robot's log ran the tables' gains: no calibration knob moves it
        row = {"knob": k.name, "range": [k.low, k.high], "nominal": k.nominal}
        for edge, v in (("low", k.low), ("high", k.high)):
            if v == k.nominal:
                row[edge] = None
                continue
            plant = {k.name: int(v) if k.integer else v}
            sim = targets.simulate(plant, "pybullet")
            terms = fig.terms(sim, None, targets.figures)
            worst = max(terms, key=lambda n: terms[n] if math.isfinite(terms[n]) else 1e9)
            row[edge] = {"max_term": terms[worst], "feature": worst}
        rows.append(row)
        print(f"  {k.name}: " + ", ".join(
            f"{e} {row[e]['max_term']:.2f} ({row[e]['feature']})" if row[e] else f"{e} nominal"
            for e in ("low", "high")), flush=True)
    return rows


def recover(out: Path, name: str, truth: dict, trials: int, seed: int,
            seesaw: bool = False) -> dict:
    """The search over ``truth``'s knobs on the emulated robot's walking log (and, with
    ``seesaw``, its see-saw record, :data:`SEESAW`, fitted together)."""
    from hexapod_gym.identification import log_objective as L
    from hexapod_gym.identification import plant_search as ps
    from hexapod_gym.identification.targets import joint

    t0 = time.time()
    parts = [L.log_targets([emulated_log(out / f"{name}.mcap", truth)])]
    if seesaw:
        from hexapod_gym.identification.__main__ import on_hardware
        from hexapod_gym.identification.protocol import IdentificationProtocol
        from hexapod_gym.identification.record_objective import record_targets

        protocol = IdentificationProtocol(hold_s=SEESAW_HOLD_S)
        parts.insert(0, record_targets([on_hardware("emulated", None, protocol, plant=truth)]))
    targets = joint(parts)
    from hexapod_gym.identification import figures as fig

    truth_distance = fig.distance(targets.simulate(truth, "pybullet"), None,
                                  figures=targets.figures)
    db = out / f"{name}.db"
    db.unlink(missing_ok=True)
    study = ps.run_search(f"sqlite:///{db}", name, trials, "pybullet", None, (),
                          progress=False, targets=targets, knobs=list(truth), seed=seed)
    best = study.best_trial
    consistent = ps.consistent_plants(study)
    sp = ps.spread(consistent) if consistent else {}
    knob = {k.name: k for k in ps.KNOBS}
    per = {}
    for n, v in truth.items():
        k = knob[n]
        lo, med, hi = sp.get(n, (math.nan,) * 3)
        per[n] = {"truth": v, "best": best.params[n], "range": [k.low, k.high],
                  "error_of_range": abs(best.params[n] - v) / (k.high - k.low),
                  "consistent": [lo, med, hi],
                  "truth_in_consistent": bool(consistent) and lo <= v <= hi}
    return {"name": name, "truth": truth, "trials": trials, "seesaw": seesaw,
            "best_distance": best.value, "truth_distance": truth_distance,
            "consistent": len(consistent), "knobs": per, "wall_s": time.time() - t0}


def _fmt(v: float) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


def write_markdown(result: dict, out: Path) -> Path:
    """``out/log_identification.md`` from the study's JSON."""
    lines = ["# What a robot's walking log identifies (issue 29)", "",
             ("The emulated robot (the real robot's stack over the pty emulators, lockstep) "
             f"walks `hexapod-gym rollout {' '.join(result['run'])}` with the plant below; "
             "`identify-plant --log` replays the run on each candidate plant in PyBullet. "
             "Made by `PYTHONPATH=. python studies/log_identification.py` "
             f"({result['wall_s']:.0f} s)."), ""]
    if "sensitivity" in result:
        lines += ["## Sensitivity", "",
                  ("Each knob alone at its range's edges, the largest feature term (in "
                  "tolerances) against the nominal plant's replica; <= 1 at an edge: the log "
                  "does not see that edge."), "",
                  "| knob | range | nominal | low edge: largest term (feature) | high edge |",
                  "|---|---|---|---|---|"]
        for r in result["sensitivity"]:
            cells = [f"{r[e]['max_term']:.2f} ({r[e]['feature']})" if r[e] else "nominal"
                     for e in ("low", "high")]
            lines.append(f"| {r['knob']} | {r['range'][0]:g}-{r['range'][1]:g} | "
                         f"{r['nominal']:g} | {cells[0]} | {cells[1]} |")
        lines.append("")
    rec = result.get("recovery", [])
    if rec:
        lines += ["## Recovery of plants drawn from the family", "",
                  ("Latency and compliance slope drawn from the family's ranges ("
                   + ", ".join(f"{k} {v[0]:g}-{v[1]:g}" for k, v in result["family"].items())
                   + "); "
                  f"the search over both, {rec[0]['trials']} trials each."), "",
                  ("| draw | truth latency / slope | best latency / slope | best distance | "
                  "consistent trials | consistent latency | consistent slope | slope error "
                  "(of its range) | truth in the consistent set |"), "|---|---|---|---|---|---|---|---|---|"]
        for r in rec:
            lat, slo = (r["knobs"][n] for n in ("command_latency_steps",
                                                 "actuator__compliance_slope_ticks"))
            lines.append(
                f"| {r['name']} | {lat['truth']} / {slo['truth']:.1f} | {lat['best']} / "
                f"{slo['best']:.1f} | {r['best_distance']:.3f} ({r['truth_distance']:.3f}) | "
                f"{r['consistent']} | "
                f"{lat['consistent'][0]:g}-{lat['consistent'][2]:g} | "
                f"{slo['consistent'][0]:.1f}-{slo['consistent'][2]:.1f} | "
                f"{100 * slo['error_of_range']:.1f} % | "
                f"{'yes' if lat['truth_in_consistent'] and slo['truth_in_consistent'] else 'no'} |")
        lines.append("")
    for r in result.get("joint", []):
        what = "the walking log and the see-saw record" if r["seesaw"] else "the walking log"
        lines += [f"## Joint recovery of five knobs from {what}", "",
                  (f"One truth, the five knobs searched together ({r['trials']} trials): best "
                   f"distance {r['best_distance']:.3f} (the truth's replica: "
                   f"{r['truth_distance']:.3f}), {r['consistent']} consistent trials "
                   f"({r['wall_s']:.0f} s)."), "",
                  "| knob | range | truth | best | error (of its range) | consistent min-max |",
                  "|---|---|---|---|---|---|"]
        for n, d in r["knobs"].items():
            spread = (f"{d['consistent'][0]:.3g}-{d['consistent'][2]:.3g}" if r["consistent"]
                      else "none")
            lines.append(f"| {n} | {d['range'][0]:g}-{d['range'][1]:g} | {d['truth']:g} | "
                         f"{d['best']:.3g} | {100 * d['error_of_range']:.1f} % | {spread} |")
        lines.append("")
    path = out / "log_identification.md"
    path.write_text("\n".join(lines))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=5, help="plants drawn from the family")
    ap.add_argument("--trials", type=int, default=40, help="search trials per drawn plant")
    ap.add_argument("--joint", type=int, default=200,
                    help="trials of the five-knob joint recovery (0: skip it)")
    ap.add_argument("--seed", type=int, default=0, help="the draws' and the samplers' seed")
    ap.add_argument("--no-sensitivity", action="store_true")
    ap.add_argument("--report-only", action="store_true",
                    help="no runs: rewrite log_identification.md from the study's JSON")
    add_out(ap, "log_identification")
    args = ap.parse_args(argv)
    if args.draws < 0 or args.trials < 1 or args.joint < 0:
        ap.error("--draws >= 0, --trials >= 1, --joint >= 0")
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    if args.report_only:
        print(write_markdown(json.loads((out / "log_identification.json").read_text()), out))
        return 0
    result: dict = {"run": RUN, "family": FAMILY}
    with tee(out):
        t0 = time.time()
        if not args.no_sensitivity:
            print("## Sensitivity: each knob at its range's edges (largest term, in "
                  "tolerances, against the nominal plant's replica)", flush=True)
            result["sensitivity"] = sensitivity(out)
        rng = np.random.default_rng(args.seed)
        result["recovery"] = []
        for i in range(args.draws):
            truth = {"command_latency_steps": int(rng.integers(0, 6)),
                     "actuator__compliance_slope_ticks": round(float(rng.uniform(32, 128)), 1)}
            r = recover(out, f"draw{i}", truth, args.trials, args.seed + i)
            result["recovery"].append(r)
            print(f"draw {i}: truth {truth} -> best " + ", ".join(
                f"{n} {_fmt(d['best'])} (consistent {_fmt(d['consistent'][0])}-"
                f"{_fmt(d['consistent'][2])})" for n, d in r["knobs"].items())
                + f"; {r['consistent']} consistent, {r['wall_s']:.0f} s", flush=True)
        result["joint"] = []
        for seesaw in (False, True) if args.joint else ():
            name = "joint_log_seesaw" if seesaw else "joint_log"
            r = recover(out, name, JOINT_TRUTH, args.joint, args.seed, seesaw)
            result["joint"].append(r)
            print(f"{name}: {r['consistent']} consistent of {args.joint}, best distance "
                  f"{r['best_distance']:.3f} (truth {r['truth_distance']:.3f}), "
                  f"{r['wall_s']:.0f} s", flush=True)
            for n, d in r["knobs"].items():
                print(f"  {n}: truth {_fmt(d['truth'])}, best {_fmt(d['best'])}, consistent "
                      f"{_fmt(d['consistent'][0])}-{_fmt(d['consistent'][2])} (range "
                      f"{d['range'][0]:g}-{d['range'][1]:g})", flush=True)
        result["wall_s"] = time.time() - t0
        print(f"done in {result['wall_s']:.0f} s", flush=True)
    (out / "log_identification.json").write_text(json.dumps(result, indent=1))
    print(write_markdown(result, out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
