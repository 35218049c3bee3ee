"""What SPX 45 foam blocks (compliant contact) change on the classical controller's Table E.1
walks, against rigid blocks (the default before issue 29).

Runs the benchmark's Table E.1 walks (forward and back from three starts,
``expand("full", ["walk_table_e1"])``) with the classical controller on terrain
``table_e1_rigid`` and ``table_e1`` (foam: contact stiffness 16.2 kN/m, damping 21 N s/m: the reasoning is
in :mod:`hexapod_gym.terrain.compliance`), and prints the max and RMS roll/pitch of each walk,
their means, and the paired change foam - rigid with its 95 % bootstrap interval.

    PYTHONPATH=. python studies/compliant_blocks.py [--policy classical] [--backend mujoco]

``--backend mujoco`` runs the same walks in MuJoCo, whose foam is PyBullet's spring mapped onto
its mass-normalised contact (:func:`hexapod_gym.backends.mujoco_terrain.compliant_solref`):
the sim-to-sim check of the foam model is that both engines see the same change.

Result (this commit, on main with the URDF joint limits; classical, 6 walks): rigid mean max
roll / pitch 4.92 / 5.13 deg, RMS 0.99 / 1.08 deg; foam 4.51 / 4.76 deg, RMS 0.90 / 1.06 deg.
Paired change foam - rigid: max roll -0.41 deg [-0.79, -0.06] (-8 %), max pitch -0.38
[-0.83, +0.07], RMS roll -0.09 [-0.21, +0.01], RMS pitch -0.03 [-0.10, +0.06]; no falls
either way. The foam's ~0.4 mm indentation softens the foot impacts a little; only the max
roll change is outside its interval over these 6 walks, and single walks move both ways (a
perturbation this small already changes where the feet land), so the rigid default is a fair
stand-in for the foam.

MuJoCo (``--backend mujoco``, 2026-12-22, mujoco 4.2.0; PyBullet rerun the same day gives the
figures above): rigid mean max roll / pitch 4.50 / 4.70 deg, RMS 0.86 / 1.04 deg; paired change
foam - rigid: max roll -0.33 [-1.08, +0.16], max pitch +0.35 [-0.11, +0.88], RMS roll -0.090
[-0.184, -0.022] (PyBullet -0.088), RMS pitch -0.026 [-0.068, +0.010]. The foam's effect is as
small in both engines; the only intervals that exclude zero (max roll in PyBullet, RMS roll in
MuJoCo) belong to changes of the same sign and similar size in the other engine.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
from _report import add_out, tee

from hexapod_gym.benchmark.runner import Job, run_job
from hexapod_gym.benchmark.stats import bootstrap_mean
from hexapod_gym.benchmark.suites import expand
from hexapod_gym.policies import resolve
from hexapod_gym.terrain.compliance import (
    SPX45_CONTACT_DAMPING_N_S_M,
    SPX45_CONTACT_STIFFNESS_N_M,
)

KEYS = ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg", "fell")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", default="classical")
    ap.add_argument("--backend", default="sim", choices=("sim", "mujoco"),
                    help="physics engine: sim (PyBullet, the reference) or mujoco")
    add_out(ap, "compliant_blocks")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    spec = resolve(args.policy)
    variants = expand("full", ["walk_table_e1"])
    rows: dict[str, list[list[float]]] = {"table_e1_rigid": [], "table_e1": []}
    print(f"{args.policy} on Table E.1 ({args.backend}), rigid vs SPX 45 foam "
          f"(k = {SPX45_CONTACT_STIFFNESS_N_M:.0f} N/m, c = {SPX45_CONTACT_DAMPING_N_S_M:.1f} "
          "N s/m)")
    print(f"{'walk':18s} {'terrain':14s} " + " ".join(f"{k:>18s}" for k in KEYS))
    for v in variants:
        for terrain, walks in rows.items():
            var = dataclasses.replace(v, env_kwargs={**v.env_kwargs, "terrain": terrain,
                                                     "backend": args.backend})
            row = run_job(Job(spec, var))["row"]
            walks.append([float(row[k]) for k in KEYS])
            print(f"{v.label:18s} {terrain:14s} "
                  + " ".join(f"{row[k]:18.3f}" for k in KEYS), flush=True)
    rigid, foam = (np.array(rows[t]) for t in ("table_e1_rigid", "table_e1"))
    print("\nmean over the walks:")
    for name, a in (("rigid", rigid), ("foam", foam)):
        print(f"  {name:6s} " + " ".join(f"{k}={m:.3f}" for k, m in zip(KEYS, a.mean(axis=0))))
    print("\npaired change foam - rigid [deg], mean [95 % bootstrap interval]:")
    for i, k in enumerate(KEYS[:4]):
        e = bootstrap_mean(foam[:, i] - rigid[:, i])
        print(f"  {k:18s} {e.mean:+.3f} [{e.low:+.3f}, {e.high:+.3f}]  "
              f"({100 * e.mean / rigid[:, i].mean():+.1f} % of rigid)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
