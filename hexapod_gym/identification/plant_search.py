"""Search the uncertain plant parameters for the plants the dissertation's figures allow
(issue 29): ``hexapod-gym identify-plant``.

Each trial draws a plant from :data:`KNOBS` (SimConfig fields the dissertation does not give:
the command latency, the AX-12A compliance registers, punch, torque limit, friction, the
setpoint lag; and the simulator's force-loop calibration, the scales of the force
controllers' gains that stand for how strongly the dissertation's own loop acted on its robot,
:data:`FORCE_LOOP_PREFIX`, ``SimConfig.force_loop``), runs the scenarios the figures
need on it (:func:`plant_requests`: the reproduction report's quick forms, in MuJoCo by default, the faster engine) and scores the
simulated figures against the measured ones (:mod:`hexapod_gym.identification.figures`): the
objective is :func:`~hexapod_gym.identification.figures.distance` over the fit figures; the
held-out figures are recorded beside it and never steer the search. The study lives in an
Optuna RDB storage (SQLite by default) and resumes, like ``hexapod-gym tune``'s; trial 0 is
the nominal plant.

:func:`consistent_plants` is the answer: the trials whose every fit figure lies within its
measurement's tolerance (each term <= 1), and :func:`spread` their range per knob - a knob
whose consistent values span its whole search range is one the figures cannot identify.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hexapod_gym._command import UsageError
from hexapod_gym.backends.config import IDENTIFIED_FORCE_LOOP
from hexapod_gym.identification import figures as fig

#: Named, not __name__: the module also runs as ``__main__`` (its records reach the package logger).
log = logging.getLogger("hexapod_gym.identification.plant_search")

__all__ = ["KNOBS", "PlantKnob", "consistent_plants", "nominal_plant", "plant_requests",
           "run_plant", "run_search", "spread", "write_report"]


@dataclass(frozen=True)
class PlantKnob:
    """One searched plant parameter: ``name`` a SimConfig field (``a__b`` nested) in
    [``low``, ``high``] (``log``: sampled on a log scale; ``integer``), ``nominal`` today's
    value, ``source`` why the range."""

    name: str
    low: float
    high: float
    nominal: float
    source: str
    log: bool = False
    integer: bool = False


#: Prefix of the controller-side knobs: the simulator's calibration of the force controllers'
#: gains (``force_loop__standing_k_p`` is ``SimConfig.force_loop.standing_k_p``,
#: :class:`~hexapod_gym.backends.config.ForceLoopCalibration`), which the simulated runs'
#: controllers read; the see-saw records (``--record``) run none.
FORCE_LOOP_PREFIX = "force_loop__"
#: The searched plant (SimConfig / AX12AParams fields; their docstrings give the registers).
KNOBS: tuple[PlantKnob, ...] = (
    PlantKnob("command_latency_steps", 0, 5, 0,
              "control periods (10 ms) from a goal write to the servo acting on it: 17-50 ms "
              "reported for the AX-12A (P. Corke's AX-12A notes), 0 today", integer=True),
    PlantKnob("actuator__compliance_slope_ticks", 16, 128, 32,
              "registers 28/29, factory 32; the dissertation does not give its setting",
              log=True),
    PlantKnob("actuator__compliance_margin_ticks", 0, 8, 1,
              "registers 26/27, factory 1 (ROBOTIS e-manual); up to 8 for a worn gear train "
              "(the first search's best plants sat at the old edge, 4)"),
    PlantKnob("actuator__punch", 0, 128, 32,
              "register 48, factory 32 (ROBOTIS e-manual); the register goes to 1023"),
    PlantKnob("actuator__torque_limit", 256, 1023, 1023,
              "register 34, factory 1023; a worn or current-limited servo gives less (the "
              "first search's best plants sat at the old edge, 512)"),
    PlantKnob("actuator__coulomb_friction_nm", 0.0, 0.2, 0.03,
              "gear friction, unpublished for the AX-12A: 0.03 N m today (robot/ax12.py); "
              "up to 13 % of the 1.5 N m stall torque (the first search sat at 0.1)"),
    PlantKnob("actuator__viscous_friction_nm_s", 0.0, 0.05, 0.0,
              "gear viscous friction beyond the motor's back-EMF, unpublished: 0 today"),
    PlantKnob("actuator__setpoint_time_constant_s", 0.0, 0.1, 0.0,
              "first-order lag of the servo's response to a new goal, unpublished: 0 today"),
    PlantKnob("actuator__load_friction_ratio", 0.0, 0.3, 0.0,
              "gear friction growing with the load torque (BAM models of Dynamixel MX "
              "servos, Duclusaud et al. 2024): 0 today"),
    PlantKnob("actuator__backlash_ticks", 0.0, 16.0, 0.0,
              "free play of the gear train between motor and output (core.servo.servo_drive), "
              "unpublished for the AX-12A: 0 today; 16 ticks is 4.7 deg (issue 29's candidate "
              "for the flat walk's roughness; session 21's probe was best at 8, then the edge)"),
    PlantKnob("imu__accel_tilt_time_constant_s", 0.0, 2.0, 0.0,
              "time constant of the AHRS's pull toward its accelerometer's vertical, which "
              "body accelerations tilt (backends/sensors.AccelTiltError): unpublished for the "
              "3DM-GX3-25, 0 (off) today"),
    PlantKnob("servo_zero_error_std_ticks", 0.0, 4.0, 0.0,
              "spread of the servos' zero errors against the kinematic model (SimConfig), one "
              "fixed robot (servo_zero_error_seed 0): the dissertation names commanded-vs-actual "
              "servo position and kinematic-model errors (§6.3.1.1, §7.4.1), not their size; "
              "4 ticks is 1.2 deg; 0 (an exact robot) today"),
    # controller side (FORCE_LOOP_PREFIX); ranges: K_P x0.1-2, K_I x0.5-3 bracket the step-test
    # grid's fit (standing K_P x0.25, K_I x1.25-1.5, studies/standing_gain_scales.py) with the
    # tables' gains inside; the walking scales take the same ranges
    PlantKnob("force_loop__standing_k_p", 0.1, 2.0, IDENTIFIED_FORCE_LOOP.standing_k_p,
              "controller side: the standing force loop's proportional path on the robot "
              "against Table 6.2's K_P on our servos (the attitude steps' jump, "
              "studies/standing_gain_scales.py); 0.2 today (backends.config."
              "IDENTIFIED_FORCE_LOOP; 1 before session 19)", log=True),
    PlantKnob("force_loop__standing_k_i", 0.5, 3.0, IDENTIFIED_FORCE_LOOP.standing_k_i,
              "controller side: the standing force loop's integrators on the robot against "
              "Table 6.2's K_I (the height step's rise ~ 1 / (K_I K_z), studies/"
              "height_rise_gains.py; the loop's period, 'usually 50-100 Hz', §6.1.4.2); 1.35 "
              "today (IDENTIFIED_FORCE_LOOP; 1 before session 19)", log=True),
    PlantKnob("force_loop__walking_k_p", 0.1, 2.0, IDENTIFIED_FORCE_LOOP.walking_k_p,
              "controller side: Table 7.2's walking K_P, as the standing one; 1 today", log=True),
    PlantKnob("force_loop__walking_k_i", 0.5, 3.0, IDENTIFIED_FORCE_LOOP.walking_k_i,
              "controller side: Table 7.2's walking K_I, as the standing one; 1 today", log=True),
)
_KNOB = {k.name: k for k in KNOBS}

#: Where a new study reads the runs' roll and pitch: the simulator's true attitude, as the
#: dissertation's figures were measured, by its Vicon motion capture ("For all tests, the Vicon
#: motion capture system was used to obtain ground truth measurements", §7.3; the step tests'
#: plots and figures are the Vicon's, §6.2.4, §6.3.1.1). "imu" (the IMU's reading, with the
#: AHRS's tilt error when its knob is on) is what a robot without motion capture measures;
#: a study started with "imu" records it and resumes with it.
ATTITUDE = "true"

#: Table E.1 variants a trial walks (of the report's four: forward and back from two starts)
TABLE_E1_VARIANTS = 2


def nominal_plant() -> dict[str, float]:
    """Today's plant as knob values."""
    return {k.name: k.nominal for k in KNOBS}


def _check_plant(plant: dict[str, Any]) -> None:
    for name, v in plant.items():
        k = _KNOB.get(name)
        if k is None:
            raise ValueError(f"unknown plant knob {name!r}; the knobs: {', '.join(_KNOB)}")
        if not (isinstance(v, (int, float)) and math.isfinite(v) and k.low <= v <= k.high):
            raise ValueError(f"{name}={v!r}: outside the searched range [{k.low}, {k.high}]")


def plant_requests(plant: dict[str, Any], figure_names: Sequence[str] | None = None,
                   engine: str = "mujoco", seed: int = 0, attitude: str = "true") -> list:
    """The scenario runs the figures ``figure_names`` (default all) need, on ``plant`` (knob
    values; the rest nominal): the reproduction report's quick forms, the modes the figures
    use, :data:`TABLE_E1_VARIANTS` of the Table E.1 walks. attitude: where the runs' roll and
    pitch are read (``SimConfig.metrics_attitude``): "true", the simulator's ground truth, as
    the dissertation's Vicon measured (:data:`ATTITUDE`), or "imu", the IMU's reading."""
    from hexapod_gym.backends.config import METRICS_ATTITUDES
    from hexapod_gym.scenarios.report import QUICK_OPTIONS, QUICK_VARIANTS
    from hexapod_gym.scenarios.runner import plan_runs

    _check_plant(plant)
    if attitude not in METRICS_ATTITUDES:
        raise ValueError(f"attitude must be one of {METRICS_ATTITUDES}, got {attitude!r}")
    fields = {k: (int(v) if _KNOB[k].integer else float(v)) for k, v in sorted(plant.items())}
    if attitude != "true":
        fields["metrics_attitude"] = attitude
    text = json.dumps(fields)
    reqs = []
    for name, modes in fig.scenarios_of(figure_names).items():
        opts = {**QUICK_OPTIONS.get(name, {}), "plant": text}
        mode = "both" if len(modes) == 2 else next(iter(modes))
        runs = plan_runs(name, mode, seed, opts, engine=engine)
        keep = TABLE_E1_VARIANTS if name == "walk_table_e1" else QUICK_VARIANTS.get(name)
        if keep is not None:
            runs = runs[: len(modes) * keep]
        reqs += runs
    return reqs


def run_plant(plant: dict[str, Any], figure_names: Sequence[str] | None = None,
              engine: str = "mujoco", seed: int = 0, attitude: str = "true"
              ) -> dict[str, float]:
    """The simulated figures ``figure_names`` (default all) of ``plant``, one run after
    another in this process (``attitude``: :func:`plant_requests`)."""
    from hexapod_gym.scenarios.runner import _run_request

    results = [_run_request(r, False) for r in plant_requests(plant, figure_names, engine,
                                                              seed, attitude)]
    return fig.simulated_figures(results, figure_names)


# ------------------------------------------------------------------ the study
def _suggest(trial, knobs: Sequence[str] | None = None) -> dict[str, float]:
    out: dict[str, float] = {}
    for k in KNOBS:
        if knobs is not None and k.name not in knobs:
            continue
        if k.integer:
            out[k.name] = trial.suggest_int(k.name, int(k.low), int(k.high))
        else:
            out[k.name] = trial.suggest_float(k.name, k.low, k.high, log=k.log)
    return out


def _check_knobs(knobs: Sequence[str] | None) -> list[str] | None:
    if knobs is None:
        return None
    bad = [k for k in knobs if k not in _KNOB]
    if bad or not knobs:
        raise UsageError(f"unknown plant knobs {bad}; the knobs: {', '.join(_KNOB)}" if bad
                         else "knobs: name at least one knob, or None for all")
    return [k.name for k in KNOBS if k.name in knobs]


def figure_table(study) -> tuple:
    """The measured figures of ``study``: the dissertation's (:data:`figures.FIGURES`), or
    those of the see-saw records (``--record``) or rollout logs (``--log``) it was made with."""
    stored = study.user_attrs["figures"].get("targets")
    if stored is None:
        return fig.FIGURES
    return tuple(fig.Figure(**f) for f in stored["figures"])


def run_search(storage: str, study_name: str, n_trials: int, engine: str = "mujoco",
               fit: Sequence[str] | None = fig.FIT, held_out: Sequence[str] = fig.HELD_OUT,
               sampler: str = "tpe", seed: int = 0, timeout_s: float | None = None,
               progress: bool = True, targets=None, knobs: Sequence[str] | None = None,
               attitude: str = ATTITUDE):
    """Create or resume the study and run ``n_trials`` more trials in this process (the nominal
    plant first in a new study). Each trial's value is the distance over ``fit``; its figures
    (fit and held out) and terms are kept as user attributes. Returns the study.

    targets: None, the dissertation's figures; a :class:`~hexapod_gym.identification.
    record_objective.RecordTargets`, a robot's see-saw records (each trial runs the see-saw on
    its plant), or a :class:`~hexapod_gym.identification.log_objective.LogTargets`, a robot's
    rollout logs (each trial replays the run on its plant); ``fit`` None: all of their
    features. knobs: the searched knobs (default
    all of :data:`KNOBS`; the others stay nominal). attitude: where the runs read roll and
    pitch (:func:`plant_requests`; stored with a new study, "true" for one stored without)."""
    import optuna

    from hexapod_gym.tuning.study import make_sampler, make_storage

    if isinstance(n_trials, bool) or not isinstance(n_trials, int) or n_trials < 1:
        raise UsageError(f"n_trials must be an integer >= 1, got {n_trials!r}")
    if sampler == "cmaes":
        raise UsageError("sampler cmaes: use tpe or random for the plant search")
    knobs = _check_knobs(knobs)
    searched = knobs
    if targets is not None:
        # the see-saw runs the servos alone, a robot's log ran the tables' gains: neither
        # reads the simulator's force-loop calibration (targets.force_loop_knobs_refused)
        why = targets.force_loop_knobs_refused
        controller = [k for k in knobs or () if k.startswith(FORCE_LOOP_PREFIX)]
        if controller and why:
            raise UsageError(f"knobs {controller}: {why}; search the plant knobs only")
        searched = knobs or [k.name for k in KNOBS
                             if not (why and k.name.startswith(FORCE_LOOP_PREFIX))]
    table = fig.FIGURES if targets is None else targets.figures
    if fit is None:
        fit = [f.name for f in table if f.name not in set(held_out)]
    fit, held_out = list(fit), list(held_out)
    overlap = sorted(set(fit) & set(held_out))
    if overlap:
        raise UsageError(f"figures both fitted and held out: {overlap}")
    names = [*fit, *held_out]
    try:
        fig.terms(dict.fromkeys(names, 0.0), names, table)  # names every unknown figure
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(storage=make_storage(storage), study_name=study_name,
                                sampler=make_sampler(sampler, seed), direction="minimize",
                                load_if_exists=True)
    expected: dict[str, Any] = {"fit": fit, "held_out": held_out, "engine": engine}
    if targets is not None:
        expected["targets"] = {**targets.describe(),
                               "figures": [dataclasses.asdict(f) for f in targets.figures]}
    if knobs is not None:
        expected["knobs"] = knobs
    if attitude != "true" and targets is None:
        expected["attitude"] = attitude
    stored = study.user_attrs.get("figures")
    if stored is None:
        study.set_user_attr("figures", expected)
        study.enqueue_trial({k: v for k, v in nominal_plant().items()
                             if searched is None or k in searched}, user_attrs={"nominal": True})
    elif stored != json.loads(json.dumps(expected)):
        raise UsageError(f"study {study_name!r} was created with other figures, knobs, records "
                         f"or engine ({stored}); use a new --study-name")
    t0 = time.time()

    def objective(trial) -> float:
        plant = _suggest(trial, searched)
        sim = run_plant(plant, names, engine, attitude=attitude) if targets is None \
            else targets.simulate(plant, engine)
        trial.set_user_attr("figures", sim)
        trial.set_user_attr("terms", fig.terms(sim, names, table))
        trial.set_user_attr("held_out_distance", fig.distance(sim, held_out, figures=table)
                            if held_out else math.nan)
        value = fig.distance(sim, fit, figures=table)
        if progress:
            log.info(f"[identify-plant {time.time() - t0:6.0f}s] trial {trial.number}: distance "
                     f"{value:.3f} (held out {trial.user_attrs['held_out_distance']:.3f})")
        return value if math.isfinite(value) else 1e6

    # a plant whose simulation diverges (MuJoCo resets it: RuntimeError) is a failed trial,
    # recorded as such, not the end of the search
    study.optimize(objective, n_trials=n_trials, timeout=timeout_s, gc_after_trial=False,
                   catch=(RuntimeError,))
    return study


# ------------------------------------------------------------------ the answer
def _complete(study) -> list:
    import optuna

    return [t for t in study.get_trials(deepcopy=False)
            if t.state == optuna.trial.TrialState.COMPLETE and "terms" in t.user_attrs]


def consistent_plants(study, fit: Sequence[str] | None = None) -> list:
    """The completed trials whose every fit figure (default the study's) is within its
    tolerance (term <= 1), best first."""
    fit = list(fit if fit is not None else study.user_attrs["figures"]["fit"])
    ok = [t for t in _complete(study) if all(t.user_attrs["terms"][n] <= 1.0 for n in fit)]
    return sorted(ok, key=lambda t: t.value)


def spread(trials: Sequence) -> dict[str, tuple[float, float, float]]:
    """(min, median, max) of each knob over ``trials``; a knob whose values span its whole
    range is not identified by the figures."""
    out = {}
    for k in KNOBS:
        vals = sorted(float(t.params[k.name]) for t in trials if k.name in t.params)
        if vals:
            m = len(vals) // 2
            med = vals[m] if len(vals) % 2 else 0.5 * (vals[m - 1] + vals[m])
            out[k.name] = (vals[0], med, vals[-1])
    return out


#: Rows of the report's table of figure pairs no trial meets together.
MAX_PAIRS = 12


def reach(trials: Sequence, names: Sequence[str]) -> dict[str, tuple[int, float]]:
    """Per figure of ``names``: how many of ``trials`` meet it (term <= 1) and the smallest
    term any reaches. A figure no trial meets is one no searched plant can give."""
    out = {}
    for n in names:
        terms = [float(t.user_attrs["terms"][n]) for t in trials if n in t.user_attrs["terms"]]
        if terms:
            out[n] = (sum(x <= 1.0 for x in terms), min(terms))
    return out


def conflicts(trials: Sequence, names: Sequence[str]) -> list[tuple[str, str, int, int, float]]:
    """The pairs of figures of ``names`` that some trials meet one at a time but no trial meets
    together: (a, b, trials meeting a, trials meeting b, the smallest larger term of the two
    over the trials), the pairs with the best joint term first. What one plant cannot give at
    once: a term missing from the plant, or a figure the plant does not set."""
    met = {n: {t.number for t in trials if t.user_attrs["terms"].get(n, math.inf) <= 1.0}
           for n in names}
    out = []
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            if met[a] and met[b] and not met[a] & met[b]:
                joint = min(max(t.user_attrs["terms"][a], t.user_attrs["terms"][b])
                            for t in trials if a in t.user_attrs["terms"]
                            and b in t.user_attrs["terms"])
                out.append((a, b, len(met[a]), len(met[b]), float(joint)))
    return sorted(out, key=lambda c: c[4])


def _check_line(check: dict[str, Any], names: dict[str, Any], table) -> str:
    d = {k: (fig.distance(check[k], names["fit"], figures=table),
             fig.distance(check[k], names["held_out"], figures=table) if names["held_out"]
             else math.nan) for k in ("nominal", "best")}
    return (f"In {check['engine']} (the sim-to-sim check): nominal plant {d['nominal'][0]:.3f} "
            f"over the fit figures / {d['nominal'][1]:.3f} held out, best plant "
            f"{d['best'][0]:.3f} / {d['best'][1]:.3f}.")


def check_in_engine(study, engine: str) -> dict[str, dict[str, float]]:
    """The nominal and the best plant of ``study`` run in ``engine`` (the other engine than the
    search's: the sim-to-sim check of the identified plant): {"nominal": figures, "best":
    figures}. Only for a study against the dissertation's figures."""
    names = study.user_attrs["figures"]
    if "targets" in names:
        raise ValueError("the engine check runs the dissertation's figures; this study fitted "
                         "a robot's records or logs")
    figure_names = [*names["fit"], *names["held_out"]]
    best = min(_complete(study), key=lambda t: t.value)
    knobs = names.get("knobs")
    nominal = {k: v for k, v in nominal_plant().items() if knobs is None or k in knobs}
    attitude = names.get("attitude", "true")
    return {"nominal": run_plant(nominal, figure_names, engine, attitude=attitude),
            "best": run_plant(best.params, figure_names, engine, attitude=attitude)}


def _measured(stored: dict[str, Any] | None) -> str:
    """What a study fitted, from its stored targets (the report's title)."""
    if stored is None:
        return "the dissertation's figures"
    kinds = [("rollout logs" if "run" in p else "see-saw records")
             for p in stored.get("parts", [stored])]
    return " and ".join(dict.fromkeys(kinds))


def write_report(study, out: Path, check: dict[str, Any] | None = None) -> Path:
    """``out/plant_identification.md`` and ``.json``: the best plant, its figures against the
    measured ones (fit and held out), the consistent set and its spread per knob. check:
    ``{"engine": name, **check_in_engine(...)}``, the same two plants in the other engine
    (extra columns and distances)."""
    from hexapod_gym._tables import markdown_table

    out.mkdir(parents=True, exist_ok=True)
    names = study.user_attrs["figures"]
    trials = sorted(_complete(study), key=lambda t: t.value)
    if not trials:
        raise ValueError("the study has no completed trial yet")
    best = trials[0]
    nominal = next((t for t in trials if t.user_attrs.get("nominal")), None)
    consistent = consistent_plants(study)
    group = consistent if consistent else trials[: max(1, len(trials) // 10)]
    sp = spread(group)
    rows = []
    for f in figure_table(study):
        if f.name not in best.user_attrs["figures"]:
            continue
        role = "fit" if f.name in names["fit"] else "held out"
        nom = nominal.user_attrs["figures"][f.name] if nominal else math.nan
        rows.append([f.name, role, f"{'<= ' if f.kind == 'upper' else ''}{f.value:g}",
                     f"{f.tolerance:g}", f"{nom:.3g}", f"{best.user_attrs['figures'][f.name]:.3g}",
                     f"{best.user_attrs['terms'][f.name]:.2f}",
                     *((f"{check['nominal'][f.name]:.3g}", f"{check['best'][f.name]:.3g}")
                       if check else ()), f.source])
    knob_rows = [[k.name, f"{k.low:g}-{k.high:g}" if k.name in best.params else "not searched",
                  f"{k.nominal:g}", f"{best.params[k.name]:.4g}" if k.name in best.params
                  else f"{k.nominal:g}",
                  *(f"{v:.4g}" for v in sp.get(k.name, (math.nan,) * 3)),
                  "yes" if k.name in sp and sp[k.name][0] <= k.low + 0.1 * (k.high - k.low)
                  and sp[k.name][2] >= k.high - 0.1 * (k.high - k.low) else "no", k.source]
                 for k in KNOBS]
    lines = [
        "# Plant identification against " + _measured(names.get("targets")),
        "",
        (f"Study `{study.study_name}`, {len(trials)} completed trials, engine "
        f"{names['engine']}; objective: the RMS of the fit figures' terms (each "
        "|sim - measured| / tolerance, or its excess over a bound; <= 1 is within the "
        "measurement's tolerance). Made by `hexapod-gym identify-plant`."),
        "",
        f"Best trial #{best.number}: distance {best.value:.3f} over the fit figures, "
        f"{best.user_attrs['held_out_distance']:.3f} over the held-out ones"
        + (f" (nominal plant: {nominal.value:.3f} / "
           f"{nominal.user_attrs['held_out_distance']:.3f})" if nominal else "") + ".",
        "",
        markdown_table(["figure", "role", "measured", "tolerance", "nominal plant", "best plant",
                        "term", *((f"nominal, {check['engine']}", f"best, {check['engine']}")
                                  if check else ()), "source"], rows),
        "",
        *((_check_line(check, names, figure_table(study)), "") if check else ()),
        (f"{len(consistent)} trials are consistent with every fit figure (each term <= 1); "
         "their spread per knob:" if consistent else
         "No trial is consistent with every fit figure yet; the spread of the best tenth of "
         f"the trials ({len(group)}):"),
        "",
        markdown_table(["knob", "searched", "nominal", "best", "min", "median", "max",
                        "spans its range (not identified)", "source of the range"], knob_rows),
        "",
    ]
    every = [*names["fit"], *names["held_out"]]
    reached = reach(trials, every)
    pairs = conflicts(trials, every)
    never = [n for n, (k, _) in reached.items() if k == 0]
    rare = max(2, len(trials) // 50)
    lines += [
        "## What no searched plant gives",
        "",
        (f"Over the {len(trials)} trials: the figures at most {rare} trials meet (term <= 1), "
         "with the smallest term any reached, then the pairs that trials meet one at a time "
         f"but never together ({len(pairs)}, the first {min(len(pairs), MAX_PAIRS)} by their "
         "best joint term). Such a figure or pair needs a term the plant model lacks, or is "
         "not a plant property."),
        "",
        markdown_table(["figure", "role", "trials meeting it", "smallest term"],
                       [[n, "fit" if n in names["fit"] else "held out", k, f"{m:.2f}"]
                        for n, (k, m) in reached.items() if k <= rare])
        if reached else "(no figure)",
        "",
        (f"Never met: {', '.join(never)}." if never else "Every figure is met by some trial."),
        "",
        (markdown_table(["figure a", "figure b", "trials meeting a", "trials meeting b",
                         "best joint term"], [[a, b, na, nb, f"{j:.2f}"]
                                              for a, b, na, nb, j in pairs[:MAX_PAIRS]])
         if pairs else "No pair of figures met alone is missed together."),
        "",
    ]
    md = out / "plant_identification.md"
    md.write_text("\n".join(lines))
    (out / "plant_identification.json").write_text(json.dumps({
        "study": study.study_name, "engine": names["engine"], "fit": names["fit"],
        "held_out": names["held_out"], "trials": len(trials),
        "best": {"number": best.number, "distance": best.value, "params": best.params,
                 "figures": best.user_attrs["figures"],
                 "held_out_distance": best.user_attrs["held_out_distance"]},
        "consistent": [{"number": t.number, "distance": t.value, "params": t.params}
                       for t in consistent],
        "spread": {k: list(v) for k, v in sp.items()},
        "reach": {n: {"trials_meeting": k, "smallest_term": m} for n, (k, m) in reached.items()},
        "conflicts": [{"a": a, "b": b, "trials_meeting_a": na, "trials_meeting_b": nb,
                       "best_joint_term": j} for a, b, na, nb, j in pairs],
        "check": check,
    }, indent=1) + "\n")
    return md


# ------------------------------------------------------------------ sensitivity
def sensitivity_plants(knobs: Sequence[str] | None = None) -> list[tuple[str, dict[str, float]]]:
    """(label, plant) of the one-at-a-time sweep: the nominal plant, then each knob of
    ``knobs`` (default all) alone at its range's low and high edge (an edge equal to the
    nominal value is left out)."""
    knobs = _check_knobs(knobs) or [k.name for k in KNOBS]
    out = [("nominal", nominal_plant())]
    for name in knobs:
        k = _KNOB[name]
        for edge in (k.low, k.high):
            if edge != k.nominal:
                out.append((f"{name}={edge:g}", {**nominal_plant(), name: edge}))
    return out


def _run_or_nan(plant: dict[str, Any], names: Sequence[str], engine: str,
                attitude: str = "true") -> dict[str, float]:
    """:func:`run_plant`, with every figure NaN for a plant whose simulation diverges."""
    try:
        return run_plant(plant, names, engine, attitude=attitude)
    except RuntimeError:
        return dict.fromkeys(names, math.nan)


def sensitivity(figure_names: Sequence[str] | None = None, knobs: Sequence[str] | None = None,
                engine: str = "mujoco", workers: int = 1, progress: bool = True,
                attitude: str = ATTITUDE) -> list[tuple[str, dict[str, float]]]:
    """Each plant of :func:`sensitivity_plants` run for the figures ``figure_names`` (default
    all; roll and pitch read as ``attitude`` says, :func:`plant_requests`): [(label,
    simulated figures)], nominal first. A figure that no knob moves beyond its
    tolerance cannot be fitted by the knobs; a knob that moves no figure cannot be identified
    by them."""
    plants = sensitivity_plants(knobs)
    names = list(figure_names) if figure_names is not None else [f.name for f in fig.FIGURES]
    t0 = time.time()
    out: list[tuple[str, dict[str, float]]] = []

    def done(label: str, figures: dict[str, float]) -> None:
        out.append((label, figures))
        if progress:
            log.info(f"[sensitivity {time.time() - t0:6.0f}s] {len(out)}/{len(plants)} {label}")

    if workers == 1:
        for label, plant in plants:
            done(label, _run_or_nan(plant, names, engine, attitude))
        return out
    from concurrent.futures import ProcessPoolExecutor
    from multiprocessing import get_context

    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        futures = [pool.submit(_run_or_nan, plant, names, engine, attitude)
                   for _, plant in plants]
        for (label, _), fut in zip(plants, futures):
            done(label, fut.result())
    return out


def write_sensitivity(rows: list[tuple[str, dict[str, float]]], out: Path,
                      engine: str = "mujoco") -> Path:
    """``out/plant_sensitivity.md`` / ``.json``: every figure per plant of the sweep, its term
    against the measurement, and per figure the knobs that move it by more than a
    tolerance (a plant whose simulation diverged: every figure NaN, "diverged")."""
    from hexapod_gym._tables import markdown_table

    out.mkdir(parents=True, exist_ok=True)
    (nominal_label, nominal), rest = rows[0], rows[1:]
    diverged = [label for label, sim in rest if all(math.isnan(v) for v in sim.values())]
    rest = [(label, sim) for label, sim in rest if label not in diverged]
    names = [f.name for f in fig.FIGURES if f.name in nominal]
    by_name = {f.name: f for f in fig.FIGURES}
    table = []
    moved_by: dict[str, list[str]] = {n: [] for n in names}
    for n in names:
        f = by_name[n]
        cells = [n, f"{'<= ' if f.kind == 'upper' else ''}{f.value:g} +- {f.tolerance:g}",
                 f"{nominal[n]:.3g}"]
        for label, sim in rest:
            delta = sim[n] - nominal[n]
            cells.append(f"{sim[n]:.3g}" + (" *" if abs(delta) > f.tolerance else ""))
            if abs(delta) > f.tolerance:
                moved_by[n].append(label)
        table.append(cells)
    unmoved = [n for n in names if not moved_by[n]]
    silent = [label for label, sim in rest
              if all(abs(sim[n] - nominal[n]) <= by_name[n].tolerance for n in names)]
    lines = [
        "# Plant sensitivity: one knob at a time at its range's edges",
        "",
        (f"Engine {engine}; the reproduction report's quick forms (`hexapod-gym identify-plant "
        "--sensitivity`). Each column is the nominal plant with one knob at an edge of its "
        "searched range; `*`: the figure moved by more than its measurement's tolerance."),
        "",
        markdown_table(["figure", "measured", nominal_label, *(label for label, _ in rest)],
                       table),
        "",
        "Figures no single knob moves beyond their tolerance: "
        + (", ".join(unmoved) if unmoved else "none") + ".",
        "",
        "Knob edges that move no figure beyond its tolerance: "
        + (", ".join(silent) if silent else "none") + ".",
        "",
        "Plants whose simulation diverged (left out above): "
        + (", ".join(diverged) if diverged else "none") + ".",
        "",
    ]
    md = out / "plant_sensitivity.md"
    md.write_text("\n".join(lines))
    (out / "plant_sensitivity.json").write_text(json.dumps(
        {"engine": engine, "rows": [{"plant": label, "figures": sim} for label, sim in rows],
         "moved_by": moved_by, "unmoved_figures": unmoved, "silent_knob_edges": silent,
         "diverged": diverged},
        indent=1) + "\n")
    return md


# ------------------------------------------------------------------ command line
def add_arguments(ap) -> None:
    """``hexapod-gym identify-plant``'s options."""
    from hexapod_gym._command import positive_int

    ap.add_argument("--trials", type=positive_int, default=50,
                    help="trials to add to the study (a new study starts with the nominal "
                         "plant)")
    ap.add_argument("--engine", choices=("mujoco", "pybullet"), default="mujoco",
                    help="the scenarios' engine (MuJoCo: about 3x faster)")
    ap.add_argument("--storage", default="sqlite:///results/identify_plant/study.db",
                    help="Optuna RDB storage URL (resumable)")
    ap.add_argument("--study-name", default="plant",
                    help="the study in the storage (a new name starts a new study)")
    ap.add_argument("--sampler", choices=("tpe", "random"), default="tpe",
                    help="Optuna's sampler (TPE: multivariate, constant liar across workers)")
    ap.add_argument("--seed", type=int, default=0, help="the sampler's seed")
    ap.add_argument("--timeout-s", type=float, default=None, help="stop after this many s")
    ap.add_argument("--workers", type=positive_int, default=1,
                    help="processes running trials of the same study at once")
    ap.add_argument("--fit", nargs="+", default=None, metavar="FIGURE",
                    help="the objective's figures (default all but the held-out ones)")
    ap.add_argument("--held-out", nargs="*", default=None, metavar="FIGURE",
                    help="figures kept out of the objective and reported (default: the pitch "
                         "step and the balance board)")
    ap.add_argument("--record", nargs="+", default=None, metavar="NPZ",
                    help="fit a robot's see-saw records (hexapod-gym identify --record) instead "
                         "of the dissertation's figures: each trial runs the same see-saw")
    ap.add_argument("--log", nargs="+", default=None, metavar="MCAP",
                    help="fit a robot's rollout logs (hexapod-gym rollout --log) of one run "
                         "instead of the dissertation's figures: each trial replays the run "
                         "(same policy, command, gait, duration) on its plant and reads the same "
                         "features (goal delay, following errors, the walk's tilt); with "
                         "--record, both are fitted together")
    ap.add_argument("--knobs", nargs="+", default=None, metavar="KNOB",
                    help=f"the searched knobs (default all; the rest nominal): "
                         f"{', '.join(_KNOB)}")
    ap.add_argument("--attitude", choices=("imu", "true"), default=ATTITUDE,
                    help="where the runs read roll and pitch: true (default; the simulator's "
                         "ground truth, as the dissertation's Vicon measured them) or imu (the "
                         "IMU's reading, with the AHRS's tilt error; the 'imu' study resumes "
                         "with it)")
    ap.add_argument("--sensitivity", action="store_true",
                    help="instead of a search: the nominal plant and each knob alone at its "
                         "range's edges, every figure (plant_sensitivity.md / .json)")
    ap.add_argument("--check-engine", choices=("mujoco", "pybullet"), default=None,
                    help="after the search, run the nominal and the best plant in this engine "
                         "too (the sim-to-sim check; extra report columns)")
    ap.add_argument("--report-only", action="store_true",
                    help="no new trials: write the report of the stored study")
    ap.add_argument("--out", type=Path, default=Path("results/identify_plant"),
                    help="folder of the report (plant_identification.md / .json)")
    ap.add_argument("--no-progress", action="store_true", help="no line per trial")


def run(args) -> int:
    """Run the search, then write the report; exit status 0."""
    from hexapod_gym._command import writable_folder
    from hexapod_gym.tuning.study import check_storage_url

    check_storage_url(args.storage)
    writable_folder(args.out)
    _check_knobs(args.knobs)
    if args.sensitivity:
        if args.record or args.log:
            raise UsageError("--sensitivity runs the dissertation's figures, not --record / "
                             "--log")
        rows = sensitivity(args.fit, args.knobs, args.engine, args.workers,
                           not args.no_progress, args.attitude)
        md = write_sensitivity(rows, args.out, args.engine)
        print(f"identify-plant: {md}", flush=True)
        return 0
    parts = []  # the robot's measurements: see-saw records and / or rollout logs
    if args.record:
        from hexapod_gym.identification.record_objective import record_targets

        try:
            parts.append(record_targets(args.record))
        except (ValueError, FileNotFoundError) as exc:
            raise UsageError(f"--record: {exc}") from None
    if args.log:
        from hexapod_gym.identification.log_objective import log_targets

        try:
            parts.append(log_targets(args.log))
        except (ValueError, FileNotFoundError) as exc:
            raise UsageError(f"--log: {exc}") from None
    from hexapod_gym.identification.targets import joint

    targets = joint(parts) if parts else None
    default_held_out = fig.HELD_OUT if targets is None else ()
    held_out = tuple(default_held_out if args.held_out is None else args.held_out)
    fit = tuple(args.fit) if args.fit is not None else None
    search = (args.storage, args.study_name, args.trials, args.engine, fit, held_out,
              args.sampler, args.seed, args.timeout_s, not args.no_progress, targets,
              args.knobs, args.attitude)
    if args.report_only:
        import optuna

        from hexapod_gym.tuning.study import make_storage

        try:
            study = optuna.load_study(study_name=args.study_name,
                                      storage=make_storage(args.storage))
        except KeyError:
            raise UsageError(f"no study {args.study_name!r} in {args.storage}") from None
    elif args.workers == 1:
        study = run_search(*search)
    else:
        study = _run_workers(search, args.workers)
    check = None
    if args.check_engine is not None:
        if args.check_engine == study.user_attrs["figures"]["engine"]:
            raise UsageError(f"--check-engine {args.check_engine}: the search's own engine")
        try:
            check = {"engine": args.check_engine, **check_in_engine(study, args.check_engine)}
        except ValueError as exc:
            raise UsageError(f"--check-engine: {exc}") from None
    if not _complete(study):
        raise UsageError(f"study {args.study_name!r} has no completed trial to report")
    md = write_report(study, args.out, check)
    print(f"identify-plant: {md}", flush=True)
    return 0


def _worker(search: tuple, worker: int, n_trials: int) -> None:
    storage, name, _, engine, fit, held_out, sampler, seed, timeout_s, progress, targets, \
        knobs, attitude = search
    if progress:  # a worker process is the front-end's hand: show its progress records
        from hexapod_gym._log import show_progress

        show_progress()
    run_search(storage, name, n_trials, engine, fit, held_out, sampler, seed + 1000 * worker,
               timeout_s, progress, targets, knobs, attitude)


def _run_workers(search: tuple, workers: int):
    """``search``'s trials over ``workers`` spawned processes on one storage (the study is
    made, with its nominal trial, in the first worker before the others start)."""
    from multiprocessing import get_context

    import optuna

    storage, name, n_trials = search[0], search[1], search[2]
    share = [n_trials // workers + (w < n_trials % workers) for w in range(workers)]
    ctx = get_context("spawn")
    first = ctx.Process(target=_worker, args=(search, 0, max(1, share[0])))
    first.start()
    while first.is_alive():  # the study and its nominal trial exist once it has a trial
        try:
            if optuna.load_study(study_name=name, storage=storage).trials:
                break
        except KeyError:
            pass
        time.sleep(1.0)
    procs = [first] + [ctx.Process(target=_worker, args=(search, w, share[w]))
                       for w in range(1, workers) if share[w] > 0]
    for p in procs[1:]:
        p.start()
    for p in procs:
        p.join()
    bad = [p.exitcode for p in procs if p.exitcode != 0]
    if bad:
        raise RuntimeError(f"identify-plant: {len(bad)} worker(s) failed (exit codes {bad})")
    return optuna.load_study(study_name=name, storage=storage)


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.identification.plant_search`` (= ``hexapod-gym identify-plant``)."""
    from hexapod_gym._command import standalone

    return standalone(add_arguments, run, argv, prog="hexapod-gym identify-plant",
                      description="search the plants the dissertation's measured figures allow "
                                  "(Optuna)")


if __name__ == "__main__":
    raise SystemExit(main())
