"""The "operator" of the walking experiments (§7.3.2): gait commands over time.

§7.3.2: the robot was driven from a PS3 remote "to primarily make the robot walk forward and
backward at full speed"; "occasionally, very small sideward motions were required to ensure
that the robot did not walk off the edge of the test platform"; "no yawing motion or speed
modulation were induced". On the block field it walked from the flat platform across the field
and stopped on the far side, then back.

:class:`WalkingOperator` plays a list of segments - stand for a time, walk forward/backward at a
fixed speed for a time or until the body passes an x position - and optionally steers with a
small lateral velocity proportional to the drift from the start lane (the "very small sideward
motions"; bounded by ``max_lateral_m_s``). It reads the body position the way the operator saw
the robot (sim ground truth); no yaw command is ever given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexapod_gym.control.gait import GaitCommand


@dataclass(frozen=True)
class Stand:
    """Zero command for ``seconds`` [s] (the gait finishes its swing, then stands)."""

    seconds: float


@dataclass(frozen=True)
class Walk:
    """Walk at ``direction`` (+1 forward, -1 backward) x full speed.

    Ends after ``seconds`` [s] if given, or when the body x passes ``until_x_m`` [m] (world),
    or after ``timeout_s`` [s] in any case (counted in :attr:`WalkingOperator.timeouts`).
    """

    direction: int
    seconds: float | None = None
    until_x_m: float | None = None
    timeout_s: float = 60.0

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ValueError(f"direction must be +1 or -1, got {self.direction}")
        if (self.seconds is None) == (self.until_x_m is None):
            raise ValueError("give exactly one of seconds and until_x_m")


Segment = Stand | Walk


class WalkingOperator:
    """Segment player; call :meth:`command` once per control period with the time and the
    body's world (x, y). ``done`` is True once the last segment has ended."""

    def __init__(
        self,
        segments: list[Segment],
        speed_m_s: float,
        lane_y_m: float = 0.0,
        lateral_gain_1_s: float = 0.0,
        max_lateral_m_s: float = 0.01,
    ) -> None:
        if not segments:
            raise ValueError("a walk needs at least one segment")
        self.segments = list(segments)
        self.speed_m_s = float(speed_m_s)
        self.lane_y_m = float(lane_y_m)
        self.lateral_gain_1_s = float(lateral_gain_1_s)
        self.max_lateral_m_s = float(max_lateral_m_s)
        self._i = 0
        self._t0: float | None = None
        self.timeouts = 0
        #: (segment index, start time, end time) of the segments played so far [s].
        self.log: list[tuple[int, float, float]] = []

    @property
    def done(self) -> bool:
        return self._i >= len(self.segments)

    @property
    def planned_duration_s(self) -> float:
        """Upper bound of the run length [s] (timeouts for position-ended walks)."""
        total = 0.0
        for s in self.segments:
            if isinstance(s, Stand):
                total += s.seconds
            else:
                total += s.seconds if s.seconds is not None else s.timeout_s
        return total

    def _ended(self, seg: Segment, elapsed: float, x: float) -> bool:
        if isinstance(seg, Stand):
            return elapsed >= seg.seconds - 1e-9
        if seg.seconds is not None:
            return elapsed >= seg.seconds - 1e-9
        if elapsed >= seg.timeout_s:
            self.timeouts += 1
            return True
        assert seg.until_x_m is not None
        return (x - seg.until_x_m) * seg.direction >= 0

    def command(self, t_s: float, xy_m: tuple[float, float] | np.ndarray) -> GaitCommand | None:
        """The command for time ``t_s`` [s] given the body position (x, y) [m]."""
        x, y = float(xy_m[0]), float(xy_m[1])
        while not self.done:
            if self._t0 is None:
                self._t0 = t_s
            seg = self.segments[self._i]
            if not self._ended(seg, t_s - self._t0, x):
                break
            self.log.append((self._i, self._t0, t_s))
            self._i += 1
            self._t0 = None
        if self.done:
            return None
        seg = self.segments[self._i]
        if isinstance(seg, Stand):
            return None
        vy = 0.0
        if self.lateral_gain_1_s > 0:
            vy = -self.lateral_gain_1_s * (y - self.lane_y_m)
            vy = float(np.clip(vy, -self.max_lateral_m_s, self.max_lateral_m_s))
        return GaitCommand(seg.direction * self.speed_m_s, vy, 0.0)


def walk_timeout_s(distance_m: float, speed_m_s: float) -> float:
    """A generous timeout for walking ``distance_m`` [m] commanded at ``speed_m_s`` [m/s]:
    twice the time at the commanded speed plus 10 s (the tripod gait covers about 1.3x the
    commanded speed on flat ground, so only a robot that is stuck reaches it)."""
    if not math.isfinite(distance_m):
        return 60.0
    return 2.0 * abs(distance_m) / max(abs(speed_m_s), 1e-6) + 10.0
