"""A robot's own see-saw records as the plant search's objective (issue 29).

The dissertation's figures (:mod:`hexapod_gym.identification.figures`) are one source of
measured figures; a robot is another. ``hexapod-gym identify --backend real --record id.npz``
runs the tripod see-saw of :mod:`hexapod_gym.identification.protocol` on the robot (a rollout:
pre-flight, stand-up, watchdog, sit-down) and saves its record. :func:`record_targets` turns
one or more such records into :class:`~hexapod_gym.identification.figures.Figure` targets -
the features :func:`hexapod_gym.identification.fit.extract_features` reads off the record
(:data:`FEATURES`) - and :meth:`RecordTargets.simulate` runs the same see-saw (same offsets,
holds and control period) on a candidate plant, so ``hexapod-gym identify-plant --record
id.npz`` searches the plants whose simulated see-saw gives the robot's features, with the
same study, report and consistent set as the search against the dissertation's figures.

What the see-saw can tell (the probe of the simulated factory servos, one knob at a time at a
range edge; its figures are in docs/results.md): the command latency (the force response's dead time,
to one control period), the setpoint lag (the time constant), the compliance law (stiffness,
fitted slope and the femur / tibia sag together: slope, margin, punch and torque limit). Slope
and torque limit enter the compliance law as their ratio, so the see-saw alone does not
separate them; viscous gear friction does not move any feature (the holds are static and the
steps small).
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hexapod_gym.identification import fit
from hexapod_gym.identification.figures import Figure
from hexapod_gym.identification.protocol import (
    IdentificationProtocol,
    IdentificationRecord,
    run_identification,
)

__all__ = ["FEATURES", "Feature", "RecordTargets", "record_features", "record_targets",
           "simulate_seesaw"]


@dataclass(frozen=True)
class Feature:
    """One see-saw feature: ``name`` (unit in it), ``read`` from the fitted features, and its
    tolerance: ``max(absolute, relative * |measured|)``, ``period_steps`` control periods
    added (a time resolved to the control period); ``why`` says where the tolerance comes
    from."""

    name: str
    read: Callable[[fit.PlantFeatures], float]
    absolute: float
    relative: float
    why: str
    period_steps: float = 0.0

    def tolerance(self, measured: float, period_s: float) -> float:
        return max(self.absolute, self.relative * abs(measured)) + self.period_steps * period_s


#: The see-saw's features as figures, each with its tolerance and why. Which plant knob moves
#: which feature (the probe of the simulated factory servos, one knob at a time): the module
#: docstring; the probe's figures: docs/results.md, "Reproducing the dissertation".
FEATURES: tuple[Feature, ...] = (
    Feature("seesaw_stiffness_n_per_m", lambda f: f.tripod_stiffness_n_per_m, 0.0, 0.05,
            "5 %: the line fit's spread over the holds (and the sensors' noise)"),
    Feature("seesaw_compliance_slope_ticks", lambda f: f.compliance.compliance_slope_ticks, 1.0,
            0.10, "10 %: the compliance fit's residual over the held torques"),
    Feature("seesaw_femur_sag_ticks", lambda f: f.mean_abs_sag_ticks(1), 0.5, 0.0,
            "half a tick: present positions are whole ticks"),
    Feature("seesaw_tibia_sag_ticks", lambda f: f.mean_abs_sag_ticks(2), 0.5, 0.0,
            "half a tick: present positions are whole ticks"),
    Feature("seesaw_dead_time_s", lambda f: f.dead_time_s, 0.0, 0.0,
            "one control period: the dead time is resolved to the tick", period_steps=1.0),
    Feature("seesaw_tau_s", lambda f: f.tau_s, 0.002, 0.15,
            "15 % (2 ms at least): the first-order fit on a few ticks of rise"),
)


def record_features(rec: IdentificationRecord) -> dict[str, float]:
    """:data:`FEATURES` of one record (ValueError where the record cannot be fitted, e.g. a
    see-saw that unloaded a tripod at every hold)."""
    features = fit.extract_features(rec)
    return {f.name: float(f.read(features)) for f in FEATURES}


def simulate_seesaw(plant: dict[str, Any], protocol: IdentificationProtocol, period_s: float,
                    engine: str = "pybullet", seed: int = 0) -> dict[str, float]:
    """:data:`FEATURES` of the see-saw ``protocol`` at ``period_s`` on the simulated ``plant``
    (SimConfig overrides, ``a__b`` nested; the rest nominal, sensors with their noise) in
    ``engine``. NaN features where the simulated record cannot be fitted."""
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.backends.engines import make_sim_backend
    from hexapod_gym.episode.experiments import apply_plant
    from hexapod_gym.terrain.base import FlatTerrain

    cfg = apply_plant(SimConfig(control_period_s=period_s), plant)
    with make_sim_backend(engine, cfg, FlatTerrain(), seed) as backend:
        rec = run_identification(backend, protocol)
    try:
        return record_features(rec)
    except ValueError:
        return {f.name: math.nan for f in FEATURES}


@dataclass(frozen=True)
class RecordTargets:
    """The search's objective from see-saw records: ``figures`` (one target per feature, the
    mean over the records), the records' ``protocol`` and control period ``period_s`` (every
    trial runs the same see-saw), their ``sources`` (labels, for the report)."""

    figures: tuple[Figure, ...]
    protocol: IdentificationProtocol
    period_s: float
    sources: tuple[str, ...]
    #: Why the search refuses the force-loop knobs with these targets.
    force_loop_knobs_refused = "the see-saw records (--record) run no force controller"

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.figures)

    def simulate(self, plant: dict[str, Any], engine: str = "pybullet",
                 seed: int = 0) -> dict[str, float]:
        """The figures of ``plant``: its simulated see-saw's features."""
        sim = simulate_seesaw(plant, self.protocol, self.period_s, engine, seed)
        return {n: sim[n] for n in self.names}

    def describe(self) -> dict[str, Any]:
        """What the study stores to refuse resuming on other records (JSON-able)."""
        import dataclasses

        return {"values": {f.name: f.value for f in self.figures},
                "protocol": {k: list(v) if isinstance(v, tuple) else v
                             for k, v in dataclasses.asdict(self.protocol).items()},
                "period_s": self.period_s}


def _load(path) -> IdentificationRecord:
    if not Path(path).is_file():
        raise FileNotFoundError(f"no see-saw record {path} (hexapod-gym identify --record)")
    return IdentificationRecord.load(path)


def record_targets(records: Sequence[IdentificationRecord | str | os.PathLike]
                   ) -> RecordTargets:
    """The objective of one or more see-saw records (records, or ``.npz`` paths written by
    ``hexapod-gym identify --record``). The records must share their protocol and control
    period; ValueError naming the one that does not, or a record that cannot be fitted."""
    recs = [r if isinstance(r, IdentificationRecord) else _load(r) for r in records]
    if not recs:
        raise ValueError("record_targets needs at least one see-saw record")
    first = recs[0]
    for i, r in enumerate(recs[1:], 1):
        if r.protocol != first.protocol or abs(r.control_period_s - first.control_period_s) > 1e-12:
            raise ValueError(f"record {i} ({r.source}) has another protocol or control period "
                             f"({r.protocol}, {r.control_period_s} s) than record 0 "
                             f"({first.protocol}, {first.control_period_s} s)")
    values: dict[str, list[float]] = {f.name: [] for f in FEATURES}
    for i, r in enumerate(recs):
        try:
            feats = record_features(r)
        except ValueError as exc:
            raise ValueError(f"record {i} ({r.source}) cannot be fitted: {exc}") from None
        for k, v in feats.items():
            values[k].append(v)
    figures = []
    for f in FEATURES:
        v = float(np.mean(values[f.name]))
        figures.append(Figure(f.name, "seesaw", "standing", f.name, "median", "target", v,
                              f.tolerance(v, first.control_period_s),
                              f"see-saw record(s) ({len(recs)})", f.why))
    return RecordTargets(tuple(figures), first.protocol, float(first.control_period_s),
                         tuple(r.source for r in recs))
