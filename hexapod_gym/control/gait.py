"""The hexapod_ros sinusoidal tripod gait engine (gait.cpp), in {B}, vectorised over six legs.

This is the "Gait Engine" block of Figure 7.4: it turns a velocity command into nominal foot
positions x_d, y_d, z_d in the body frame {B} (x forward, y left, z up; [m]). Standing is the
gait with a zero command. Formulas (``reference/platform.md``, hexapod_ros gait.cpp):

* per-iteration displacement delta = command * VELOCITY_DIVISION (0.033 s);
* amplitude base = delta * N / pi, N = CYCLE_LENGTH (50);
* smoothed amplitude, per iteration: smooth = 0.05 * base + 0.95 * smooth;
* phase k runs 0..N over a half cycle; swing legs: xy = smooth * cos(pi k / N),
  z = LEG_LIFT_HEIGHT * sin(pi k / N); stance legs: xy = -smooth * cos(pi k / N), z = 0;
  at k = N the tripods swap. The first swing tripod is RR, RF, LM (LEG_GAIT_ORDER
  [0, 1, 0, 1, 0, 1], :data:`~hexapod_gym.robot.geometry.TRIPOD_A`).

Sign convention (the easy thing to get backwards)
--------------------------------------------------
hexapod_ros' per-leg x points backwards (ik.cpp ``feet_pos_x = -INIT_FOOT_POS_X + foot.x``,
see :func:`hexapod_gym.robot.kinematics.hexapod_ros_local_to_body`), so its swing offset
``+smooth * cos`` is ``-smooth * cos`` in {B}. In {B} therefore, for a positive forward
command, a swing foot moves from behind (+smooth behind nominal at k = 0) to in front, and a
stance foot moves from in front to behind - the ground-fixed stance feet push the body
forward. The command here is expressed in {B} throughout (REP-103): ``vx`` forward, ``vy``
left, ``yaw_rate`` counter-clockwise seen from above; the same rule is applied to y and yaw
(stance feet move/rotate opposite to the commanded body motion). hexapod_ros' own y command is
mirrored (its odometry negates y); we do not reproduce that mirror.

Timing
------
hexapod_ros advances one iteration per pass of its main loop, whose rate varied (15-20 ms while
walking, §6.1.4.2). §7.4.2 reports that at full speed the leg phases changed about every 0.8 s,
so the iteration period is a parameter (:attr:`GaitParams.iteration_period_s`, default
0.8 s / 50 = 16 ms) and the phase advances continuously by ``dt / iteration_period`` per call,
which reproduces hexapod_ros exactly when ``dt == iteration_period`` and otherwise keeps the
same timing in seconds. The command low-pass is adapted the same way
(``alpha = 1 - 0.95 ** (dt / iteration_period)``).

Start and stop
--------------
The gait travels while the smoothed amplitude exceeds 1 mm (or 0.25 deg for yaw), as
gait.cpp. When the command returns to zero the current swing tripod completes its sinusoidal
arc to the end of the half cycle, then the gait stops with all six feet down. (gait.cpp
instead freezes the swing legs where they are, because it only updates swing legs while
travelling, and drops them at the next tripod swap; finishing the arc puts the feet down
without that step.)

Leg phase for posture control is *inferred from the z command only* (§7.2.3.1): a leg is in
stance when its z command is below the nominal foot z + 1 mm. See :func:`stance_from_z`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hexapod_gym.control.params import GaitParams
from hexapod_gym.robot import geometry

_TRIPOD_A_MASK = np.zeros(geometry.N_LEGS, dtype=bool)
_TRIPOD_A_MASK[list(geometry.TRIPOD_A)] = True


@dataclass(frozen=True)
class GaitCommand:
    """Velocity command in {B}: vx [m/s] forward, vy [m/s] left, yaw rate [rad/s] CCW."""

    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    yaw_rate_rad_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("vx_m_s", "vy_m_s", "yaw_rate_rad_s"):
            v = getattr(self, name)
            if not math.isfinite(float(v)):
                raise ValueError(f"gait command {name} must be finite, got {v}")

    def as_array(self) -> np.ndarray:
        """(3,) array [vx, vy, yaw_rate]."""
        return np.array([self.vx_m_s, self.vy_m_s, self.yaw_rate_rad_s], dtype=float)

    @classmethod
    def coerce(cls, command: GaitCommand | np.ndarray | tuple | list | None) -> GaitCommand:
        """Accept a GaitCommand, a length-3 sequence [vx, vy, yaw_rate], or None (= standing)."""
        if command is None:
            return cls()
        if isinstance(command, GaitCommand):
            return command
        a = np.asarray(command, dtype=float)
        if a.shape != (3,):
            raise ValueError(
                f"command must be a GaitCommand or shape (3,) [vx, vy, yaw_rate], got {a.shape}"
            )
        if not np.isfinite(a).all():
            raise ValueError(f"command contains NaN or inf: {a}")
        return cls(float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class GaitOutput:
    """One gait engine output.

    foot_positions_m: (6, 3) nominal foot positions x_d, y_d, z_d in {B} [m].
    lift_m: (6,) z command above the nominal foot z [m] (LEG_LIFT_HEIGHT * sin for swing legs).
    swing: (6,) bool, leg phase inferred from the z command (§7.2.3.1); True = swing.
    swing_group: (6,) bool, the tripod the engine is currently swinging (internal state; the
        controller does not use it, see §7.2.3.1).
    phase: position in the current half cycle, k / N in [0, 1).
    active: True while the gait cycles (travelling or finishing a swing before stopping).
    half_cycles: number of tripod swaps since reset.
    """

    foot_positions_m: np.ndarray
    lift_m: np.ndarray
    swing: np.ndarray
    swing_group: np.ndarray
    phase: float
    active: bool
    half_cycles: int


def stance_from_z(
    z_command_m: np.ndarray, nominal_z_m: float | np.ndarray, threshold_m: float = 0.001
) -> np.ndarray:
    """Stance flags (6,) bool from the gait's z commands (§7.2.3.1).

    A leg is in stance when ``z_command < nominal_z + threshold`` (threshold 0.001 m).
    """
    z = np.asarray(z_command_m, dtype=float)
    return z < np.asarray(nominal_z_m, dtype=float) + threshold_m


class _NominalFeet:
    """The gaits' common part: the standing feet ``self._nominal`` (6, 3) [m] in {B}, set by
    the gait, and the command smoothing that starts each step (``params``, ``_smooth``,
    ``_active``, ``_stopping``: the gait's state)."""

    _nominal: np.ndarray

    @property
    def nominal_foot_positions_m(self) -> np.ndarray:
        """(6, 3) standing foot positions in {B} [m] (geometry.initial_foot_positions_body)."""
        return self._nominal.copy()

    @property
    def nominal_foot_z_m(self) -> float:
        """Nominal standing foot z in {B} [m]."""
        return float(self._nominal[0, 2])

    def _update_command(self, dt_s: float, command: GaitCommand | np.ndarray | None) -> float:
        """The step's common start (hexapod_ros' command smoothing): check ``dt_s`` [s], low-pass
        the command towards ``cmd * velocity_division * cycle_length / pi`` at the
        per-iteration ``smoothing`` (scaled to ``dt_s``), and start travelling / begin stopping
        when the smoothed command crosses the travel thresholds. Returns the gait iterations in
        this step, ``dt_s / iteration_period_s``."""
        if not (dt_s > 0 and math.isfinite(dt_s)):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        p = self.params
        cmd = GaitCommand.coerce(command).as_array()
        r = dt_s / p.iteration_period_s
        base = cmd * p.velocity_division_s * float(p.cycle_length) / math.pi
        alpha = 1.0 - (1.0 - p.smoothing) ** r
        self._smooth = alpha * base + (1.0 - alpha) * self._smooth
        travelling = bool(
            abs(self._smooth[0]) > p.travel_threshold_m
            or abs(self._smooth[1]) > p.travel_threshold_m
            or abs(self._smooth[2]) > p.travel_threshold_rad
        )
        if travelling:
            self._active = True
            self._stopping = False
        elif self._active:
            self._stopping = True
        return r


class TripodGait(_NominalFeet):
    """hexapod_ros tripod gait with explicit state (see the module docstring).

    ``step(dt, command)`` advances the gait by ``dt`` seconds and returns a :class:`GaitOutput`.
    Deterministic; ``reset()`` returns to standing with tripod A next to swing.
    """

    def __init__(self, params: GaitParams, stance_threshold_m: float = 0.001) -> None:
        self.params = params
        self.stance_threshold_m = float(stance_threshold_m)
        self._nominal = geometry.initial_foot_positions_body(params.body_height_m)
        self.reset()

    def reset(self) -> None:
        """Back to standing: zero amplitudes, phase 0, tripod A swings first."""
        self._smooth = np.zeros(3)  # smoothed amplitudes [m, m, rad]
        self._phase_k = 0.0  # k in [0, N)
        self._swing_a = True  # True: TRIPOD_A is the swing group
        self._active = False
        self._stopping = False
        self._half_cycles = 0
        self._xy_offset = np.zeros((geometry.N_LEGS, 2))
        self._yaw_offset = np.zeros(geometry.N_LEGS)
        self._lift = np.zeros(geometry.N_LEGS)

    def _swing_group(self) -> np.ndarray:
        return _TRIPOD_A_MASK.copy() if self._swing_a else ~_TRIPOD_A_MASK

    def step(self, dt_s: float, command: GaitCommand | np.ndarray | None = None) -> GaitOutput:
        """Advance by ``dt_s`` [s] under ``command`` and return the new foot commands."""
        r = self._update_command(dt_s, command)  # gait iterations in this step
        p = self.params
        n = float(p.cycle_length)

        if self._active:
            self._phase_k += r
            if self._phase_k >= n:
                self._swing_a = not self._swing_a
                self._half_cycles += 1
                if self._stopping:
                    self._active = False
                    self._stopping = False
                    self._phase_k = 0.0
                else:
                    self._phase_k = math.fmod(self._phase_k, n)
            if self._active:
                self._evaluate()
            else:
                self._lift[:] = 0.0  # all feet down; xy offsets (< 1 mm) are held

        return self._output()

    def _evaluate(self) -> None:
        """Foot offsets at the current phase (gait.cpp cyclePeriod, mapped into {B})."""
        ang = math.pi * self._phase_k / self.params.cycle_length
        c, h = math.cos(ang), math.sin(ang)
        swing = self._swing_group()
        # {B} sign: swing = -smooth*cos (behind -> in front), stance = +smooth*cos.
        sgn = np.where(swing, -1.0, 1.0)
        self._xy_offset = sgn[:, None] * self._smooth[None, :2] * c
        self._yaw_offset = sgn * self._smooth[2] * c
        self._lift = np.where(swing, self.params.leg_lift_m * h, 0.0)

    def _output(self) -> GaitOutput:
        nom = self._nominal
        xy = nom[:, :2] + self._xy_offset
        cy, sy = np.cos(self._yaw_offset), np.sin(self._yaw_offset)
        pos = np.empty((geometry.N_LEGS, 3))
        pos[:, 0] = cy * xy[:, 0] - sy * xy[:, 1]
        pos[:, 1] = sy * xy[:, 0] + cy * xy[:, 1]
        pos[:, 2] = nom[:, 2] + self._lift
        stance = stance_from_z(pos[:, 2], self.nominal_foot_z_m, self.stance_threshold_m)
        return GaitOutput(
            foot_positions_m=pos,
            lift_m=self._lift.copy(),
            swing=~stance,
            swing_group=self._swing_group(),
            phase=self._phase_k / self.params.cycle_length,
            active=self._active,
            half_cycles=self._half_cycles,
        )


# --------------------------------------------------------------------------- phase gaits
#: The phase gaits of §8.3.1 ("implementing additional gaits"; not in the dissertation):
#: name -> (duty factor, swing start phase per leg RR, RM, RF, LR, LM, LF, swing period [s]).
#: Each side is a back-to-front (metachronal) wave. wave: one leg swings at a time (5 in stance);
#: ripple: the sides half a cycle apart, two legs swing with overlapping swings (4 in stance);
#: tetrapod: the diagonal pairs RR+LF, RM+LR, RF+LM swing in turn (4 in stance). Swing periods:
#: 0.4 s, half the tripod's 0.8 s swing (§7.4.2), so that at duty 2/3 the stance lasts the
#: tripod's 0.8 s and the stride equals the tripod's at the same command.
PHASE_GAITS: dict[str, tuple[float, tuple[float, ...], float]] = {
    "ripple": (2.0 / 3.0, (0.0, 2.0 / 3.0, 1.0 / 3.0, 0.5, 1.0 / 6.0, 5.0 / 6.0), 0.4),
    "wave": (5.0 / 6.0, (0.0, 1.0 / 6.0, 2.0 / 6.0, 3.0 / 6.0, 4.0 / 6.0, 5.0 / 6.0), 0.4),
    "tetrapod": (2.0 / 3.0, (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0 / 3.0, 2.0 / 3.0, 0.0), 0.4),
}


class PhaseGait(_NominalFeet):
    """A phase gait generalising the hexapod_ros sinusoid (§8.3.1; ripple, wave, tetrapod).

    Leg i's local phase u = (psi - phase_offset_i) mod 1 over a cycle of
    T_c = swing_period / (1 - duty) seconds: swing while u < 1 - duty, stance after. In {B},
    with s the progress through the phase (0..1) and A the smoothed stride amplitude:

    * swing: xy = -A cos(pi s) (from behind to in front, as TripodGait),
      z = g * LEG_LIFT_HEIGHT * sin(pi s);
    * stance: xy = A (1 - 2 s), linear, so every stance foot moves at the same velocity
      (legs in stance at different phases must not push against each other; the tripod's
      cosine stance works only because its three stance legs share one phase).

    Amplitude: the tripod's low-pass of the command (gait.cpp), scaled by
    T_stance / T_half-cycle of the tripod, so that the stroke per stance time - the body speed -
    matches the tripod's at the same command; bounded by ``max_stride_amplitude_m`` (a command
    asking more walks slower, see GaitParams). The same rule is applied to y and yaw.

    Start and stop with all feet down: a lift gain g ramps 0 -> 1 over one swing period when
    the gait starts travelling and 1 -> 0 when the command returns to zero (the smoothed
    amplitude below the travel threshold, as gait.cpp), so a leg that is mid-swing at the
    start or stop lifts from / sets down on the ground continuously; at g = 0 on a stop the
    gait stops with every lift 0 (xy offsets, < the 1 mm travel threshold, are held), and the
    cycle restarts at psi = 0.

    The stance of a leg is inferred from its z command as for the tripod (§7.2.3.1,
    :func:`stance_from_z`). ``phase`` of the output is the cycle phase psi in [0, 1);
    ``half_cycles`` counts completed cycles.
    """

    def __init__(self, params: GaitParams, stance_threshold_m: float = 0.001) -> None:
        if params.gait not in PHASE_GAITS:
            raise ValueError(f"PhaseGait gaits are {tuple(PHASE_GAITS)}, got {params.gait!r} "
                             f"(the tripod is TripodGait)")
        self.params = params
        self.stance_threshold_m = float(stance_threshold_m)
        duty, offsets, swing_s = PHASE_GAITS[params.gait]
        self.duty_factor = float(duty if params.duty_factor is None else params.duty_factor)
        self.phase_offsets = np.array(offsets if params.phase_offsets is None
                                      else params.phase_offsets, dtype=float)
        self.swing_period_s = float(swing_s if params.swing_period_s is None
                                    else params.swing_period_s)
        self.cycle_s = self.swing_period_s / (1.0 - self.duty_factor)
        #: stance time over the tripod's half cycle: the command -> stride scale
        self.stride_scale = self.duty_factor * self.cycle_s / params.half_cycle_s
        self._nominal = geometry.initial_foot_positions_body(params.body_height_m)
        self.reset()

    def reset(self) -> None:
        """Back to standing: zero amplitudes, cycle phase 0, lift gain 0."""
        self._smooth = np.zeros(3)
        self._psi = 0.0
        self._gain = 0.0
        self._active = False
        self._stopping = False
        self._cycles = 0
        self._xy_offset = np.zeros((geometry.N_LEGS, 2))
        self._yaw_offset = np.zeros(geometry.N_LEGS)
        self._lift = np.zeros(geometry.N_LEGS)
        self._swing_group = np.zeros(geometry.N_LEGS, dtype=bool)

    def step(self, dt_s: float, command: GaitCommand | np.ndarray | None = None) -> GaitOutput:
        """Advance by ``dt_s`` [s] under ``command`` and return the new foot commands."""
        self._update_command(dt_s, command)
        if self._active:
            ramp = dt_s / self.swing_period_s
            self._gain = max(0.0, self._gain - ramp) if self._stopping \
                else min(1.0, self._gain + ramp)
            self._psi += dt_s / self.cycle_s
            if self._psi >= 1.0:
                self._psi = math.fmod(self._psi, 1.0)
                self._cycles += 1
            if self._stopping and self._gain <= 0.0:
                self._active = False
                self._stopping = False
                self._psi = 0.0
                self._lift[:] = 0.0
                self._swing_group[:] = False
            else:
                self._evaluate()
        return self._output()

    def _evaluate(self) -> None:
        swing_frac = 1.0 - self.duty_factor
        u = np.mod(self._psi - self.phase_offsets, 1.0)
        swing = u < swing_frac
        s = np.where(swing, u / swing_frac, (u - swing_frac) / self.duty_factor)
        amp = self._smooth * self.stride_scale
        lim = self.params.max_stride_amplitude_m
        amp[:2] = np.clip(amp[:2], -lim, lim)
        shape = np.where(swing, -np.cos(np.pi * s), 1.0 - 2.0 * s)
        self._xy_offset = shape[:, None] * amp[None, :2]
        self._yaw_offset = shape * amp[2]
        self._lift = np.where(swing, self._gain * self.params.leg_lift_m * np.sin(np.pi * s), 0.0)
        self._swing_group = swing

    def _output(self) -> GaitOutput:
        nom = self._nominal
        xy = nom[:, :2] + self._xy_offset
        cy, sy = np.cos(self._yaw_offset), np.sin(self._yaw_offset)
        pos = np.empty((geometry.N_LEGS, 3))
        pos[:, 0] = cy * xy[:, 0] - sy * xy[:, 1]
        pos[:, 1] = sy * xy[:, 0] + cy * xy[:, 1]
        pos[:, 2] = nom[:, 2] + self._lift
        stance = stance_from_z(pos[:, 2], self.nominal_foot_z_m, self.stance_threshold_m)
        return GaitOutput(
            foot_positions_m=pos,
            lift_m=self._lift.copy(),
            swing=~stance,
            swing_group=self._swing_group.copy(),
            phase=self._psi,
            active=self._active,
            half_cycles=self._cycles,
        )


Gait = TripodGait | PhaseGait


def make_gait(params: GaitParams, stance_threshold_m: float = 0.001) -> Gait:
    """The gait engine of ``params.gait``: TripodGait ("tripod") or PhaseGait (the others)."""
    if params.gait == "tripod":
        return TripodGait(params, stance_threshold_m)
    return PhaseGait(params, stance_threshold_m)
