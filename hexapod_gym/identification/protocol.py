"""The plant-identification experiment: a scripted tripod see-saw through the servo interface.

The robot stands at the Appendix C pose
(:func:`hexapod_gym.robot.geometry.initial_foot_positions_body`)
with posture control off. The feet of tripod A (RR, RF, LM) are then commanded ``d`` down and
those of tripod B ``d`` up, for a staircase of offsets ``d`` (default 0, +1, +2, -1, -2, 0 mm),
each held ``hold_s``. Every control tick records the present positions and the sensor forces.

Two things are read from that record (:mod:`hexapod_gym.identification.fit`):

* statics, at the end of each hold: the AX-12A's position error ``goal - present`` against the
  joint torque the foot forces impose (its compliance law, hence the compliance slope), and the
  foot force change per metre of see-saw (the tripod-mode stiffness k, the plant gain of the
  standing force loop: K_P k is its loop gain);
* dynamics, after each change of offset: the sensor force's step response (dead time and time
  constant, as the controller sees it: servo, structure and the DAQ's 15 Hz filter together).

Only :class:`~hexapod_gym.backends.base.ServoBackend` calls are used, so the same experiment runs
on the simulator (:func:`run_identification`) and on the real robot as a rollout policy
(:class:`IdentificationPolicy` under :func:`hexapod_gym.rollout.run.run_rollout`, with its
pre-flight, stand-up, watchdog and sit-down). The offsets stay within +-5 mm
(:data:`MAX_OFFSET_M`); the default +-2 mm keeps all six feet loaded on the simulated robot.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field

import numpy as np

from hexapod_gym.backends.base import ImuReading, ServoBackend
from hexapod_gym.episode.core import Episode
from hexapod_gym.robot import geometry
from hexapod_gym.robot.kinematics import goal_ticks_for_feet

#: Largest see-saw offset the protocol accepts [m]. Each foot carries f_s / 6 ~ 3.5 N; with
#: the simulated factory servos (~1.6 N per mm of see-saw, `hexapod-gym identify`) 2 mm leaves the raised tripod ~0.7 N
#: and 2.5 mm unloads it, a softer robot takes more. Holds that unload a foot are left out of
#: the stiffness fit (``fit.MIN_LOADED_N``); 5 mm keeps the body within a few mm of its pose.
MAX_OFFSET_M = 0.005


def tripod_signs() -> np.ndarray:
    """(6,) +1 for the tripod-A legs (RR, RF, LM), -1 for tripod B."""
    return np.where(np.isin(np.arange(geometry.N_LEGS), geometry.TRIPOD_A), 1.0, -1.0)


@dataclass(frozen=True)
class IdentificationProtocol:
    """The see-saw staircase.

    offsets_m: see-saw offsets d [m], in order (tripod A's feet d down, B's d up).
    hold_s: hold of each offset [s]; lead_s: standing at d = 0 before the first [s].
    static_window_s: the end of each hold that the statics average [s].
    """

    offsets_m: tuple[float, ...] = (0.0, 0.001, 0.002, -0.001, -0.002, 0.0)
    hold_s: float = 1.2
    lead_s: float = 1.0
    static_window_s: float = 0.4

    def __post_init__(self) -> None:
        d = np.asarray(self.offsets_m, dtype=float)
        if d.ndim != 1 or d.size < 3:
            raise ValueError(f"offsets_m needs at least 3 offsets, got {self.offsets_m}")
        if not np.all(np.isfinite(d)) or np.any(np.abs(d) > MAX_OFFSET_M):
            raise ValueError(f"offsets_m must be finite and within +-{MAX_OFFSET_M} m, got "
                             f"{self.offsets_m}")
        if np.unique(d).size < 3:
            raise ValueError("offsets_m needs at least 3 distinct offsets for the statics fit")
        for name in ("hold_s", "lead_s", "static_window_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not (0 < self.static_window_s < self.hold_s):
            raise ValueError(f"static_window_s must be in (0, hold_s={self.hold_s}), got "
                             f"{self.static_window_s}")

    @property
    def duration_s(self) -> float:
        """Length of the experiment [s]."""
        return self.lead_s + self.hold_s * len(self.offsets_m)

    def offset_at(self, t_s: float) -> float:
        """See-saw offset [m] in force at ``t_s`` [s] after the start."""
        if t_s < self.lead_s:
            return 0.0
        i = min(int((t_s - self.lead_s) // self.hold_s), len(self.offsets_m) - 1)
        return float(self.offsets_m[i])

    def goal_ticks(self, offset_m: float) -> np.ndarray:
        """(18,) goal ticks of the standing pose with see-saw offset ``offset_m`` [m]."""
        feet = geometry.initial_foot_positions_body()
        feet[:, 2] -= offset_m * tripod_signs()
        return goal_ticks_for_feet(feet)


@dataclass
class IdentificationRecord:
    """What the experiment recorded, one row per control tick (arrays after :meth:`finish`).

    t_s: (T,) time since the experiment's start [s]; offset_m: (T,) the offset commanded at
    that tick; goal_ticks, present_ticks: (T, 18); foot_forces_n: (T, 6, 3) sensor frames;
    control_period_s: the backend's period [s]; protocol: the experiment; source: a label
    (``sim``, ``real``, ...) and ``meta``: anything else worth keeping (e.g. the sim's truth).
    """

    protocol: IdentificationProtocol
    control_period_s: float
    source: str = "sim"
    meta: dict = field(default_factory=dict)
    t_s: list | np.ndarray = field(default_factory=list)
    offset_m: list | np.ndarray = field(default_factory=list)
    goal_ticks: list | np.ndarray = field(default_factory=list)
    present_ticks: list | np.ndarray = field(default_factory=list)
    foot_forces_n: list | np.ndarray = field(default_factory=list)

    def append(self, t_s: float, offset_m: float, goal: np.ndarray, present: np.ndarray,
               forces: np.ndarray) -> None:
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (geometry.N_LEGS, 3) or not np.all(np.isfinite(forces)):
            raise ValueError(f"foot forces must be finite with shape (6, 3), got {forces!r}")
        self.t_s.append(float(t_s))
        self.offset_m.append(float(offset_m))
        self.goal_ticks.append(np.asarray(goal, dtype=float).copy())
        self.present_ticks.append(np.asarray(present, dtype=float).copy())
        self.foot_forces_n.append(forces.copy())

    def finish(self) -> IdentificationRecord:
        """Turn the rows into arrays (idempotent)."""
        self.t_s = np.asarray(self.t_s, dtype=float)
        self.offset_m = np.asarray(self.offset_m, dtype=float)
        self.goal_ticks = np.asarray(self.goal_ticks, dtype=float).reshape(-1, geometry.N_SERVOS)
        self.present_ticks = np.asarray(self.present_ticks, dtype=float).reshape(
            -1, geometry.N_SERVOS)
        self.foot_forces_n = np.asarray(self.foot_forces_n, dtype=float).reshape(
            -1, geometry.N_LEGS, 3)
        return self

    def save(self, path) -> None:
        """Write the record as a ``.npz`` (arrays, protocol and meta as JSON)."""
        self.finish()
        header = {"control_period_s": self.control_period_s, "source": self.source,
                  "meta": self.meta, "protocol": dataclasses.asdict(self.protocol)}
        np.savez_compressed(
            path, t_s=self.t_s, offset_m=self.offset_m, goal_ticks=self.goal_ticks,
            present_ticks=self.present_ticks, foot_forces_n=self.foot_forces_n,
            header=json.dumps(header),
        )

    @classmethod
    def load(cls, path) -> IdentificationRecord:
        """Read a record written by :meth:`save`."""
        with np.load(path) as z:
            h = json.loads(str(z["header"]))
            p = h["protocol"]
            p["offsets_m"] = tuple(p["offsets_m"])
            rec = cls(IdentificationProtocol(**p), h["control_period_s"], h["source"], h["meta"])
            rec.t_s, rec.offset_m = z["t_s"], z["offset_m"]
            rec.goal_ticks, rec.present_ticks = z["goal_ticks"], z["present_ticks"]
            rec.foot_forces_n = z["foot_forces_n"]
        return rec


class IdentificationPolicy:
    """The experiment as a rollout policy (:class:`hexapod_gym.policies.robot.Policy`).

    Each :meth:`act` records the readings it is given and returns the goal of the offset due at
    the policy's own clock (one control period per call). :attr:`done` once the staircase ends;
    the policy then holds the standing pose.
    """

    name = "identification"

    def __init__(self, protocol: IdentificationProtocol, control_period_s: float,
                 source: str = "real") -> None:
        if not (control_period_s > 0 and math.isfinite(control_period_s)):
            raise ValueError(f"control_period_s must be > 0, got {control_period_s}")
        self.protocol = protocol
        self.control_period_s = float(control_period_s)
        self.source = source
        self._goals = {d: protocol.goal_ticks(d) for d in set(protocol.offsets_m) | {0.0}}
        self.reset()

    def reset(self) -> None:
        self._tick = 0
        self.record = IdentificationRecord(self.protocol, self.control_period_s, self.source)

    @property
    def done(self) -> bool:
        return self._tick * self.control_period_s >= self.protocol.duration_s - 1e-9

    def standing_goal_ticks(self) -> np.ndarray:
        return self._goals[0.0].copy()

    def act(self, present_ticks: np.ndarray, imu: ImuReading, foot_forces_n: np.ndarray,
            command=None) -> np.ndarray:
        t = self._tick * self.control_period_s
        d = self.protocol.offset_at(t) if not self.done else 0.0
        goal = self._goals[d]
        if not self.done:
            self.record.append(t, d, goal, present_ticks, foot_forces_n)
        self._tick += 1
        return goal.copy()


def run_identification(backend: ServoBackend,
                       protocol: IdentificationProtocol | None = None) -> IdentificationRecord:
    """Run the experiment on ``backend`` (simulator or emulated robot) and return its record.

    The backend must already stand (a SimBackend does after reset). For the real robot use
    ``hexapod_gym.identification`` with ``--backend real``: it runs :class:`IdentificationPolicy`
    inside the rollout's safety sequence.
    """
    protocol = protocol or IdentificationProtocol()
    policy = IdentificationPolicy(protocol, backend.control_period_s, source="sim")
    episode = Episode(backend, None)  # the one robot loop: the policy gives the goals
    episode.begin()
    while not policy.done:
        s = episode.sensors
        episode.step(goal_ticks=policy.act(s.present_ticks, s.imu, s.foot_forces_n))
    return policy.record.finish()
