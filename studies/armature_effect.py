"""How much the AX-12A armature folded into the link inertias changes the tilt metrics.

Runs the benchmark's Table E.1 walks (forward and back from three starts), the balance board
and the roll step test for the classical and the uncompensated controller, once on the shipped
URDF and once on the same URDF built with ``ARMATURE_KG_M2 = 0``, and prints the mean max and
RMS roll/pitch of each.

    PYTHONPATH=. python studies/armature_effect.py

Result (this commit): without the armature the walks and the board fall (RMS roll ~23 deg on
Table E.1, the board rolls the robot over at 146 deg), so the armature's share of the tilt
metrics cannot be measured by removing it - it is what keeps the light links stable at the
2 ms physics step with the explicit servo torque law.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from _report import add_out, tee

import hexapod_gym.backends.sim as sim_module
from hexapod_gym.benchmark.runner import Job, run_job
from hexapod_gym.benchmark.suites import expand
from hexapod_gym.policies import resolve
from hexapod_gym.robot import urdf as urdf_module

KEYS = ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg")


def run_all() -> dict[tuple[str, str], np.ndarray]:
    variants = expand("full", ["walk_table_e1", "balance_board", "roll_step"])
    out: dict[tuple[str, str], list] = {}
    for policy in ("uncompensated", "classical"):
        for v in variants:
            row = run_job(Job(resolve(policy), v))["row"]
            out.setdefault((v.scenario, policy), []).append([row[k] for k in KEYS])
    return {k: np.mean(v, axis=0) for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_out(ap, "armature_effect")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    with_armature = run_all()
    saved = urdf_module.ARMATURE_KG_M2
    urdf_module.ARMATURE_KG_M2 = 0.0
    try:
        text = urdf_module.build_urdf()
    finally:
        urdf_module.ARMATURE_KG_M2 = saved
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / urdf_module.URDF_NAME
        path.write_text(text)
        shipped = sim_module.urdf_path
        sim_module.urdf_path = lambda: path
        try:
            without = run_all()
        finally:
            sim_module.urdf_path = shipped
    print("scenario        policy          " + "  ".join(f"{k:>18s}" for k in KEYS))
    for key in with_armature:
        a, b = with_armature[key], without[key]
        cells = "  ".join(f"{x:6.2f} vs {y:6.2f} " for x, y in zip(a, b))
        print(f"{key[0]:15s} {key[1]:14s}  {cells}   (with vs without armature)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
