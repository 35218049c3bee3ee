"""Ground truth about *where* the robot touches the terrain (sim only, PyBullet).

The foot force sensors (§4.3.2.3) see only what the six feet carry. On the block field a leg
can also come to rest on a block edge with its tibia (shank) or the femur, which carries
weight that no sensor measures and that the force controllers cannot act on. :class:`LegContactProbe`
splits the vertical contact load of the robot per control period into feet, other leg links
and the body, so that the scenarios can report how often that happens.
"""

from __future__ import annotations

import numpy as np
import pybullet as p

from hexapod_gym.backends.sim import SimBackend

#: A link "carries load" above this vertical contact force [N].
LOAD_THRESHOLD_N = 1.0


class LegContactProbe:
    """Vertical contact load on the feet, on the other leg links and on the body [N]."""

    def __init__(self, backend: SimBackend) -> None:
        self._client = backend.client_id
        self._robot = backend.robot_id
        names = [p.getJointInfo(self._robot, i, physicsClientId=self._client)[12].decode()
                 for i in range(p.getNumJoints(self._robot, physicsClientId=self._client))]
        self.foot_links = frozenset(i for i, n in enumerate(names) if n.endswith("_foot"))
        if len(self.foot_links) != 6:
            raise RuntimeError(f"expected six *_foot links in the robot, found {names}")

    def loads_n(self) -> tuple[float, float, float]:
        """(feet, other leg links, body) vertical contact force on the robot [N] now."""
        feet = legs = body = 0.0
        for cp in p.getContactPoints(bodyA=self._robot, physicsClientId=self._client):
            fz = cp[9] * cp[7][2]  # normal force along the normal on B (towards A), z part
            link = cp[3]
            if link in self.foot_links:
                feet += fz
            elif link == -1:
                body += fz
            else:
                legs += fz
        return feet, legs, body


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
