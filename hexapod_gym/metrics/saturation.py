"""Saturation history of the leg force controllers and "a leg oscillating between its
saturation limits" (issue 3), numpy only.

Which limit
-----------
The leg force controllers clip the foot z adjustment: standing, Δz itself to [-0.05, +0.05] m
(§6.1.4.1); walking, the reference z_r to nominal + [-0.02, +0.08] m (§7.3.2). In both the
controller output before the clip is Δp and after it Δz (:class:`ControllerDiagnostics`
``delta_p_m`` / ``delta_z_m``), so a saturated leg sits at its

* upper limit (+1, foot retracted as far as allowed) when Δp > Δz, and at its
* lower limit (-1, foot pushed down as far as allowed) when Δp < Δz.

Oscillation between the limits
------------------------------
Per leg, the saturated samples are compressed into *episodes* (runs of the same limit; samples
off the limits in between do not end an episode, a saturation at the *other* limit does). An
*alternation* is the start of an episode at the opposite limit of the previous one. A leg is
**oscillating between its saturation limits** when more than ``max_alternations`` (3)
alternations fall within some window of ``window_s`` (2.0 s), i.e. at least
upper-lower-upper-lower-upper (or the mirror) inside 2 s.

Why these numbers: a walking leg may legitimately meet the upper limit near the top of its
swing and the lower limit in a dip during stance, once each per gait cycle (1.6 s at full
speed, §7.4.2: phases change every 0.8 s), which gives at most 2-3 alternations in 2 s. Four
or more in 2 s is faster than the gait can explain, and on a standing robot any alternation is
already suspicious (the per-leg window maximum is reported for that reason).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from hexapod_gym.robot import geometry

#: Default window [s] and the alternation count it may hold without being an oscillation.
DEFAULT_WINDOW_S = 2.0
DEFAULT_MAX_ALTERNATIONS = 3


def saturation_sides(
    delta_z_m: np.ndarray, delta_p_m: np.ndarray, saturated: np.ndarray
) -> np.ndarray:
    """(T, 6) int8: +1 at the upper limit, -1 at the lower limit, 0 inside the limits.

    delta_z_m, delta_p_m: (T, 6) adjustment after / before the clip [m]; saturated: (T, 6) bool.
    """
    dz = np.asarray(delta_z_m, dtype=float)
    dp = np.asarray(delta_p_m, dtype=float)
    sat = np.asarray(saturated, dtype=bool)
    if not (dz.shape == dp.shape == sat.shape) or dz.ndim != 2:
        raise ValueError(
            f"delta_z_m, delta_p_m, saturated must be (T, 6) alike, got {dz.shape}, "
            f"{dp.shape}, {sat.shape}"
        )
    side = np.sign(dp - dz).astype(np.int8)
    return np.where(sat, side, 0).astype(np.int8)


@dataclass(frozen=True)
class LegOscillation:
    """Saturation statistics of one leg over a run.

    leg, leg_name: index and name (RR..LF, :mod:`hexapod_gym.robot.geometry`).
    saturated_fraction: fraction of samples at either limit; upper/lower_fraction per limit.
    episodes: number of saturation episodes; alternations: episodes starting at the opposite
        limit of the previous one.
    max_alternations_in_window: most alternations inside any ``window_s`` window.
    oscillating: max_alternations_in_window > max_alternations (see the module docstring).
    first_oscillation_s: end time of the first window that qualified [s] (nan if none).
    """

    leg: int
    leg_name: str
    saturated_fraction: float
    upper_fraction: float
    lower_fraction: float
    episodes: int
    alternations: int
    max_alternations_in_window: int
    oscillating: bool
    first_oscillation_s: float

    def as_dict(self) -> dict:
        return asdict(self)


def _alternation_times(t: np.ndarray, side: np.ndarray) -> tuple[int, np.ndarray]:
    """Number of episodes and the start times of alternating episodes for one leg."""
    idx = np.flatnonzero(side != 0)
    if idx.size == 0:
        return 0, np.empty(0)
    s = side[idx]
    change = np.flatnonzero(s[1:] != s[:-1]) + 1  # positions in idx where the limit flips
    # Episodes: the first saturated sample plus each flip (gaps at 0 do not split an episode).
    episodes = 1 + change.size
    return episodes, t[idx[change]]


def _max_in_window(times: np.ndarray, window_s: float) -> int:
    """Most of the sorted event ``times`` [s] inside any window of length ``window_s``."""
    if times.size == 0:
        return 0
    j = np.searchsorted(times, times - window_s, side="left")
    return int((np.arange(times.size) - j + 1).max())


def detect_oscillation(
    t_s: np.ndarray,
    sides: np.ndarray,
    window_s: float = DEFAULT_WINDOW_S,
    max_alternations: int = DEFAULT_MAX_ALTERNATIONS,
) -> list[LegOscillation]:
    """Per-leg saturation statistics and the oscillation verdict (module docstring).

    t_s: (T,) sample times [s]; sides: (T, 6) from :func:`saturation_sides`.
    """
    t = np.asarray(t_s, dtype=float)
    sd = np.asarray(sides)
    if sd.ndim != 2 or sd.shape[0] != t.shape[0]:
        raise ValueError(f"sides must be (T, n_legs) with T = len(t_s), got {sd.shape}")
    if not (window_s > 0):
        raise ValueError(f"window_s must be > 0, got {window_s}")
    if max_alternations < 0:
        raise ValueError(f"max_alternations must be >= 0, got {max_alternations}")
    out = []
    n = max(1, t.size)
    for leg in range(sd.shape[1]):
        side = sd[:, leg]
        episodes, alt = _alternation_times(t, side)
        count = _max_in_window(alt, window_s)
        first = float("nan")
        if count > max_alternations:
            j = np.searchsorted(alt, alt - window_s, side="left")
            over = np.flatnonzero(np.arange(alt.size) - j + 1 > max_alternations)
            first = float(alt[over[0]])
        name = geometry.LEG_NAMES[leg] if leg < len(geometry.LEG_NAMES) else str(leg)
        out.append(LegOscillation(
            leg=leg,
            leg_name=name,
            saturated_fraction=float(np.count_nonzero(side) / n),
            upper_fraction=float(np.count_nonzero(side > 0) / n),
            lower_fraction=float(np.count_nonzero(side < 0) / n),
            episodes=int(episodes),
            alternations=int(alt.size),
            max_alternations_in_window=count,
            oscillating=count > max_alternations,
            first_oscillation_s=first,
        ))
    return out
