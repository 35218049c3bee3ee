"""Terrain seed pools: the three disjoint pools of the evaluation protocol, and their text form.

A pool is a list of seeds of the seeded terrains (random block fields, rocks).

=================  ================  ==========================================================
pool               seeds             used for
=================  ================  ==========================================================
TRAIN_SEEDS        0-9999            training (the env's default pool under domain randomisation)
VALIDATION_SEEDS   10000-10099       model selection: EvalCallback, early stopping, tuning
TEST_SEEDS         20000-20999       reported results only (benchmark, ``hexapod-gym evaluate``)
=================  ================  ==========================================================

Nothing may choose a model, a hyperparameter or a gain on the test pool. The text form
(``"0-9999"``, ``"10000-10049,20000"``) is what command lines, rl_zoo3 ``env_kwargs`` and YAML
files carry.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

TRAIN_SEEDS = range(10_000)
VALIDATION_SEEDS = range(10_000, 10_100)
TEST_SEEDS = range(20_000, 21_000)
#: The pools by name.
POOLS = {"train": TRAIN_SEEDS, "validation": VALIDATION_SEEDS, "test": TEST_SEEDS}


def pool_of(seed: int) -> str | None:
    """The pool ``seed`` belongs to ("train", "validation", "test"), or None."""
    return next((name for name, pool in POOLS.items() if seed in pool), None)


def parse_seeds(spec: Any) -> list[int]:
    """The seeds of ``spec``: an int, an iterable of ints (a range), a string of comma-separated
    seeds and inclusive ranges ``A-B``, or the YAML form ``{range: [a, b]}`` (b excluded).

    Raises TypeError for a non-integer seed or an unknown form, ValueError naming the bad part
    for negative seeds, B < A, empty pools, repeats and unparsable text.
    """
    if isinstance(spec, bool):
        raise TypeError(f"terrain seeds must be integers, got {spec!r}")
    if isinstance(spec, int):
        seeds = [spec]
    elif isinstance(spec, str):
        seeds = []
        for part in spec.replace(" ", "").split(","):
            if not part:
                raise ValueError(f"empty entry in the seed list {spec!r}")
            lo, sep, hi = part.partition("-")
            try:
                a = int(lo)
                b = int(hi) if sep else a
            except ValueError:
                raise ValueError(f"{part!r} in {spec!r} is not a seed or a range A-B") from None
            if b < a:
                raise ValueError(f"range {part!r} in {spec!r} ends before it starts")
            seeds += list(range(a, b + 1))
    elif isinstance(spec, Mapping):
        if set(spec) != {"range"}:
            raise ValueError(f"a seed mapping must be {{range: [a, b]}}, got {dict(spec)!r}")
        seeds = list(range(*[int(v) for v in spec["range"]]))
    elif isinstance(spec, Iterable):
        seeds = []
        for s in spec:
            if isinstance(s, bool) or not hasattr(s, "__index__"):
                raise TypeError(f"terrain seeds must be integers, got {s!r}")
            seeds.append(int(s))
    else:
        raise TypeError(f"terrain seeds must be an int, a list, a range or a string like "
                         f"'0-9999', got {spec!r}")
    if not seeds:
        raise ValueError(f"the seed pool {spec!r} is empty")
    if min(seeds) < 0:
        raise ValueError(f"terrain seeds must be >= 0, got {min(seeds)} in {spec!r}")
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"the seed pool {spec!r} repeats a seed")
    return seeds


def format_seeds(seeds: Iterable[int]) -> str:
    """The text form of a pool (consecutive runs as inclusive ranges): [0, 1, 2, 5] -> "0-2,5"."""
    s = sorted(int(x) for x in seeds)
    parts, i = [], 0
    while i < len(s):
        j = i
        while j + 1 < len(s) and s[j + 1] == s[j] + 1:
            j += 1
        parts.append(str(s[i]) if i == j else f"{s[i]}-{s[j]}")
        i = j + 1
    return ",".join(parts)
