"""The dissertation's measured figures as an objective for plant identification (issue 29).

:data:`FIGURES` holds what the robot measured in the experiments of SPEC §4 (Tikam 2018,
§6.3 and §7.4): each figure's scenario, the simulated metric it is compared with (the metric
keys of :mod:`hexapod_gym.scenarios`), the measured value, how it was reported, a tolerance and
its source. :func:`simulated_figures` takes the same figures from simulated
:class:`~hexapod_gym.scenarios.result.ScenarioResult` runs (worst run, as the reproduction
report does), :func:`terms` scores each figure against its measurement in tolerances, and
:func:`distance` is the weighted objective over a named subset.

Kinds of figure:

* ``"target"`` - a value read off the dissertation (e.g. a rise time of ~0.9 s): the term is
  ``|sim - value| / tolerance``;
* ``"upper"`` - a bound the robot stayed under (e.g. steady-state error <= 2 mm, "no
  overshoot"): the term is ``max(0, sim - value) / tolerance``.

A term <= 1 means the simulated figure is within the measurement's tolerance. The tolerances
are our reading of how precisely each figure was reported: values read off plots get the
plot's resolution, single-run maxima the run-to-run spread of our own runs of the same
experiment (docs/reports/sim2sim), bounds a small margin. They are stated per figure
(``tolerance_source``).

:data:`HELD_OUT` names the figures kept out of the fit's objective and reported on after it:
the pitch step (the roll step's twin on the other axis) and the balance board (a disturbance
the fit never sees).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

__all__ = ["FIGURES", "FIT", "HELD_OUT", "Figure", "distance", "scenarios_of",
           "simulated_figures", "terms"]


@dataclass(frozen=True)
class Figure:
    """One measured figure.

    name: the figure's id; scenario, mode: the experiment and controller mode it comes from;
    metric: the simulated metric (a key of ``ScenarioResult.metrics``), aggregated over the
    runs by ``aggregate`` ("max" = the worst run, "min", "median"); kind: "target" or "upper";
    value: the measurement (unit in the name); tolerance: the term's unit; source: where the
    dissertation reports it; tolerance_source: why this tolerance.
    """

    name: str
    scenario: str
    mode: str
    metric: str
    aggregate: Literal["max", "min", "median"]
    kind: Literal["target", "upper"]
    value: float
    tolerance: float
    source: str
    tolerance_source: str

    def __post_init__(self) -> None:
        if self.kind not in ("target", "upper"):
            raise ValueError(f"{self.name}: kind must be 'target' or 'upper', got {self.kind!r}")
        if self.aggregate not in ("max", "min", "median"):
            raise ValueError(f"{self.name}: aggregate must be max, min or median")
        if not (self.tolerance > 0 and math.isfinite(self.tolerance)):
            raise ValueError(f"{self.name}: tolerance must be finite and > 0")

    def term(self, simulated: float) -> float:
        """The figure's objective term for a simulated value (in tolerances; inf for NaN)."""
        if not math.isfinite(simulated):
            return math.inf
        if self.kind == "target":
            return abs(simulated - self.value) / self.tolerance
        return max(0.0, simulated - self.value) / self.tolerance


_PLOT = "read off the dissertation's plot (its time / angle resolution)"
_BOUND = "a bound the robot stayed under; a margin of the same size"
_MAXIMA = ("single-run maxima: the spread of the maximum over our own runs of the same walk "
           "(docs/reports/sim2sim)")

#: The measured figures (SPEC §4; sections of Tikam 2018).
FIGURES: tuple[Figure, ...] = (
    # height step test (§6.3.1.1): rise ~0.9 s, no overshoot, steady-state <= 2 mm, roll/pitch
    # disturbed < 0.6 deg
    Figure("height_step_rise_s", "height_step", "compensated", "rise_time_median_s", "max",
           "target", 0.9, 0.15, "§6.3.1.1", _PLOT),
    Figure("height_step_overshoot_pct", "height_step", "compensated", "overshoot_max_pct",
           "max", "upper", 0.0, 5.0, "§6.3.1.1 (no overshoot)", "issue 29's goal: <= 5 %"),
    Figure("height_step_sse_mm", "height_step", "compensated", "sse_max_abs_mm", "max",
           "upper", 2.0, 1.0, "§6.3.1.1", _BOUND),
    Figure("height_step_cross_roll_deg", "height_step", "compensated", "cross_roll_max_deg",
           "max", "upper", 0.6, 0.3, "§6.3.1.1", _BOUND),
    Figure("height_step_cross_pitch_deg", "height_step", "compensated", "cross_pitch_max_deg",
           "max", "upper", 0.6, 0.3, "§6.3.1.1", _BOUND),
    # roll and pitch step tests (§6.3.1.2): rise ~0.5 s, little overshoot, steady-state
    # < 0.3 deg, cross-axis < 0.5 deg
    Figure("roll_step_rise_s", "roll_step", "compensated", "rise_time_median_s", "max",
           "target", 0.5, 0.1, "§6.3.1.2", _PLOT),
    Figure("roll_step_overshoot_pct", "roll_step", "compensated", "overshoot_max_pct", "max",
           "upper", 0.0, 5.0, "§6.3.1.2 (little overshoot)", "issue 29's goal: <= 5 %"),
    Figure("roll_step_sse_deg", "roll_step", "compensated", "sse_max_abs_deg", "max", "upper",
           0.3, 0.15, "§6.3.1.2", _BOUND),
    Figure("roll_step_cross_pitch_deg", "roll_step", "compensated", "cross_pitch_max_deg",
           "max", "upper", 0.5, 0.25, "§6.3.1.2", _BOUND),
    Figure("pitch_step_rise_s", "pitch_step", "compensated", "rise_time_median_s", "max",
           "target", 0.5, 0.1, "§6.3.1.2", _PLOT),
    Figure("pitch_step_overshoot_pct", "pitch_step", "compensated", "overshoot_max_pct",
           "max", "upper", 0.0, 5.0, "§6.3.1.2 (little overshoot)", "issue 29's goal: <= 5 %"),
    Figure("pitch_step_sse_deg", "pitch_step", "compensated", "sse_max_abs_deg", "max",
           "upper", 0.3, 0.15, "§6.3.1.2", _BOUND),
    Figure("pitch_step_cross_roll_deg", "pitch_step", "compensated", "cross_roll_max_deg",
           "max", "upper", 0.5, 0.25, "§6.3.1.2", _BOUND),
    # standing on rocks (§6.3.2.1): uncompensated roll 9.5 deg, pitch 1 deg; compensated 0.3 /
    # 0.06 deg
    Figure("rocks_uncompensated_roll_deg", "rocks", "uncompensated", "ss_max_abs_roll_deg",
           "max", "target", 9.5, 2.0, "§6.3.2.1",
           "our rock arrangements are not the dissertation's: the spread of the "
           "uncompensated roll over them"),
    Figure("rocks_compensated_roll_deg", "rocks", "compensated", "ss_max_abs_roll_deg", "max",
           "upper", 0.3, 0.3, "§6.3.2.1", _BOUND),
    Figure("rocks_compensated_pitch_deg", "rocks", "compensated", "ss_max_abs_pitch_deg",
           "max", "upper", 0.1, 0.2, "§6.3.2.1 (0.06)", _BOUND),
    # balance board (§6.3.3): body roll / pitch kept < 4 deg
    Figure("board_roll_deg", "balance_board", "compensated", "max_abs_roll_deg", "max",
           "upper", 4.0, 1.0, "§6.3.3", _BOUND),
    Figure("board_pitch_deg", "balance_board", "compensated", "max_abs_pitch_deg", "max",
           "upper", 4.0, 1.0, "§6.3.3", _BOUND),
    # walking on the flat (§7.4.1): max roll / pitch 1.8 / 1.4 uncompensated, 1.4 / 1.5
    # compensated
    Figure("walk_flat_roll_deg", "walk_flat", "compensated", "max_abs_roll_deg", "max",
           "target", 1.4, 0.4, "§7.4.1", _PLOT),
    Figure("walk_flat_pitch_deg", "walk_flat", "compensated", "max_abs_pitch_deg", "max",
           "target", 1.5, 0.4, "§7.4.1", _PLOT),
    Figure("walk_flat_uncompensated_roll_deg", "walk_flat", "uncompensated", "max_abs_roll_deg",
           "max", "target", 1.8, 0.4, "§7.4.1", _PLOT),
    Figure("walk_flat_uncompensated_pitch_deg", "walk_flat", "uncompensated",
           "max_abs_pitch_deg", "max", "target", 1.4, 0.4, "§7.4.1", _PLOT),
    # the Table E.1 field (§7.4.2): max roll / pitch 8.4 / 8.9 uncompensated, 6.0 / 6.4
    # compensated
    Figure("table_e1_roll_deg", "walk_table_e1", "compensated", "max_abs_roll_deg", "max",
           "target", 6.0, 1.5, "§7.4.2", _MAXIMA),
    Figure("table_e1_pitch_deg", "walk_table_e1", "compensated", "max_abs_pitch_deg", "max",
           "target", 6.4, 1.5, "§7.4.2", _MAXIMA),
    Figure("table_e1_uncompensated_roll_deg", "walk_table_e1", "uncompensated",
           "max_abs_roll_deg", "max", "target", 8.4, 1.5, "§7.4.2", _MAXIMA),
    Figure("table_e1_uncompensated_pitch_deg", "walk_table_e1", "uncompensated",
           "max_abs_pitch_deg", "max", "target", 8.9, 1.5, "§7.4.2", _MAXIMA),
)

_BY_NAME = {f.name: f for f in FIGURES}
#: Kept out of the objective, reported after the fit: the pitch step and the balance board.
HELD_OUT: tuple[str, ...] = tuple(f.name for f in FIGURES
                                  if f.scenario in ("pitch_step", "balance_board"))
#: The objective's figures: all others.
FIT: tuple[str, ...] = tuple(f.name for f in FIGURES if f.name not in HELD_OUT)


def _figures(names: Iterable[str] | None,
             table: Sequence[Figure] | None = None) -> list[Figure]:
    """The figures ``names`` (default all) of ``table`` (default :data:`FIGURES`)."""
    table = FIGURES if table is None else tuple(table)
    if names is None:
        return list(table)
    by_name = _BY_NAME if table is FIGURES else {f.name: f for f in table}
    out = []
    for n in names:
        if n not in by_name:
            raise ValueError(f"unknown figure {n!r}; the figures: {', '.join(by_name)}")
        out.append(by_name[n])
    return out


def scenarios_of(names: Iterable[str] | None = None) -> dict[str, set[str]]:
    """The scenarios and modes the figures ``names`` (default all) need: {scenario: modes}."""
    out: dict[str, set[str]] = {}
    for f in _figures(names):
        out.setdefault(f.scenario, set()).add(f.mode)
    return out


def simulated_figures(results: Sequence[Any], names: Iterable[str] | None = None
                      ) -> dict[str, float]:
    """The figures ``names`` (default all) from simulated runs (objects with ``name``,
    ``mode`` and ``metrics``, e.g. ScenarioResult): each figure's metric over the runs of its
    scenario and mode, aggregated by its ``aggregate``. NaN where no run of the scenario and
    mode is there, or none has the metric."""
    out: dict[str, float] = {}
    for f in _figures(names):
        vals = [float(r.metrics[f.metric]) for r in results
                if r.name == f.scenario and r.mode == f.mode and f.metric in r.metrics]
        vals = [v for v in vals if math.isfinite(v)]
        if not vals:
            out[f.name] = math.nan
        elif f.aggregate == "max":
            out[f.name] = max(vals)
        elif f.aggregate == "min":
            out[f.name] = min(vals)
        else:
            s = sorted(vals)
            m = len(s) // 2
            out[f.name] = s[m] if len(s) % 2 else 0.5 * (s[m - 1] + s[m])
    return out


def terms(simulated: dict[str, float], names: Iterable[str] | None = None,
          figures: Sequence[Figure] | None = None) -> dict[str, float]:
    """Each figure's term (in tolerances, <= 1: within the measurement's tolerance) for
    simulated values ``simulated`` (:func:`simulated_figures`); KeyError for a figure that is
    not in ``simulated``. figures: the measured figures (default the dissertation's,
    :data:`FIGURES`; a robot's: :mod:`~hexapod_gym.identification.record_objective`)."""
    return {f.name: f.term(simulated[f.name]) for f in _figures(names, figures)}


def distance(simulated: dict[str, float], names: Iterable[str] | None = FIT,
             weights: dict[str, float] | None = None,
             figures: Sequence[Figure] | None = None) -> float:
    """The objective: the weighted root mean square of the figures' terms over ``names``
    (default :data:`FIT`; None: all of ``figures``), weights 1 unless ``weights`` says
    otherwise; inf when a figure is missing from the simulation (a run that fell over or never
    ran). figures: as for :func:`terms`."""
    t = terms(simulated, names, figures)
    w = weights or {}
    bad = sorted(set(w) - set(t))
    if bad:
        raise ValueError(f"weights for figures not in the objective: {bad}")
    num = den = 0.0
    for name, v in t.items():
        wi = float(w.get(name, 1.0))
        if wi < 0 or not math.isfinite(wi):
            raise ValueError(f"weight of {name} must be finite and >= 0, got {wi}")
        num += wi * v * v
        den += wi
    if den == 0:
        raise ValueError("the objective's weights sum to 0")
    return math.sqrt(num / den)
