"""§8.3.3 options against the dissertation's parameters (issue 18 item 4), both off by default:

* a VMC integral term (``VmcParams.integral_gains``) on the step tests (standing set);
* stance/swing gain scheduling of the walking leg force controllers (``LegForceParams.
  k_p_swing`` / ``k_i_swing``) on the Table E.1 walk.

    PYTHONPATH=. python studies/stretch_gains.py [--hold-s 3] [--tests height_step roll_step]
        [--ki 1500 90 90] [--swing-ki 0.02] [--no-walk]

Prints per run: steady-state error (ground truth mean / max |.|, and of the controller's own
estimate, which is what an integral term drives to zero), median rise time and max overshoot of the
step tests, and max roll / pitch and falls of the walk. Minutes of wall time.
"""

from __future__ import annotations

import argparse

from _report import add_out, tee

from hexapod_gym.control.params import params_for, replace_nested
from hexapod_gym.episode.experiments import plan
from hexapod_gym.scenarios import runner


def _run(name: str, params, **opts):
    spec, o, rp = plan(name, 0, **opts)
    rp.params = params  # a PostureParams: params_for passes it through
    return runner._execute(spec, o, rp, "compensated", 0, None).metrics


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold-s", type=float, default=3.0, help="hold of each step [s]")
    ap.add_argument("--tests", nargs="+", default=["height_step", "roll_step"])
    ap.add_argument("--ki", nargs=3, type=float, default=[1500.0, 90.0, 90.0],
                    help="VMC integral gains: height [N/(m s)], roll, pitch [N m/(rad s)] "
                         "(default K / 1 s: the Table 6.1 stiffness over a 1 s integral time)")
    ap.add_argument("--swing-ki", type=float, default=0.02,
                    help="K_I in swing [m/(N s)] (Table 7.2 stance 0.01)")
    ap.add_argument("--no-walk", action="store_true")
    add_out(ap, "stretch_gains")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    standing = params_for("standing")
    variants = {"dissertation": standing,
                "vmc_integral": replace_nested(standing, vmc__integral_gains=tuple(args.ki))}
    for test in args.tests:
        for label, params in variants.items():
            m = _run(test, params, hold_s=args.hold_s, lead_s=1.0)
            unit = "mm" if test.startswith("height") else "deg"
            print(f"{test:12s} {label:13s} sse mean {m[f'sse_mean_abs_{unit}']:.3f} {unit}, "
                  f"max {m[f'sse_max_abs_{unit}']:.3f} {unit} (estimate: max "
                  f"{m[f'est_sse_max_abs_{unit}']:.3f} {unit}), rise median "
                  f"{m['rise_time_median_s']:.2f} s, overshoot max {m['overshoot_max_pct']:.1f} %",
                  flush=True)
    if not args.no_walk:
        walking = params_for("walking")
        for label, params in (("dissertation", walking),
                              ("swing_ki", replace_nested(walking, leg__k_i_swing=args.swing_ki))):
            m = _run("walk_table_e1", params)
            print(f"walk_table_e1 {label:13s} max roll {m['max_abs_roll_deg']:.2f} deg, max pitch "
                  f"{m['max_abs_pitch_deg']:.2f} deg, rms roll {m['rms_roll_deg']:.2f}, rms pitch "
                  f"{m['rms_pitch_deg']:.2f}, fell {m['fell']:.0f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
