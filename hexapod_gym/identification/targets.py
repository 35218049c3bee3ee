"""Several kinds of a robot's measurements as one objective of the plant search (issue 29).

A see-saw record (:mod:`~hexapod_gym.identification.record_objective`) and a walking log
(:mod:`~hexapod_gym.identification.log_objective`) see different parts of the plant: the
see-saw holds static loads and steps the force a few millimetres, which separates the
compliance law from the servos' setpoint lag; the walk moves every joint through its cycle
under load, which sees the command latency and the walk's tilt but lets a softer compliance
slope and a slower setpoint lag trade against each other
(docs/reports/identify_plant/logs/log_identification.md). :class:`JointTargets` fits both at
once: its figures are the parts' figures side by side (their names do not overlap), and each
trial runs every part's experiment on its plant.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from hexapod_gym.identification.figures import Figure

__all__ = ["JointTargets", "joint"]


@dataclass(frozen=True)
class JointTargets:
    """The targets ``parts`` (each with ``figures``, ``simulate``, ``describe`` and
    ``force_loop_knobs_refused``) fitted together. ValueError for fewer than two parts or
    parts whose figure names overlap."""

    parts: tuple[Any, ...]

    def __post_init__(self) -> None:
        if len(self.parts) < 2:
            raise ValueError("JointTargets needs two or more targets; use the one alone")
        names = [n for p in self.parts for n in (f.name for f in p.figures)]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"the targets share figures {dup}: fit them one at a time")

    @property
    def figures(self) -> tuple[Figure, ...]:
        return tuple(f for p in self.parts for f in p.figures)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.figures)

    @property
    def sources(self) -> tuple[str, ...]:
        return tuple(s for p in self.parts for s in p.sources)

    @property
    def force_loop_knobs_refused(self) -> str | None:
        """Why the search refuses the force-loop knobs: the first part's reason, if any."""
        return next((p.force_loop_knobs_refused for p in self.parts
                     if p.force_loop_knobs_refused), None)

    def simulate(self, plant: dict[str, Any], engine: str = "pybullet",
                 seed: int = 0) -> dict[str, float]:
        """Every part's figures of ``plant``."""
        out: dict[str, float] = {}
        for p in self.parts:
            out.update(p.simulate(plant, engine, seed))
        return out

    def describe(self) -> dict[str, Any]:
        """What the study stores to refuse resuming on other measurements (JSON-able)."""
        return {"parts": [p.describe() for p in self.parts]}


def joint(parts: Sequence[Any]) -> Any:
    """The one target of ``parts``, or their :class:`JointTargets`."""
    return parts[0] if len(parts) == 1 else JointTargets(tuple(parts))
