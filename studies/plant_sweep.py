"""Which part of the training plant family costs a controller its tilt: classical vs another
policy (default ``classical_tuned``) on validation fields, one domain-randomisation factor at a
time, paired by field and plant draw (the plant of field s is drawn from reset seed s).

    python studies/plant_sweep.py [--policy classical_tuned] [--fields 10000-10005] [--out F]

Factors: the nominal plant; the command-to-motion latency alone over 2-5 servo periods (20-50 ms,
the 17-50 ms reported for the AX-12A in P. Corke's AX-12A notes); the compliance slope
alone over 32-128 ticks; the DomainRandomization defaults (masses, payload, friction, torque
limit, supply voltage, sensor noise, compliance 24-40, latency 0-2). Validation pool only: no
choice is made on the test pool. Prints the mean RMS roll / pitch of both and the mean paired
relative change; ``--out`` (default results/plant_sweep/plant_sweep.json) writes them as JSON.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from _report import RESULTS, tee

from hexapod_gym.benchmark.runner import Job, run_jobs
from hexapod_gym.benchmark.suites import Variant
from hexapod_gym.policies import resolve
from hexapod_gym.terrain.seeds import parse_seeds, pool_of

FACTORS: dict[str, dict | None] = {
    "nominal": None,
    "latency_2_5": {"command_latency_steps": [2, 5], "terrain_seed": False},
    "compliance_32_128": {"compliance_slope_ticks": [32, 128], "terrain_seed": False},
    "dr_defaults": {"terrain_seed": False},
}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="classical_tuned")
    ap.add_argument("--fields", default="10000-10005")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=RESULTS / "plant_sweep" / "plant_sweep.json",
                    help="the JSON; what the study prints goes beside it (.txt) "
                         "(default: results/plant_sweep/plant_sweep.json)")
    args = ap.parse_args(argv)
    fields = parse_seeds(args.fields)
    if any(pool_of(s) == "test" for s in fields):
        ap.error("--fields: test-pool fields choose nothing; use the validation pool")
    with tee(args.out.parent, args.out.with_suffix(".txt").name):
        return _study(args, fields)


def _study(args, fields: list[int]) -> int:
    specs = [resolve("classical"), resolve(args.policy)]
    out: dict[str, dict[str, list[float]]] = {}
    for name, dr in FACTORS.items():
        variants = []
        for s in fields:
            kw = {"task": "walk_random_blocks", "terrain_seed": s, "episode_seconds": args.seconds}
            if dr is not None:
                kw["domain_randomization"] = dr
            variants.append(Variant(name, f"field{s}", kw, s))
        res = run_jobs([Job(p, v) for v in variants for p in specs], workers=args.workers,
                       progress=False)
        rows = {(r["row"]["policy"], r["row"]["variant"]): r["row"] for r in res}
        out[name] = {}
        for m in ("rms_roll_deg", "rms_pitch_deg"):
            base = np.array([rows[specs[0].label, v.label][m] for v in variants])
            other = np.array([rows[specs[1].label, v.label][m] for v in variants])
            out[name][m] = [float(base.mean()), float(other.mean()),
                            float(np.mean(other / base - 1.0))]
        print(f"{name:18s} " + "  ".join(
            f"{m}: classical {a:.3f} {specs[1].label} {b:.3f} ({100 * x:+.1f} %)"
            for m, (a, b, x) in out[name].items()), flush=True)
    args.out.write_text(json.dumps({"policy": specs[1].label, "fields": fields,
                                    "factors": out}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
