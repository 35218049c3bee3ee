"""Ground truth about *where* the robot touches the terrain (sim only).

The foot force sensors (§4.3.2.3) see only what the six feet carry. On the block field a leg
can also come to rest on a block edge with its tibia (shank) or the femur, which carries
weight that no sensor measures and that the force controllers cannot act on. :class:`LegContactProbe`
splits the vertical contact load of the robot per control period into feet, other leg links
and the body (:meth:`~hexapod_gym.backends.base.GroundTruth.leg_contact_loads_n`), so that the
scenarios can report how often that happens.
"""

from __future__ import annotations

import numpy as np

from hexapod_gym.backends.base import GroundTruth

#: A link "carries load" above this vertical contact force [N].
LOAD_THRESHOLD_N = 1.0


class LegContactProbe:
    """Vertical contact load on the feet, on the other leg links and on the body [N]."""

    def __init__(self, backend: GroundTruth) -> None:
        if not isinstance(backend, GroundTruth):
            raise TypeError(f"LegContactProbe needs a simulator backend (GroundTruth), got "
                            f"{type(backend).__name__}")
        self._loads = backend.leg_contact_loads_n

    def loads_n(self) -> tuple[float, float, float]:
        """(feet, other leg links, body) vertical contact force on the robot [N] now."""
        return self._loads()


def shank_metrics(feet_n: np.ndarray, legs_n: np.ndarray) -> dict[str, float]:
    """Share of the vertical support carried by leg links other than the feet, and the
    fraction of samples in which they carry more than :data:`LOAD_THRESHOLD_N`."""
    feet = np.asarray(feet_n, dtype=float)
    legs = np.asarray(legs_n, dtype=float)
    total = feet.sum() + legs.sum()
    return {
        "shank_load_share": float(legs.sum() / total) if total > 0 else 0.0,
        "shank_load_time_frac": float(np.mean(legs > LOAD_THRESHOLD_N)) if legs.size else 0.0,
        "shank_load_max_n": float(legs.max()) if legs.size else 0.0,
    }
