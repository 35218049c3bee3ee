"""What the dissertation measured (SPEC §4) and the pass/fail criteria of issue 3.

:func:`comparison_rows` turns the results of a full set of scenario runs into the rows of the
sim-vs-dissertation table: scenario, metric, the dissertation's value, the simulation's
compensated and uncompensated values, and a verdict - ``PASS``/``FAIL`` for the issue's
criteria, ``info`` for numbers shown for comparison only.

Criteria (issue 3, item 4):

* step tests (§6.3.1): median 10-90 % rise time within a factor of 2 of the reported value
  (height 0.9 s, roll/pitch 0.5 s), and the largest steady-state error no worse than reported
  (height 2 mm, roll/pitch 0.3 deg); on the rocks (§6.3.2.2) the estimated height's
  steady-state error no worse than ~2 mm (the dissertation had no ground truth there);
* rocks (§6.3.2.1): compensated steady |roll|, |pitch| <= 1 deg with all six feet in contact,
  uncompensated tilt "several degrees" (taken as >= 3 deg), on every rock arrangement;
* balance board (§6.3.3): compensated body |roll|, |pitch| < 4 deg;
* Table E.1 block field (§7.4.2): compensated max |roll| and max |pitch| over the runs at
  least 20 % lower than uncompensated, over >= 3 runs forward and back from different starts
  (runs that walked off the platform - the dissertation's operator prevented that - are shown
  but not counted);
* no leg oscillating between its saturation limits in any walk (flat, Table E.1, random).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from hexapod_gym.episode.experiments import (
    DEFAULT_CONTROL_PERIOD_S,
    HEXAPOD_ROS_LABEL,
    PERIOD_LABEL_PREFIX,
)
from hexapod_gym.scenarios.result import ScenarioResult

PASS, FAIL, INFO = "PASS", "FAIL", "info"

#: What the dissertation measured (SPEC §4), one line per experiment, for side-by-side columns.
MEASURED = {
    "height_step": "rise ~0.9 s, steady-state error <= 2 mm, roll/pitch disturbed < 0.6 deg",
    "roll_step": "rise ~0.5 s, steady-state error < 0.3 deg, cross-axis < 0.5 deg",
    "pitch_step": "rise ~0.5 s, steady-state error < 0.3 deg, cross-axis < 0.5 deg",
    "rocks": "roll/pitch 9.5/1 deg uncompensated, 0.3/0.06 deg compensated, all feet in contact",
    "rocks_height_step": "estimated height steady-state error ~2 mm",
    "balance_board": "body roll/pitch < 4 deg (board +-10.5/11.5 deg)",
    "walk_flat": "max roll/pitch 1.8/1.4 deg uncompensated, 1.4/1.5 deg compensated",
    "walk_table_e1": "max roll/pitch 8.4/8.9 deg uncompensated, 6.0/6.4 deg compensated",
    "walk_random_blocks": "- (seeded fields of the test pool, made the Appendix E-2 way)",
}
#: Rise times must lie within this factor of the dissertation's (issue 3).
RISE_FACTOR = 2.0
#: Required reduction of the block-field maxima by compensation (issue 3: 20 %).
BLOCK_REDUCTION = 0.20
#: "Several degrees" of uncompensated tilt on the rocks [deg] (our reading of the issue).
ROCKS_MIN_UNCOMPENSATED_TILT_DEG = 3.0


@dataclass(frozen=True)
class Row:
    """One line of the comparison table (values in the unit named in ``metric``)."""

    scenario: str
    metric: str
    dissertation: str
    compensated: float | None
    uncompensated: float | None
    verdict: str
    note: str = ""


def _values(results: Sequence[ScenarioResult], name: str, mode: str, key: str) -> list[float]:
    return [float(r.metrics[key]) for r in results
            if r.name == name and r.mode == mode and key in r.metrics
            and math.isfinite(float(r.metrics[key]))]


def _agg(results, name, mode, key, how: Callable = max) -> float | None:
    v = _values(results, name, mode, key)
    return how(v) if v else None


def _runs(results, name, mode) -> int:
    return sum(1 for r in results if r.name == name and r.mode == mode)


def _verdict(ok: bool | None) -> str:
    if ok is None:
        return FAIL
    return PASS if ok else FAIL


def _both(results, name, key, how=max) -> tuple[float | None, float | None]:
    return _agg(results, name, "compensated", key, how), _agg(results, name, "uncompensated",
                                                                key, how)


def _step_rows(results, name: str, axis: str, rise_ref: float, sse_ref: float,
               cross: dict[str, float], section: str) -> list[Row]:
    unit = "mm" if axis == "height" else "deg"
    if not _runs(results, name, "compensated"):
        return []
    rows = []
    c, u = _both(results, name, "rise_time_median_s")
    ok = None if c is None else rise_ref / RISE_FACTOR <= c <= rise_ref * RISE_FACTOR
    rows.append(Row(name, "rise time 10-90 %, median over steps [s]",
                    f"~{rise_ref:g} ({section})", c, u, _verdict(ok),
                    f"within x{RISE_FACTOR:g}: {rise_ref / RISE_FACTOR:g}-"
                    f"{rise_ref * RISE_FACTOR:g} s"))
    c, u = _both(results, name, "rise_time_max_s")
    rows.append(Row(name, "rise time, slowest step [s]", "-", c, u, INFO))
    c, u = _both(results, name, f"sse_max_abs_{unit}")
    ok = None if c is None else c <= sse_ref
    rows.append(Row(name, f"steady-state error, largest |.| [{unit}]",
                    f"<= {sse_ref:g} ({section})", c, u, _verdict(ok)))
    c, u = _both(results, name, "overshoot_max_pct")
    rows.append(Row(name, "overshoot, largest [% of step]",
                    "none" if axis == "height" else "little", c, u, INFO))
    for other, ref in cross.items():
        ou = "mm" if other == "height" else "deg"
        c, u = _both(results, name, f"cross_{other}_max_{ou}")
        rows.append(Row(name, f"{other} disturbance during the steps, max |.| [{ou}]",
                        f"< {ref:g}" if math.isfinite(ref) else "-", c, u, INFO))
    return rows


def _rocks_rows(results) -> list[Row]:
    name = "rocks"
    if not _runs(results, name, "compensated"):
        return []
    rows = []
    n = _runs(results, name, "compensated")
    for key, label, ref in (("ss_max_abs_roll_deg", "roll", "0.3 (unc. 9.5)"),
                            ("ss_max_abs_pitch_deg", "pitch", "0.06 (unc. 1)")):
        c, u = _both(results, name, key)
        ok = None if c is None else c <= 1.0
        rows.append(Row(name, f"steady |{label}|, worst of {n} arrangements [deg]", ref, c, u,
                        _verdict(ok), "criterion: compensated <= 1 deg"))
    tilt_u = [max(r.metrics["ss_max_abs_roll_deg"], r.metrics["ss_max_abs_pitch_deg"])
              for r in results if r.name == name and r.mode == "uncompensated"]
    tilt_c = [max(r.metrics["ss_max_abs_roll_deg"], r.metrics["ss_max_abs_pitch_deg"])
              for r in results if r.name == name and r.mode == "compensated"]
    u = min(tilt_u) if tilt_u else None
    rows.append(Row(name, "steady tilt max(|roll|, |pitch|), least of the arrangements [deg]",
                    "9.5 uncompensated", min(tilt_c) if tilt_c else None, u,
                    _verdict(None if u is None else u >= ROCKS_MIN_UNCOMPENSATED_TILT_DEG),
                    f"criterion: uncompensated >= {ROCKS_MIN_UNCOMPENSATED_TILT_DEG:g} deg "
                    "(several degrees)"))
    c, u = _both(results, name, "ss_est_feet_in_contact_min", min)
    cl, ul = _both(results, name, "ss_feet_loaded", min)
    ok = None if c is None or cl is None else (c == 6 and cl == 6)
    rows.append(Row(name, "feet in contact, steady (sensor > 0.5 N, all samples) [-]",
                    "6 (unc.: not all)", c, u, _verdict(ok),
                    "criterion with the next row: compensated 6"))
    rows.append(Row(name, "feet carrying load, steady (true mean force > 0.5 N) [-]", "6", cl,
                    ul, _verdict(ok)))
    c, u = _both(results, name, "ss_true_contact_frac_min", min)
    rows.append(Row(name, "fraction of samples each foot touches (true force > 0.5 N), "
                    "worst foot [-]", "-", c, u, INFO, "< 1: the foot chatters on and off"))
    return rows


def _board_rows(results) -> list[Row]:
    name = "balance_board"
    if not _runs(results, name, "compensated"):
        return []
    rows = []
    for key, label in (("max_abs_roll_deg", "roll"), ("max_abs_pitch_deg", "pitch")):
        c, u = _both(results, name, key)
        rows.append(Row(name, f"body max |{label}| [deg]", "< 4", c, u,
                        _verdict(None if c is None else c < 4.0)))
    c, u = _both(results, name, "board_max_abs_roll_deg")
    rows.append(Row(name, "board max |roll| / applied [deg]", "~10.5", c, u, INFO))
    c, u = _both(results, name, "board_max_abs_pitch_deg")
    rows.append(Row(name, "board max |pitch| / applied [deg]", "~11.5", c, u, INFO))
    return rows


def _on_platform(results: Sequence[ScenarioResult], name: str) -> list[ScenarioResult]:
    """Runs of ``name`` that stayed on the platform (§7.3.2: the operator made sure of it)."""
    return [r for r in results if r.name == name and not r.metrics.get("off_platform", 0)]


def _walk_rows(results, name: str, refs: dict[str, str], criterion: bool) -> list[Row]:
    if not _runs(results, name, "compensated"):
        return []
    n = _runs(results, name, "compensated")
    valid = _on_platform(results, name)
    nv = min(_runs(valid, name, "compensated"), _runs(valid, name, "uncompensated"))
    rows = []
    for key, label in (("max_abs_roll_deg", "roll"), ("max_abs_pitch_deg", "pitch")):
        c, u = _both(results, name, key)
        if criterion:
            cv, uv = _both(valid, name, key)
            red = None if cv is None or not uv else 1.0 - cv / uv
            ok = None if red is None else (red >= BLOCK_REDUCTION and nv >= 3)
            note = (f"reduction {100 * red:.1f} % over the {nv} runs per mode that stayed on "
                    f"the platform (needs >= {100 * BLOCK_REDUCTION:g} % over >= 3 runs fwd+back)"
                    if red is not None else "")
            rows.append(Row(name, f"max |{label}| over the on-platform runs [deg]", refs[label],
                            cv, uv, _verdict(ok), note))
            if nv != n:
                rows.append(Row(name, f"max |{label}| over all {n} runs [deg]", refs[label], c,
                                u, INFO, "including runs that left the platform"))
        else:
            rows.append(Row(name, f"max |{label}| over {n} runs [deg]", refs[label], c, u,
                            INFO))
    c, u = _both(results, name, "fraction_within_2deg", min)
    rows.append(Row(name, "fraction of time within +-2 deg, worst run [-]",
                    refs.get("within", "-"), c, u, INFO))
    c, u = _both(results, name, "rms_roll_deg")
    rows.append(Row(name, "RMS roll, worst run [deg]", "-", c, u, INFO))
    c, u = _both(results, name, "rms_pitch_deg")
    rows.append(Row(name, "RMS pitch, worst run [deg]", "-", c, u, INFO))
    c, u = _both(results, name, "oscillating_legs", sum)
    rows.append(Row(name, "legs oscillating between saturation limits, all runs [-]", "-",
                    c, u, _verdict(None if c is None else c == 0)))
    c, u = _both(results, name, "fell", sum)
    rows.append(Row(name, "falls, all runs [-]", "0", c, u, INFO))
    c, u = _both(results, name, "shank_load_time_frac")
    rows.append(Row(name, "time a tibia/femur (not a foot) carries > 1 N, worst run [-]", "-",
                    c, u, INFO, "load the foot sensors cannot see"))
    c, u = _both(results, name, "max_abs_yaw_deg")
    rows.append(Row(name, "heading drift max |yaw|, worst run [deg]", "(no yaw commanded)", c, u,
                    INFO))
    c, u = _both(results, name, "off_platform", sum)
    if (c or 0) + (u or 0) > 0:
        rows.append(Row(name, "runs that left the platform [-]", "0", c, u, INFO,
                        "no yaw correction (§7.3.2); excluded from the criterion"))
    return rows


def is_default_loop(r: ScenarioResult) -> bool:
    """True for runs on the default servo loop: fixed, at the default period (the comparison
    uses only those)."""
    period = r.options.get("control_period_s", DEFAULT_CONTROL_PERIOD_S)
    return (abs(period - DEFAULT_CONTROL_PERIOD_S) < 1e-12
            and r.options.get("servo_loop", "fixed") == "fixed")


def loop_name(r: ScenarioResult) -> str:
    """The servo loop of a run in words: "10 ms", "2 ms" or "hexapod_ros"."""
    if r.options.get("servo_loop", "fixed") == "hexapod_ros":
        return "hexapod_ros"
    return f"{1e3 * r.options.get('control_period_s', DEFAULT_CONTROL_PERIOD_S):g} ms"


def _base_variant(variant: str) -> str:
    """The variant label without its servo-loop suffix (see runner.variant_label)."""
    for suffix in (HEXAPOD_ROS_LABEL, PERIOD_LABEL_PREFIX):
        head, sep, _ = variant.rpartition(suffix)
        if sep:
            return head.rstrip("_")
    return variant


@dataclass(frozen=True)
class LoopRow:
    """One line of the servo-loop sensitivity table: a run's metric on the default servo loop
    and on ``loop`` (:func:`loop_name`)."""

    run: str
    metric: str
    loop: str
    default_loop: float | None
    this_loop: float


def loop_rate_rows(results: Sequence[ScenarioResult]) -> list[LoopRow]:
    """Sensitivity to the servo loop (§6.1.4.2: the standing loop ran at up to 500 Hz, the
    walking loop at 15-20 ms and slower): each run on a non-default loop next to the same
    scenario, variant and mode on the default one."""
    rows = []
    fast = [r for r in results if not is_default_loop(r)]
    for r in sorted(fast, key=lambda r: (r.name, r.variant, r.mode)):
        base_variant = _base_variant(r.variant)
        ref = next((b for b in results if b.name == r.name and b.mode == r.mode
                    and is_default_loop(b) and b.variant == base_variant), None)
        for key, label in (("ss_true_contact_frac_min", "each foot's touching fraction, worst [-]"),
                           ("ss_max_abs_roll_deg", "steady |roll| [deg]"),
                           ("ss_max_abs_pitch_deg", "steady |pitch| [deg]"),
                           ("rise_time_median_s", "rise time median [s]"),
                           ("sse_max_abs_mm", "steady-state error, largest |.| [mm]"),
                           ("overshoot_max_pct", "overshoot, largest [%]"),
                           ("walk_max_abs_roll_deg", "max |roll| [deg]"),
                           ("walk_max_abs_pitch_deg", "max |pitch| [deg]"),
                           ("oscillating_legs", "legs oscillating between limits [-]"),
                           ("loop_period_median_ms", "main-loop period, median [ms]"),
                           ("loop_period_p90_ms", "main-loop period, 90th percentile [ms]")):
            if key.startswith("walk_") and "walking_time_s" in r.metrics:
                key = key.removeprefix("walk_")
            if key in r.metrics:
                rows.append(LoopRow(f"{r.label} ({r.mode})", label, loop_name(r),
                                    None if ref is None else ref.metrics.get(key),
                                    r.metrics[key]))
    return rows


def comparison_rows(results: Sequence[ScenarioResult]) -> list[Row]:
    """The sim-vs-dissertation rows for whatever scenarios ``results`` contain (runs at the
    default servo-loop period only; see :func:`loop_rate_rows` for the others)."""
    results = [r for r in results if is_default_loop(r)]
    rows: list[Row] = []
    rows += _step_rows(results, "height_step", "height", 0.9, 2.0,
                       {"roll": 0.6, "pitch": 0.6}, "§6.3.1.1")
    rows += _step_rows(results, "roll_step", "roll", 0.5, 0.3,
                       {"pitch": 0.3, "height": math.inf}, "§6.3.1.2")
    rows += _step_rows(results, "pitch_step", "pitch", 0.5, 0.3,
                       {"roll": 0.5, "height": math.inf}, "§6.3.1.2")
    if _runs(results, "rocks_height_step", "compensated"):
        c, u = _both(results, "rocks_height_step", "est_sse_max_abs_mm")
        rows.append(Row("rocks_height_step", "steady-state error of the estimate, largest |.| "
                        "[mm]", "~2 (§6.3.2.2)", c, u, _verdict(None if c is None else c <= 2.0),
                        "criterion: <= 2 mm"))
        for key, label, ref in (("sse_max_abs_mm", "steady-state error (ground truth) [mm]", "-"),
                                ("rise_time_median_s", "rise time median [s]", "as flat (~0.9)"),
                                ("cross_roll_max_deg", "roll disturbance max [deg]", "< 1"),
                                ("cross_pitch_max_deg", "pitch disturbance max [deg]", "< 0.4")):
            c, u = _both(results, "rocks_height_step", key)
            rows.append(Row("rocks_height_step", label, ref, c, u, INFO))
    rows += _rocks_rows(results)
    rows += _board_rows(results)
    rows += _walk_rows(results, "walk_flat",
                       {"roll": "1.4 (unc. 1.8)", "pitch": "1.5 (unc. 1.4)"}, criterion=False)
    rows += _walk_rows(results, "walk_table_e1",
                       {"roll": "6.0 (unc. 8.4)", "pitch": "6.4 (unc. 8.9)",
                        "within": "mostly"}, criterion=True)
    rows += _walk_rows(results, "walk_random_blocks", {"roll": "-", "pitch": "-"},
                       criterion=False)
    return rows


def rows_markdown(rows: Sequence[Row]) -> str:
    """The comparison table in Markdown."""
    from hexapod_gym.scenarios.output import fmt, markdown_table

    body = [[r.scenario, r.metric, r.dissertation, fmt(r.compensated), fmt(r.uncompensated),
             r.verdict, r.note] for r in rows]
    return markdown_table(["scenario", "metric", "dissertation", "sim compensated",
                           "sim uncompensated", "pass/fail", "note"], body)
