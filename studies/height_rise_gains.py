"""What sets the height step's rise time: the force controller's gains, not the plant (issue 29).

The plant sensitivity (docs/reports/identify_plant/plant_sensitivity.md) moves the height step's 10-90 %
rise (1.21 s in the quick form, 0.9 s measured, §6.3.1.1) with no knob but 5 periods of
latency, and that with 85 % overshoot. Quasi-statically the six foot forces always sum to the
weight, so the legs' force errors sum to K_z (h_d - h) whatever the servos do, and the height
follows the force controllers' integrators at a rate K_I K_z / 6 (eq 6.14, 6.37-6.48): the rise
should scale with 1 / K_I. This runs the quick height step with K_I and K_P of Table 6.2 scaled.

    PYTHONPATH=. python studies/height_rise_gains.py [--engine mujoco]
"""

from __future__ import annotations

import argparse
import json

from _report import add_out, tee

from hexapod_gym.control.params import params_for
from hexapod_gym.scenarios.report import QUICK_OPTIONS
from hexapod_gym.scenarios.runner import _run_request, plan_runs

#: (K_I scale, K_P scale) of Table 6.2's standing gains.
SCALES = ((1.0, 1.0), (1.5, 1.0), (2.0, 1.0), (1.0, 0.5), (1.0, 2.0))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="mujoco", choices=("mujoco", "pybullet"))
    add_out(ap, "height_rise_gains")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    base = params_for("standing")
    print(f"height step (quick form, {args.engine}), K_I = {base.leg.k_i:g} m/(N s), "
          f"K_P = {base.leg.k_p:g} m/N (Table 6.2)")
    print("| K_I scale | K_P scale | rise 10-90 % [s] | overshoot [%] |")
    print("|---|---|---|---|")
    for scale_i, scale_p in SCALES:
        scales = json.dumps({"standing_k_i": scale_i, "standing_k_p": scale_p})
        req = plan_runs("height_step", "compensated", 0,
                        {**QUICK_OPTIONS["height_step"], "force_loop_scales": scales},
                        engine=args.engine)[0]
        m = _run_request(req, False).metrics
        print(f"| {scale_i:g} | {scale_p:g} | {m['rise_time_median_s']:.2f} | "
              f"{m['overshoot_max_pct']:.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
