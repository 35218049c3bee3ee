"""Model selection on the validation pool: which checkpoint of each training seed is kept, and
which seed a shipped name loads (issue 32).

The rule, fixed before any test-pool run (pair 7,
docs/reports/training_pilots/README.md) and applied by hand to pairs 7 and 8 since: of a seed's
candidates (its EvalCallback ``best`` and its ``final`` model), keep the one with the lower
*selection score*, the mean of the paired relative changes of RMS roll and RMS pitch against
the best classical reference of each group, over the random fields and Table E.1 of a
``hexapod-gym evaluate`` run on the validation pool (``--terrain-seeds 10000-10011
--allow-non-test-seeds``). The seed whose kept model scores lowest is the top seed.

The score reads ``evaluation.json``'s ``against_best`` section (written when ``evaluate`` got
``--reference``); a score is a fraction (-0.2 = 20 % lower tilt than the best reference).

    python -m hexapod_gym.benchmark.selection docs/reports/training_pilots/pair8/validation/evaluation.json \\
        --seed 0=p8_s0_best,p8_s0_final --seed 1=p8_s1_best,p8_s1_final --seed 2=p8_s2_best,p8_s2_final
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: The groups and metrics of the rule (pair 7's).
SELECTION_GROUPS: tuple[str, ...] = ("random_fields", "table_e1")
SELECTION_METRICS: tuple[str, ...] = ("rms_roll_deg", "rms_pitch_deg")


@dataclass(frozen=True)
class Kept:
    """One seed's choice: ``scores`` maps each candidate to its selection score (fraction)."""

    seed: str
    kept: str
    scores: dict[str, float]


def selection_score(evaluation: Mapping[str, Any], policy: str,
                    groups: Sequence[str] = SELECTION_GROUPS,
                    metrics: Sequence[str] = SELECTION_METRICS) -> float:
    """The mean relative change of ``metrics`` against the best reference over ``groups``
    (a fraction). Raises ValueError naming what the evaluation lacks: no ``against_best``
    (run without ``--reference``), the policy, a group, or a metric with too few runs."""
    against = evaluation.get("against_best")
    if not against:
        raise ValueError("the evaluation has no comparison against the best reference "
                         "(against_best): run hexapod-gym evaluate with --reference")
    if policy not in against:
        raise ValueError(f"policy {policy!r} is not in the evaluation; it has {sorted(against)}")
    values = []
    for group in groups:
        row = against[policy].get(group)
        if row is None:
            raise ValueError(f"group {group!r} is not in {policy!r}'s comparison; it has "
                             f"{sorted(against[policy])}")
        for metric in metrics:
            estimate = row.get("estimates", {}).get(metric)
            mean = None if estimate is None else estimate.get("mean")
            if mean is None or not math.isfinite(mean):
                raise ValueError(f"{policy!r} has no finite {metric} change on {group!r}")
            values.append(float(mean))
    return sum(values) / len(values)


def select(evaluation: Mapping[str, Any], candidates: Mapping[str, Sequence[str]],
           groups: Sequence[str] = SELECTION_GROUPS) -> list[Kept]:
    """Per seed (the keys of ``candidates``, in order), the candidate with the lowest selection
    score; a tie keeps the one listed first. Raises ValueError on a seed without candidates or
    a candidate listed twice."""
    seen: set[str] = set()
    kept = []
    for seed, names in candidates.items():
        if not names:
            raise ValueError(f"seed {seed!r} has no candidates")
        for name in names:
            if name in seen:
                raise ValueError(f"candidate {name!r} is listed more than once")
            seen.add(name)
        scores = {name: selection_score(evaluation, name, groups) for name in names}
        best = min(names, key=lambda n: scores[n])  # min keeps the first of equal scores
        kept.append(Kept(seed=str(seed), kept=best, scores=scores))
    return kept


def top_seed(kept: Sequence[Kept]) -> Kept:
    """The seed whose kept model scores lowest (the first of equal ones)."""
    if not kept:
        raise ValueError("no seeds to choose from")
    return min(kept, key=lambda k: k.scores[k.kept])


def markdown(kept: Sequence[Kept], groups: Sequence[str] = SELECTION_GROUPS) -> str:
    """The choice as a markdown table (scores in percent) and the top seed."""
    lines = [(f"Selection score: the mean RMS roll and pitch change against the best reference "
              f"over {', '.join(groups)}."), "",
             "| seed | candidates (score) | kept |", "|---|---|---|"]
    for k in kept:
        cells = ", ".join(f"{n} {100 * s:+.2f} %" for n, s in k.scores.items())
        lines.append(f"| {k.seed} | {cells} | {k.kept} |")
    top = top_seed(kept)
    lines += ["", f"Top seed: {top.seed} ({top.kept}, {100 * top.scores[top.kept]:+.2f} %)."]
    return "\n".join(lines)


def _seed_arg(text: str) -> tuple[str, list[str]]:
    seed, sep, names = text.partition("=")
    candidates = [n for n in names.split(",") if n]
    if not sep or not seed or not candidates:
        raise argparse.ArgumentTypeError(f"expected SEED=NAME[,NAME...], got {text!r}")
    return seed, candidates


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m hexapod_gym.benchmark.selection",
        description="Keep one checkpoint per training seed by the validation pool's selection "
                    "score (issue 32, pair 7's rule) and name the top seed.")
    ap.add_argument("evaluation", type=Path, help="evaluation.json of a validation-pool run")
    ap.add_argument("--seed", type=_seed_arg, action="append", required=True,
                    metavar="SEED=NAME[,NAME...]", help="a seed's candidates (policy names)")
    ap.add_argument("--groups", nargs="+", default=list(SELECTION_GROUPS),
                    help="the groups the score averages over (default: the rule's)")
    ap.add_argument("--json", type=Path, help="also write the choice here")
    args = ap.parse_args(argv)
    try:
        evaluation = json.loads(args.evaluation.read_text())
    except FileNotFoundError:
        ap.error(f"no evaluation file {args.evaluation}")
    candidates = dict(args.seed)
    if len(candidates) != len(args.seed):
        ap.error("a seed is given more than once")
    try:
        kept = select(evaluation, candidates, args.groups)
    except ValueError as exc:
        ap.error(str(exc))
    print(markdown(kept, args.groups))
    if args.json:
        top = top_seed(kept)
        args.json.write_text(json.dumps(
            {"groups": list(args.groups), "metrics": list(SELECTION_METRICS),
             "seeds": [{"seed": k.seed, "kept": k.kept, "scores": k.scores} for k in kept],
             "top_seed": top.seed}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
