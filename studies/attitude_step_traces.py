"""Why the roll and pitch steps' rise time is hard to fit (issue 29): the traces behind it.

The plant search's roll / pitch step rise is the median over the escalating steps of each
step's 10-90 % rise (``metrics.steps``). The simulated standing controller answers each
attitude step in two parts: a jump through the force controllers' proportional path (most of
the step within ~0.15 s) and a creep through their integrators (K_I / K_P = 1.4 1/s of Table
6.2, a time constant near a second). Whether one step's 90 % falls in the jump or in the creep
decides whether its rise reads ~0.15 s or ~1 s, so the median moves in jumps with the plant.
This plots the roll and pitch steps (MuJoCo, quick form, true attitude) of the nominal plant
and the foam search's best, with each step's rise, and prints the per-step rises.

    PYTHONPATH=. python studies/attitude_step_traces.py [--out docs/reports/identify_plant/attitude_steps.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from _report import RESULTS, tee

ROOT = Path(__file__).resolve().parents[1]
FOAM_BEST = ROOT / "docs" / "reports" / "identify_plant" / "foam" / "plant_identification.json"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path,
                    default=RESULTS / "attitude_step_traces" / "attitude_steps.png",
                    help="the figure (PNG); what the study prints goes beside it (.txt) "
                         "(default: results/attitude_step_traces/attitude_steps.png)")
    args = ap.parse_args(argv)
    with tee(args.out.parent, args.out.with_suffix(".txt").name):
        return _study(args)


def _study(args) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hexapod_gym.identification import plant_search as ps
    from hexapod_gym.scenarios.runner import _run_request

    best = json.loads(FOAM_BEST.read_text())["best"]
    plants = {"nominal plant": {}, f"foam search's best (trial {best['number']})":
              best["params"]}
    fig, axes = plt.subplots(4, 1, figsize=(11, 11), sharex=True)
    k = 0
    for label, plant in plants.items():
        for axis in ("roll", "pitch"):
            req = ps.plant_requests(plant, [f"{axis}_step_rise_s"])[0]
            res = _run_request(req, False)
            t = np.asarray(res.trace.t_s)
            ax = axes[k]
            ax.plot(t, np.degrees(getattr(res.trace, f"{axis}_rad")), label="body (true)")
            ax.plot(t, np.degrees(getattr(res.trace, f"{axis}_setpoint_rad")), "k--", lw=0.8,
                    label="setpoint")
            rises = [s["rise_time_s"] if isinstance(s, dict) else s.rise_time_s
                     for s in res.steps]
            starts = [s["t_step_s"] if isinstance(s, dict) else s.t_step_s for s in res.steps]
            for t0, rise in zip(starts, rises):
                ax.annotate(f"{rise:.2f} s", (t0 + 0.1, ax.get_ylim()[1] * 0.8), fontsize=8)
            ax.set_ylabel(f"{axis} [deg]")
            ax.set_title(f"{label}: {axis} step (median rise {np.nanmedian(rises):.2f} s; "
                         f"robot ~0.5 s)", fontsize=10)
            ax.legend(loc="lower left", fontsize=8)
            print(f"{label}, {axis} step: rise per step [s] "
                  + ", ".join(f"{r:.2f}" for r in rises))
            k += 1
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=70)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
