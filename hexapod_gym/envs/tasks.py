"""Tasks of :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv`: the dissertation's
experiments (SPEC §4) as setpoint schedules, commands, terrains and episode lengths.

In dm_control's terms the task is what the robot is asked to do (command, posture setpoints over
time, when the run ends); the arena is the terrain; the robot is the servo backend. The env
combines the three. Numpy only: no PyBullet here.

=================  ==========  =================  ==================================  =========
task               parameters  default terrain    command / setpoints                 length
=================  ==========  =================  ==================================  =========
``walk``           walking     ``table_e1``       forward at full speed 0.082 m/s     20 s
``height_step``    standing    ``flat``           h_d escalating steps to +-4.5 cm    20 s
``roll_step``      standing    ``flat``           phi_d escalating to +-0.15 rad      20 s
``pitch_step``     standing    ``flat``           theta_d escalating to +-0.15 rad    20 s
``rocks``          standing    ``rocks``          stand, default setpoints            10 s
``balance_board``  standing    ``balance_board``  stand while the board tilts         20 s
``stand``          standing    ``flat``           stand, default setpoints            10 s
=================  ==========  =================  ==================================  =========

Step-test schedules (§6.2.1). The dissertation limits the height setpoint to 4.5 cm either side
of 12.3 cm, increments successive step magnitudes by 1 cm and alternates their direction; roll
and pitch setpoints rise in 0.03 rad increments to +-0.15 rad, alternating. It does not give the
hold time. Our reading: after ``rest_s`` at the nominal setpoints, the setpoint offsets

* height: +0.5, -0.5, +1.5, -1.5, ..., +4.5, -4.5, 0 cm (steps of 0.5, 1, 2, ..., 9, 4.5 cm),
* roll / pitch: +0.03, -0.03, +0.06, -0.06, ..., +0.15, -0.15, 0 rad,

each held ``hold_s``; the defaults (rest 0.75 s, hold 1.75 s) make the 11 steps fill 20 s, the
registered episode length (the dissertation measured 10-90 % rise times of 0.9 s for height and
0.5 s for roll/pitch). The simulated robot's height rise with the standing set is 1.2-1.7 s, so a
1.75 s hold ends before the height has fully settled and the reported steady-state errors of
the height task include the tail of the transient; for settled values build longer holds with
:func:`escalating_schedule` (e.g. ``hold_s=4`` with ``episode_seconds=44.75`` and
``max_episode_steps=4475``) or run the scenario of :mod:`hexapod_gym.scenarios`.

Balance board (§6.2.3): the board follows
:func:`~hexapod_gym.terrain.balance_board.dissertation_tilt_profile` (roll sweep, pitch sweep,
a clockwise and an anticlockwise circle: 26.1 s in all). The default 20 s episode, the
registered ``max_episode_steps``, covers both sweeps and 7.6 s of the clockwise circle; pass
``episode_seconds=26.14, max_episode_steps=2614`` to ``gym.make`` for the whole profile.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: Full forward speed of the walking tests [m/s] (GaitParams.full_speed_m_s, §7.3.2).
FULL_SPEED_M_S = 0.082
#: Bounds of what the observation can hold (the env validates commands and setpoints).
MAX_LINEAR_COMMAND_M_S = 0.5
MAX_YAW_COMMAND_RAD_S = 2.0
MAX_HEIGHT_SETPOINT_M = 0.3
MAX_ANGLE_SETPOINT_RAD = 0.5

TASKS = ("walk", "height_step", "roll_step", "pitch_step", "rocks", "balance_board", "stand")
TERRAINS = ("flat", "table_e1", "random_blocks", "rocks", "balance_board")

#: One schedule entry: from ``t_s`` on, the setpoints are (height [m], roll [rad], pitch [rad]).
ScheduleEntry = tuple[float, float, float, float]


@dataclass(frozen=True)
class TaskSpec:
    """Defaults of one task (each overridable through the env's keyword arguments)."""

    name: str
    params: str  # "standing" or "walking": the PostureParams set
    terrain: str
    command: tuple[float, float, float]
    episode_seconds: float
    #: Setpoint step variable for the escalating schedule (None: constant setpoints).
    step_variable: str | None = None


def task_spec(task: str) -> TaskSpec:
    """The defaults of ``task`` (one of :data:`TASKS`)."""
    specs = {
        "walk": TaskSpec("walk", "walking", "table_e1", (FULL_SPEED_M_S, 0.0, 0.0), 20.0),
        "height_step": TaskSpec("height_step", "standing", "flat", (0.0, 0.0, 0.0), 20.0,
                                "height"),
        "roll_step": TaskSpec("roll_step", "standing", "flat", (0.0, 0.0, 0.0), 20.0, "roll"),
        "pitch_step": TaskSpec("pitch_step", "standing", "flat", (0.0, 0.0, 0.0), 20.0, "pitch"),
        "rocks": TaskSpec("rocks", "standing", "rocks", (0.0, 0.0, 0.0), 10.0),
        "balance_board": TaskSpec("balance_board", "standing", "balance_board", (0.0, 0.0, 0.0),
                                  20.0),
        "stand": TaskSpec("stand", "standing", "flat", (0.0, 0.0, 0.0), 10.0),
    }
    if task not in specs:
        raise ValueError(f"task must be one of {TASKS}, got {task!r}")
    return specs[task]


#: Setpoint offsets of the escalating step tests (see the module docstring).
HEIGHT_STEP_OFFSETS_M = (0.005, -0.005, 0.015, -0.015, 0.025, -0.025, 0.035, -0.035, 0.045,
                         -0.045, 0.0)
ANGLE_STEP_OFFSETS_RAD = (0.03, -0.03, 0.06, -0.06, 0.09, -0.09, 0.12, -0.12, 0.15, -0.15, 0.0)


def escalating_schedule(
    variable: str,
    nominal: tuple[float, float, float],
    rest_s: float = 0.75,
    hold_s: float = 1.75,
    offsets: Sequence[float] | None = None,
) -> list[ScheduleEntry]:
    """Escalating, alternating step schedule of ``variable`` ("height", "roll" or "pitch").

    nominal: (h_d [m], phi_d [rad], theta_d [rad]) before the first step and for the
    unstepped variables; the first step comes at ``rest_s``, then one every ``hold_s`` [s].
    offsets: setpoint offsets from nominal (default :data:`HEIGHT_STEP_OFFSETS_M` or
    :data:`ANGLE_STEP_OFFSETS_RAD`).
    """
    index = {"height": 0, "roll": 1, "pitch": 2}
    if variable not in index:
        raise ValueError(f"variable must be 'height', 'roll' or 'pitch', got {variable!r}")
    if not (rest_s >= 0 and hold_s > 0):
        raise ValueError(f"need rest_s >= 0 and hold_s > 0, got {rest_s}, {hold_s}")
    if offsets is None:
        offsets = HEIGHT_STEP_OFFSETS_M if variable == "height" else ANGLE_STEP_OFFSETS_RAD
    out: list[ScheduleEntry] = []
    for i, off in enumerate(offsets):
        sp = list(nominal)
        sp[index[variable]] += float(off)
        out.append((rest_s + i * hold_s, sp[0], sp[1], sp[2]))
    return out


def validate_schedule(schedule: Sequence[Sequence[float]]) -> list[ScheduleEntry]:
    """Check a setpoint schedule [(t_s, h_m, roll_rad, pitch_rad), ...] and return it as tuples.

    Times must be >= 0 and increasing; setpoints finite and within the observation bounds
    (0 <= h <= 0.3 m, |roll|, |pitch| <= 0.5 rad).
    """
    out: list[ScheduleEntry] = []
    last_t = -math.inf
    for entry in schedule:
        e = np.asarray(entry, dtype=float)
        if e.shape != (4,) or not np.all(np.isfinite(e)):
            raise ValueError(f"schedule entries must be 4 finite numbers (t, h, roll, pitch), "
                             f"got {entry!r}")
        t, h, r, pt = (float(v) for v in e)
        if t < 0 or t <= last_t:
            raise ValueError(f"schedule times must be >= 0 and increasing, got {t} after {last_t}")
        if not 0.0 <= h <= MAX_HEIGHT_SETPOINT_M:
            raise ValueError(f"height setpoint {h} m outside [0, {MAX_HEIGHT_SETPOINT_M}]")
        if abs(r) > MAX_ANGLE_SETPOINT_RAD or abs(pt) > MAX_ANGLE_SETPOINT_RAD:
            raise ValueError(f"roll/pitch setpoints ({r}, {pt}) outside +-{MAX_ANGLE_SETPOINT_RAD}")
        out.append((t, h, r, pt))
        last_t = t
    return out


def validate_command(command: Sequence[float]) -> tuple[float, float, float]:
    """Check a gait command (vx [m/s], vy [m/s], yaw rate [rad/s]) against the bounds."""
    c = np.asarray(command, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"command must be 3 finite numbers (vx, vy, yaw_rate), got {command!r}")
    if abs(c[0]) > MAX_LINEAR_COMMAND_M_S or abs(c[1]) > MAX_LINEAR_COMMAND_M_S:
        raise ValueError(f"|vx|, |vy| must be <= {MAX_LINEAR_COMMAND_M_S} m/s, got {command!r}")
    if abs(c[2]) > MAX_YAW_COMMAND_RAD_S:
        raise ValueError(f"|yaw_rate| must be <= {MAX_YAW_COMMAND_RAD_S} rad/s, got {command!r}")
    return float(c[0]), float(c[1]), float(c[2])
