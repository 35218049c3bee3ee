"""Statistics of the evaluation: paired differences, bootstrap confidence intervals, the IQM.

A claim that one policy holds the body flatter than another rests on per-terrain *paired*
differences (the same field, start and seed under both policies), their mean with a 95 %
percentile-bootstrap confidence interval (:func:`scipy.stats.bootstrap`), and, across training
seeds, the interquartile mean (the aggregate rliable recommends: robust to one bad seed, less
noisy than the median; :func:`scipy.stats.trim_mean`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as scipy_stats

#: Bootstrap resamples (the percentile interval's Monte Carlo error is well below 1 % of it).
N_RESAMPLES = 10_000
#: Fewest values whose bootstrap interval the reports state. With n values the percentile
#: bootstrap has only C(2n - 1, n) distinct resamples (3 at n = 2: the interval is the two
#: values themselves), and it is too narrow for its level (a seeded Monte Carlo of normal
#: samples measures its coverage per n: docs/results.md, "Benchmark"). Below 5 such an
#: interval says little more than the values do, so it is reported as not meaningful and
#: no goal is judged on it.
MIN_INTERVAL_N = 5


@dataclass(frozen=True)
class Estimate:
    """A mean with its confidence interval ``[low, high]`` at ``confidence`` over ``n`` values."""

    mean: float
    low: float
    high: float
    n: int
    confidence: float = 0.95

    @property
    def below_zero(self) -> bool:
        """The whole interval is below 0 (a significant reduction)."""
        return self.high < 0

    @property
    def interval_meaningful(self) -> bool:
        """Enough values (:data:`MIN_INTERVAL_N`) for the interval to mean what it says."""
        return self.n >= MIN_INTERVAL_N

    def percent(self) -> str:
        """'-12.3 % [-18.0, -6.1]' for relative changes."""
        return f"{100 * self.mean:+.1f} % [{100 * self.low:+.1f}, {100 * self.high:+.1f}]"

    def percent_cell(self) -> str:
        """:meth:`percent` over at least :data:`MIN_INTERVAL_N` values; below that the mean
        and the count only: '-12.3 % (n = 2, no CI)'."""
        if self.interval_meaningful:
            return self.percent()
        return f"{100 * self.mean:+.1f} % (n = {self.n}, no CI)"


def bootstrap_mean(values: Sequence[float], confidence: float = 0.95,
                   n_resamples: int = N_RESAMPLES, seed: int = 0) -> Estimate:
    """Mean of ``values`` with a percentile-bootstrap interval (seeded: reproducible).

    Non-finite values are an error (a metric that could not be computed must not be averaged
    away silently); a single value gives an interval of zero width.
    """
    x = np.asarray(values, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"need a non-empty 1-D sequence of values, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"non-finite values in the sample: {x[~np.isfinite(x)]}")
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    m = float(x.mean())
    if x.size == 1:
        return Estimate(m, m, m, 1, confidence)
    # SciPy's percentile bootstrap on the seeded generator: the same resamples as this
    # module's own loop drew before it (rng.integers(0, n, (n_resamples, n))), the means then
    # equal to the last bit (summation order), and the interval np.percentile's.
    res = scipy_stats.bootstrap((x,), np.mean, n_resamples=n_resamples, method="percentile",
                                confidence_level=confidence, vectorized=True,
                                random_state=np.random.default_rng(seed))
    lo, hi = res.confidence_interval
    return Estimate(m, float(lo), float(hi), int(x.size), confidence)


def relative_paired_differences(policy: Sequence[float], baseline: Sequence[float]) -> np.ndarray:
    """policy / baseline - 1 per pair (the same terrain, start and seed)."""
    p, b = np.asarray(policy, dtype=float), np.asarray(baseline, dtype=float)
    if p.shape != b.shape:
        raise ValueError(f"paired samples differ in shape: {p.shape} vs {b.shape}")
    if np.any(b <= 0):
        raise ValueError("baseline values must be > 0 for relative differences")
    return p / b - 1.0


def iqm(values: Sequence[float]) -> float:
    """Interquartile mean: the mean of the middle 50 % (the lowest and highest
    ``floor(n / 4)`` values trimmed, :func:`scipy.stats.trim_mean` at 0.25; with fewer than 4
    values, the plain mean)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        raise ValueError("iqm of an empty sample")
    return float(scipy_stats.trim_mean(x, 0.25))
