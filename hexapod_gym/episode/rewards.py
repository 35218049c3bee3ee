"""Reward terms of the posture tasks, one function per term (legged_gym's ``_reward_<name>``).

Each term is a function ``_reward_<name>(s, w) -> float`` of the period's :class:`StepState` and
its weight ``w`` (from :class:`RewardWeights`); :class:`RewardFunction` collects the terms whose
weight is non-zero, in the order of :data:`REWARD_TERMS`, and returns the reward and the
``reward_info`` dict (``reward_<name>`` per active term, Gymnasium ant_v5's ``_get_rew``).
Adding a term is one function here and one weight field.

Each term's docstring states its value; :func:`reward_table` makes the Markdown table of
them with their default weights (``docs/ENV_CARD.md``'s, ``python -m hexapod_gym.envs.card``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields

import numpy as np

from hexapod_gym.metrics import WITHIN_BAND_RAD


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms and the widths of their kernels (all finite, >= 0)."""

    progress: float = 1.0
    posture: float = 0.5
    height: float = 0.25
    action: float = 0.1
    energy: float = 0.01
    alive: float = 0.0
    fall: float = 10.0
    #: Width of the posture kernel [rad]: the +-2 deg band of SPEC §5.
    posture_sigma_rad: float = float(WITHIN_BAND_RAD)
    #: Width of the height kernel [m].
    height_sigma_m: float = 0.01
    tilt: float = 0.0
    tilt_rate: float = 0.0
    progress_deficit: float = 0.0
    #: Tilt at which the quadratic ``tilt`` cost is w per step [rad] (1 deg).
    tilt_scale_rad: float = float(np.deg2rad(1.0))
    #: Tilt rate at which the ``tilt_rate`` cost is w per step [rad/s] (10 deg/s).
    tilt_rate_scale_rad_s: float = float(np.deg2rad(10.0))
    #: Fraction of the commanded speed below which ``progress_deficit`` costs [-].
    progress_target: float = 0.95

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise TypeError(f"reward weight {f.name} must be a number, got {v!r}")
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"reward weight {f.name} must be finite and >= 0, got {v}")
        if min(self.posture_sigma_rad, self.height_sigma_m, self.tilt_scale_rad,
               self.tilt_rate_scale_rad_s) <= 0:
            raise ValueError("reward kernel widths and scales must be > 0")

    @classmethod
    def coerce(cls, value: RewardWeights | Mapping[str, float] | None) -> RewardWeights:
        """A RewardWeights from None (defaults), an instance or a dict of its fields."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            known = {f.name for f in fields(cls)}
            unknown = sorted(set(value) - known)
            if unknown:
                raise ValueError(f"unknown reward weight(s) {unknown}; known: {sorted(known)}")
            return cls(**dict(value))
        raise TypeError(f"reward_weights must be a dict or RewardWeights, got {type(value).__name__}")


@dataclass(frozen=True)
class StepState:
    """What the reward terms see of one control period.

    roll_error_rad, pitch_error_rad: attitude minus setpoints in force [rad].
    height_error_m: proprioceptive height minus h_d [m].
    velocity_along_command_m_s: body velocity along the commanded direction [m/s].
    command_speed_m_s: |(vx, vy)| of the command [m/s].
    action: the policy's action (clipped to [-1, 1]).
    energy_j: servo mechanical energy over the period [J], None where unknown.
    dt_s: the control period [s]. fell: the period ended in a fall.
    roll_rate_rad_s, pitch_rate_rad_s: change of roll and pitch over the period / dt [rad/s].
    """

    roll_error_rad: float
    pitch_error_rad: float
    height_error_m: float
    velocity_along_command_m_s: float
    command_speed_m_s: float
    action: np.ndarray
    energy_j: float | None
    dt_s: float
    fell: bool
    roll_rate_rad_s: float = 0.0
    pitch_rate_rad_s: float = 0.0


def _reward_progress(s: StepState, w: float, k: RewardWeights) -> float:
    """w · clip(v_along / |v_cmd|, -2, 2): velocity along the commanded direction over the
    commanded speed, 1 at full speed; 0 standing"""
    speed = s.command_speed_m_s
    if speed > 0.0:
        return w * min(2.0, max(-2.0, s.velocity_along_command_m_s / speed))
    return 0.0


def _reward_posture(s: StepState, w: float, k: RewardWeights) -> float:
    """w · exp(-((φ - φ_d)² + (θ - θ_d)²) / σ²), σ = ``posture_sigma_rad`` (2°)"""
    e_r, e_p, sig = s.roll_error_rad, s.pitch_error_rad, k.posture_sigma_rad
    return w * math.exp(-(e_r * e_r + e_p * e_p) / (sig * sig))


def _reward_tilt(s: StepState, w: float, k: RewardWeights) -> float:
    """-w · ((φ - φ_d)² + (θ - θ_d)²) / ``tilt_scale_rad``² (1°): a quadratic tilt cost
    whose slope does not vanish near level, where the Gaussian posture kernel is flat"""
    e_r, e_p, c = s.roll_error_rad, s.pitch_error_rad, k.tilt_scale_rad
    return -w * (e_r * e_r + e_p * e_p) / (c * c)


def _reward_tilt_rate(s: StepState, w: float, k: RewardWeights) -> float:
    """-w · (dφ/dt² + dθ/dt²) / ``tilt_rate_scale_rad_s``² (10°/s): the attitude's change
    over the period"""
    r_r, r_p, c = s.roll_rate_rad_s, s.pitch_rate_rad_s, k.tilt_rate_scale_rad_s
    return -w * (r_r * r_r + r_p * r_p) / (c * c)


def _reward_progress_deficit(s: StepState, w: float, k: RewardWeights) -> float:
    """-w · max(0, ``progress_target`` - v_along / |v_cmd|): progress as a constraint (a
    cost below 95 % of the commanded speed, no reward for speed); 0 standing"""
    speed = s.command_speed_m_s
    if speed > 0.0:
        return -w * max(0.0, k.progress_target - s.velocity_along_command_m_s / speed)
    return 0.0


def _reward_height(s: StepState, w: float, k: RewardWeights) -> float:
    """w · exp(-((h - h_d) / ``height_sigma_m``)²) (1 cm), h the proprioceptive (FK)
    estimate"""
    return w * math.exp(-(s.height_error_m / k.height_sigma_m) ** 2)


def _reward_action(s: StepState, w: float, k: RewardWeights) -> float:
    """-w · mean(a²) of the policy's action"""
    a = s.action
    return -w * float(np.dot(a, a)) / a.size


def _reward_energy(s: StepState, w: float, k: RewardWeights) -> float:
    """-w · servo mechanical power [W] over the period (0 where unknown)"""
    return -w * s.energy_j / s.dt_s if s.energy_j is not None else 0.0


def _reward_alive(s: StepState, w: float, k: RewardWeights) -> float:
    """w while not fallen"""
    return 0.0 if s.fell else w


def _reward_fall(s: StepState, w: float, k: RewardWeights) -> float:
    """-w on the step that falls"""
    return -w if s.fell else 0.0


Term = Callable[[StepState, float, RewardWeights], float]
#: Every term, in the order the reward sums them.
REWARD_TERMS: dict[str, Term] = {
    name: globals()[f"_reward_{name}"]
    for name in ("progress", "posture", "height", "action", "energy", "alive", "fall", "tilt",
                 "tilt_rate", "progress_deficit")
}


class RewardFunction:
    """The weighted sum of the terms with a non-zero weight."""

    def __init__(self, weights: RewardWeights) -> None:
        self.weights = weights
        self.terms: list[tuple[str, Term, float]] = [
            (name, fn, float(getattr(weights, name)))
            for name, fn in REWARD_TERMS.items() if getattr(weights, name) != 0
        ]

    @property
    def names(self) -> list[str]:
        """The active terms."""
        return [name for name, _, _ in self.terms]

    def __call__(self, s: StepState) -> tuple[float, dict[str, float]]:
        """(reward, {"reward_<name>": value} of every active term)."""
        info: dict[str, float] = {}
        total = 0.0
        k = self.weights
        for name, fn, w in self.terms:
            v = fn(s, w, k)
            info[f"reward_{name}"] = v
            total += v
        return total, info


def reward_table(weights: RewardWeights | None = None) -> str:
    """Markdown table of :data:`REWARD_TERMS` in order: term, value (its function's docstring)
    and weight (``weights``, default :class:`RewardWeights`'s)."""
    weights = weights or RewardWeights()
    rows = ["| term | value | default weight |", "|---|---|---|"]
    for name, fn in REWARD_TERMS.items():
        doc = " ".join((fn.__doc__ or "").split()).replace("``", "`").replace("|", "\\|")
        if not doc:
            raise ValueError(f"reward term {name!r} has no docstring")
        rows.append(f"| {name} | {doc} | {getattr(weights, name):g} |")
    return "\n".join(rows) + "\n"
