"""Every figure of the plant identification on plants with the force loops' gain scales (issue 29).

studies/standing_gain_scales.py finds standing K_P / K_I scales that put the three step tests
within the issue's goals; this scores the candidates on all of the dissertation's figures
(identification.figures: the fit ones and the held-out pitch step and balance board), as the
plant search scores a trial: the nominal plant and the foam search's best (trial 133), each as
it is and with the standing scales, and ``--extra`` plants given as JSON objects of knobs.
``--walking-grid`` instead runs the walking figures (flat walk, Table E.1) over a grid of the
walking force loop's scales (Table 7.2's K_P x 0.25 / 1 / 2, K_I x 0.5 / 1 / 2) on the nominal
plant with the standing scales.

    PYTHONPATH=. python studies/force_loop_plants.py [--workers 2] [--extra '{"force_loop__standing_k_i": 1.25}']
    PYTHONPATH=. python studies/force_loop_plants.py --walking-grid
    PYTHONPATH=. python studies/force_loop_plants.py --only-extra --extra '{...}'   # nominal + these

``--only-extra`` scores the nominal plant and the ``--extra`` plants alone (written as
``force_loop_plants_extra_<engine>.md``).
"""

from __future__ import annotations

import argparse
import json
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from _report import add_out, tee

ROOT = Path(__file__).resolve().parents[1]
FOAM_BEST = ROOT / "docs" / "reports" / "identify_plant" / "foam" / "plant_identification.json"


#: The force loops at the tables' own gains: "nominal" here is the nominal plant as it was
#: before session 19 adopted the standing scales (backends.config.IDENTIFIED_FORCE_LOOP), so
#: the committed tables rerun as they were.
TABLES_GAINS = {"force_loop__standing_k_p": 1.0, "force_loop__standing_k_i": 1.0,
                "force_loop__walking_k_p": 1.0, "force_loop__walking_k_i": 1.0}


def candidates(extra: list[str], only_extra: bool = False) -> dict[str, dict[str, float]]:
    """label -> plant (knob values, the rest nominal); ``only_extra``: the nominal plant and
    the ``extra`` ones alone."""
    from hexapod_gym.identification import plant_search as ps

    best = json.loads(FOAM_BEST.read_text())["best"]
    nominal = {**ps.nominal_plant(), **TABLES_GAINS}
    t133 = {**nominal, **best["params"]}

    def scaled(plant, k_p, k_i):
        return {**plant, "force_loop__standing_k_p": k_p, "force_loop__standing_k_i": k_i}

    out = {"nominal": nominal} if only_extra else {
           "nominal": nominal,
           "nominal, standing K_P x0.25, K_I x1.5": scaled(nominal, 0.25, 1.5),
           "nominal, standing K_P x0.25, K_I x2": scaled(nominal, 0.25, 2.0),
           f"trial {best['number']}": t133,
           f"trial {best['number']}, standing K_P x0.25, K_I x1.25": scaled(t133, 0.25, 1.25)}
    for text in extra:
        knobs = json.loads(text)
        out[f"nominal + {text}"] = {**nominal, **knobs}
    for plant in out.values():
        ps._check_plant(plant)  # names a bad knob before any run
    return out


#: The walking grid's scales of Table 7.2's K_P and K_I.
WALKING_K_P = (0.25, 1.0, 2.0)
WALKING_K_I = (0.5, 1.0, 2.0)


def walking_grid() -> dict[str, dict[str, float]]:
    """label -> plant: the nominal plant with the standing scales (K_P x0.25, K_I x1.5) and the
    walking force loop's scales over :data:`WALKING_K_P` x :data:`WALKING_K_I`."""
    from hexapod_gym.identification import plant_search as ps

    base = {**ps.nominal_plant(), **TABLES_GAINS, "force_loop__standing_k_p": 0.25,
            "force_loop__standing_k_i": 1.5}
    return {f"walking K_P x{kp:g}, K_I x{ki:g}": {**base, "force_loop__walking_k_p": kp,
                                                    "force_loop__walking_k_i": ki}
            for kp in WALKING_K_P for ki in WALKING_K_I}


def _figure_names(walking: bool) -> list[str]:
    from hexapod_gym.identification import figures as fig

    if walking:
        return [f.name for f in fig.FIGURES if f.scenario in ("walk_flat", "walk_table_e1")]
    return [*fig.FIT, *fig.HELD_OUT]


def _run(item: tuple[str, dict[str, float], str, bool]) -> tuple[str, dict[str, float]]:
    from hexapod_gym.identification import plant_search as ps

    label, plant, engine, walking = item
    return label, ps.run_plant(plant, _figure_names(walking), engine)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", default="mujoco", choices=("mujoco", "pybullet"))
    ap.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    ap.add_argument("--extra", nargs="*", default=[], metavar="JSON",
                    help="more plants: JSON objects of plant-search knobs over the nominal plant")
    ap.add_argument("--walking-grid", action="store_true",
                    help="the walking figures over a grid of the walking force loop's scales")
    ap.add_argument("--only-extra", action="store_true",
                    help="the nominal plant and the --extra plants only")
    add_out(ap, "force_loop_plants")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error("--workers must be >= 1")
    if args.walking_grid and args.extra:
        ap.error("--extra and --walking-grid: one or the other")
    if args.only_extra and not args.extra:
        ap.error("--only-extra needs --extra plants")
    try:
        plants = walking_grid() if args.walking_grid else candidates(args.extra, args.only_extra)
    except ValueError as exc:
        ap.error(str(exc))
    name = ("force_loop_walking" if args.walking_grid else
            "force_loop_plants_extra" if args.only_extra else "force_loop_plants")
    with tee(args.out, f"{name}_{args.engine}.md"):
        return _study(args, plants, name)


def _study(args, plants: dict[str, dict[str, float]], name: str) -> int:
    from hexapod_gym.identification import figures as fig

    names = _figure_names(args.walking_grid)
    jobs = [(k, p, args.engine, args.walking_grid) for k, p in plants.items()]
    with ProcessPoolExecutor(args.workers) as pool:
        sims = dict(pool.map(_run, jobs))
    if args.walking_grid:
        print(f"The walking figures ({args.engine}) on the nominal plant with the standing "
              f"scales, over the walking force loop's scales; distance: their terms' RMS.\n")
        print("| plant | distance | figures beyond their tolerance (term) |")
        print("|---|---|---|")
    else:
        print(f"All figures ({args.engine}), in tolerances RMS as the plant search scores "
              f"them: fit ({len(fig.FIT)} figures), held out ({', '.join(fig.HELD_OUT)}).\n")
        print("| plant | fit distance | held-out distance | figures beyond their tolerance "
              "(term) |")
        print("|---|---|---|---|")
    for label, sim in sims.items():
        terms = fig.terms(sim, names)
        beyond = ", ".join(f"{n} ({terms[n]:.2f})" for n in names if terms[n] > 1.0)
        scores = (f"{fig.distance(sim, names):.3f}" if args.walking_grid else
                  f"{fig.distance(sim, fig.FIT):.3f} | {fig.distance(sim, fig.HELD_OUT):.3f}")
        print(f"| {label} | {scores} | {beyond or 'none'} |")
    print("\n| figure | measured | " + " | ".join(sims) + " |")
    print("|---|---|" + "---|" * len(sims))
    for f in fig.FIGURES:
        if f.name in names:
            print(f"| {f.name} | {f.value:g} | "
                  + " | ".join(f"{sim[f.name]:.3g}" for sim in sims.values()) + " |")
    out = Path(args.out) / f"{name}_{args.engine}.json"
    out.write_text(json.dumps({"plants": plants, "figures": sims}, indent=1) + "\n")
    print(f"\n{out.relative_to(ROOT) if out.is_relative_to(ROOT) else out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
