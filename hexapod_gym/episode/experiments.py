"""The one registry of experiments: the dissertation's (SPEC §4) and a plain stand, each under
one name used everywhere - the env's ``task=``, the scenario CLI, the benchmark suites and the
reports (legged_gym's task registry).

Each :class:`Experiment` declares its options (hold lengths, offsets, durations, rock and field
seeds, walking protocol, servo loop and plant knobs, :mod:`~hexapod_gym.episode.options`) and
has two forms:

* the *scenario* (``build``): resolved options and a seed -> :class:`RunPlan` (terrain,
  simulator configuration, parameter set, setpoint schedule, walking operator, duration),
  the dissertation's protocol as :mod:`hexapod_gym.scenarios` runs it;
* the *episode* (:class:`Episodic`): the same experiment as an RL episode of
  ``PhantomXPosture-v0`` - parameter set, terrain, constant command, length - with the
  setpoint schedule of the same options (:meth:`Experiment.step_schedule`).

Nothing is simulated here, so every error in a name or an option is raised before the first
physics step.

=====================  ========  ===========================================================
name                   section   what
=====================  ========  ===========================================================
stand                  §6.2      flat; standing at the nominal setpoints (not in the report)
height_step            §6.2.1    flat; h_d 12.8, 11.8, 13.8, ..., 16.8, 7.8, 12.3 cm
roll_step              §6.2.1    flat; phi_d +-0.03 ... +-0.15 rad, alternating
pitch_step             §6.2.1    flat; theta_d likewise
rocks                  §6.2.2    standing on six supports spanning ~7 cm (seeded)
rocks_height_step      §6.2.2    height steps on the rocks, step size limited to 3 cm
balance_board          §6.2.3    board tilted +-10.5 deg roll, +-11.5 deg pitch, circles
walk_flat              §7.4.1    tripod at full speed forward, stop, backward, stop
walk_table_e1          §7.4.2    Table E.1 field: platform -> across -> stop -> back
walk_random_blocks     App. E-2  the same on seeded random fields
=====================  ========  ===========================================================

Variants: the report and the command line run every variant of an experiment (the
dissertation repeated each walk from different start positions, §7.3.2); a single run runs the
one its options describe. Adding an experiment: one :class:`Experiment` in ``_make_specs``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Literal

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control.hexapod_ros_loop import MAX_WRITE_PERIOD_S
from hexapod_gym.control.params import (
    DISTRIBUTION_METHODS,
    GAITS,
    PostureParams,
    params_for,
    replace_nested,
    scale_force_loop,
)
from hexapod_gym.episode import schedules
from hexapod_gym.episode.force_source import FORCE_SOURCES
from hexapod_gym.episode.options import (
    Option,
    non_negative,
    positive,
    resolve_options,
)
from hexapod_gym.episode.walking_operator import Stand, Walk, WalkingOperator, walk_timeout_s
from hexapod_gym.metrics.saturation import DEFAULT_MAX_ALTERNATIONS, DEFAULT_WINDOW_S
from hexapod_gym.robot import geometry
from hexapod_gym.robot.ax12 import AX12AParams
from hexapod_gym.terrain.balance_board import BalanceBoard, dissertation_tilt_profile
from hexapod_gym.terrain.balance_board import profile_duration_s as board_duration_s
from hexapod_gym.terrain.base import FlatTerrain, Terrain
from hexapod_gym.terrain.blocks import BLOCK_MATERIALS, DEFAULT_BLOCK_MATERIAL, BlockField
from hexapod_gym.terrain.rocks import DEFAULT_SPAN_M, RockTerrain

Kind = Literal["step", "stand", "walk"]

#: hexapod_ros MAX_METERS_PER_SEC (phantomX.yaml), "full speed" of §7.3.2 [m/s].
FULL_SPEED_M_S = params_for("walking").gait.full_speed_m_s
#: Length of the walking experiments' episodic form [s] (2000 control periods: Table E.1 is
#: crossed in ~15 s at full speed from the env's start, x = -0.7 m).
EPISODE_WALK_S = 20.0
#: Distance from the block field's edge to {B} at the start/stop [m]: the front feet reach
#: 0.220 m ahead of {B} (Appendix C walking stance) plus a swing amplitude (~0.043 m at full
#: speed) and a few cm, so that the standing robot has no foot on the field.
APPROACH_M = 0.29
#: Default start offsets on the block field [m] (dx further back, dy lateral), one run each:
#: §7.3.2 "the robot was made to start walking from a different position in each run" (three
#: runs there; a fourth here so that the criterion still has three if one run leaves the
#: platform). x offsets 0 / 2.5 / 5 / 3.75 cm sample the 7.5 cm block pitch (Appendix E-2).
BLOCK_STARTS_M: tuple[tuple[float, float], ...] = (
    (0.0, 0.0), (0.025, 0.075), (0.05, -0.075), (0.0375, 0.0))
#: The backend's physics rate [Hz] and the default servo-loop period [s] (SimConfig).
PHYSICS_HZ = SimConfig().physics_hz
DEFAULT_CONTROL_PERIOD_S = SimConfig().control_period_s
#: Servo-loop structures (option ``servo_loop``).
SERVO_LOOPS = ("fixed", "hexapod_ros")
#: Variant-label suffixes of runs on a non-default servo loop (runner.variant_label).
HEXAPOD_ROS_LABEL = "hexapod_ros_loop"
PERIOD_LABEL_PREFIX = "loop"
#: Goal-write period of the hexapod_ros loop [s]: one write per 500 Hz physics step (hexapod_ros
#: writes at up to 550 Hz, §6.1.4.2).
HEXAPOD_ROS_WRITE_PERIOD_S = 0.002


@dataclass
class RunPlan:
    """Everything one run needs (built without simulating).

    params: "standing" or "walking" parameter set (Tables 6.1-6.3 / 7.1-7.4), or a
        PostureParams (a walk with the ``gait`` / ``distribution`` options off their defaults).
    terrain, sim_config: the world; duration_s: hard length of the run [s].
    schedule: setpoint schedule of a step test, or None.
    driver: walking operator, or None (standing).
    board: the balance board (its tilt is recorded), or None.
    steady_window_s: length of the final window of the "steady-state" metrics [s], or None.
    settle_window_s: steady value window of the step characterisation [s].
    servo_loop: "fixed" (one controller step per control period) or "hexapod_ros" (the
        blocking-interpolation main loop, :mod:`hexapod_gym.control.hexapod_ros_loop`).
    force_source: the controller's foot forces (:mod:`hexapod_gym.episode.force_source`).
    """

    params: str | PostureParams
    terrain: Terrain
    sim_config: SimConfig
    duration_s: float
    schedule: schedules.StepSchedule | None = None
    driver: WalkingOperator | None = None
    board: BalanceBoard | None = None
    steady_window_s: float | None = None
    settle_window_s: float = 1.0
    servo_loop: str = "fixed"
    #: Foot force source of the controller (option ``force_source``).
    force_source: str = "sensor"


@dataclass(frozen=True)
class Episodic:
    """The experiment as an RL episode (``PhantomXPosture-v0``): a constant command from a fixed
    start, the setpoint schedule of the experiment's options, a fixed length.

    params: "standing" or "walking" parameter set. terrain: the env's terrain name.
    command: (vx [m/s], vy [m/s], yaw rate [rad/s]).
    seconds: episode length [s]; None = the experiment's own length (the step schedule's or
        the board profile's duration, the ``duration_s`` option).
    """

    params: str
    terrain: str
    command: tuple[float, float, float] = (0.0, 0.0, 0.0)
    seconds: float | None = None


@dataclass(frozen=True)
class Experiment:
    """One experiment of the dissertation (or beyond it): name, source, options, variants, and
    its two forms - the scenario run plan (``build``) and the RL episode (``episodic``).

    build(opts, seed) -> RunPlan; variants(seed) -> list of option overrides (one per run the
    report makes); label(opts, seed) -> variant label ("" for a single-run experiment).
    reproduces: the experiment is one of the dissertation's (the reproduction report runs it).
    """

    name: str
    title: str
    section: str
    kind: Kind
    options: dict[str, Option]
    build: Callable[[dict[str, Any], int], RunPlan]
    episodic: Episodic
    variants: Callable[[int], list[dict[str, Any]]] = field(default=lambda seed: [{}])
    label: Callable[[dict[str, Any], int], str] = field(default=lambda opts, seed: "")
    reproduces: bool = True

    def resolve(self, options: dict[str, Any]) -> dict[str, Any]:
        """Options merged over the defaults and checked (ValueError)."""
        return resolve_options(self.name, self.options, options)

    def step_schedule(self, opts: dict[str, Any]) -> schedules.StepSchedule | None:
        """The setpoint schedule of resolved options ``opts`` (step tests; None otherwise)."""
        if self.kind != "step":
            return None
        return _schedule(self.name.split("_")[0] if self.name != "rocks_height_step"
                         else "height", opts)

    def episode_seconds(self, opts: dict[str, Any]) -> float:
        """Length of the episodic form [s] under resolved options ``opts``."""
        if self.episodic.seconds is not None:
            return self.episodic.seconds
        sched = self.step_schedule(opts)
        if sched is not None:
            return sched.duration_s
        if "rest_s" in opts:  # the balance board's profile
            return board_duration_s(opts["rest_s"])
        return float(opts["duration_s"])


# ------------------------------------------------------------------ options
def _valid_period(v: float) -> bool:
    n = v * PHYSICS_HZ
    return 0 < v <= 0.05 and abs(n - round(n)) < 1e-6


def _common() -> dict[str, Option]:
    return {
        "noiseless": Option(False, bool, "switch off IMU and foot-force noise and bias"),
        "control_period_s": Option(
            DEFAULT_CONTROL_PERIOD_S, float,
            "servo-loop period of controller and backend [s] (the dissertation's loop ran at "
            "up to 500 Hz, §6.1.4.2)", _valid_period,
            f"a multiple of {1 / PHYSICS_HZ:g} s up to 0.05 s"),
        "servo_loop": Option(
            "fixed", str,
            "fixed (one controller step per control period) or hexapod_ros (its main loop, "
            "blocked while the servo driver interpolates one tick per write, §6.1.4.2; the "
            f"control period becomes the write period, {HEXAPOD_ROS_WRITE_PERIOD_S:g} s)",
            lambda v: v in SERVO_LOOPS, f"one of {', '.join(SERVO_LOOPS)}"),
        "compliance_slope_ticks": Option(
            32.0, float,
            "AX-12A compliance slope of every servo [ticks] (factory default 32; the "
            "dissertation does not give its setting) - a plant-sensitivity knob",
            lambda v: 1 <= v <= 254, "in [1, 254]"),
        "servo_response_s": Option(
            0.0, float,
            "time constant of the AX-12A's first-order response to a new goal [s] (0 = "
            "immediate, the default; unpublished) - a plant-sensitivity knob",
            lambda v: 0 <= v <= 1, "in [0, 1]"),
        "force_source": Option(
            "sensor", str,
            "where the controller's foot forces come from: sensor (the 3-axis OptoForce, the "
            "dissertation's), sensor_z, estimated_load or estimated_position (no foot sensors: "
            "the servos' own registers, §8.3.2; hexapod_gym.episode.force_source)",
            lambda v: v in FORCE_SOURCES, f"one of {', '.join(FORCE_SOURCES)}"),
        "max_duration_s": Option(None, float, "cut the run after this many seconds [s]",
                                 positive, "> 0", allow_none=True),
        "plant": Option(
            "", str,
            "plant overrides as a JSON object of SimConfig fields, a__b for a nested one: "
            '{"command_latency_steps": 2, "actuator__punch": 16} ("" = the nominal plant; '
            "the plant identification's knob, issue 29)", _valid_plant,
            "a JSON object of SimConfig fields with values the plant accepts"),
        "force_loop_scales": Option(
            "", str,
            "scales of the force controllers' gains as a JSON object, keys standing_k_p, "
            'standing_k_i, walking_k_p, walking_k_i: {"standing_k_p": 0.25} ("" = the '
            "plant's own, SimConfig.force_loop; a key given replaces the plant's scale: "
            "issue 29's controller-side term, backends.config.ForceLoopCalibration)",
            _valid_force_loop_scales, "a JSON object of force-loop scales > 0"),
        "osc_window_s": Option(DEFAULT_WINDOW_S, float,
                               "saturation-oscillation window [s]", positive, "> 0"),
        "osc_max_alternations": Option(DEFAULT_MAX_ALTERNATIONS, int,
                                       "alternations allowed in the window", lambda v: v >= 0,
                                       ">= 0"),
    }


def _step_options(max_offset: float, first: float, increment: float, unit: str) -> dict:
    return {
        "hold_s": Option(schedules.DEFAULT_HOLD_S, float, "hold of each setpoint [s]", positive, "> 0"),
        "lead_s": Option(schedules.DEFAULT_LEAD_S, float, "standing before the first step [s]",
                         non_negative, ">= 0"),
        "max_offset": Option(max_offset, float, f"largest setpoint offset [{unit}]", positive,
                             "> 0"),
        "first_offset": Option(first, float, f"first setpoint offset [{unit}]", positive, "> 0"),
        "increment": Option(increment, float, f"offset increment per pair of steps [{unit}]",
                            positive, "> 0"),
        "settle_window_s": Option(1.0, float, "steady-value window at the end of a hold [s]",
                                  positive, "> 0"),
    }


def _rock_options() -> dict[str, Option]:
    return {
        "rock_seed": Option(None, int, "seed of the support heights (default: the run seed)",
                            allow_none=True),
        "span_m": Option(DEFAULT_SPAN_M, float, "height span of the supports [m]",
                         lambda v: 0 < v <= 0.1, "in (0, 0.1]"),
    }


def _walk_options(walk_s: float | None, lateral_gain: float) -> dict[str, Option]:
    opts = {
        "speed_m_s": Option(FULL_SPEED_M_S, float, "commanded speed [m/s] (full speed 0.082)",
                            lambda v: 0 < v <= FULL_SPEED_M_S, f"in (0, {FULL_SPEED_M_S}]"),
        "lead_s": Option(2.0, float, "standing before walking [s]", non_negative, ">= 0"),
        "pause_s": Option(3.0, float, "standing between forward and back [s]", non_negative,
                          ">= 0"),
        "tail_s": Option(3.0, float, "standing at the end [s]", non_negative, ">= 0"),
        "directions": Option("forward_back", str, "forward_back, forward or back",
                             lambda v: v in ("forward_back", "forward", "back"),
                             "forward_back, forward or back"),
        "lateral_gain_1_s": Option(lateral_gain, float,
                                   "lane-keeping gain on lateral drift [1/s] (0 = none)",
                                   non_negative, ">= 0"),
        "max_lateral_m_s": Option(0.01, float, "bound of the lane-keeping velocity [m/s]",
                                  non_negative, ">= 0"),
        "gait": Option("tripod", str,
                       "gait engine: tripod (the dissertation's), ripple, wave or tetrapod "
                       "(phase gaits, §8.3.1)", lambda v: v in GAITS, f"one of {', '.join(GAITS)}"),
        "distribution": Option(
            "dissertation", str,
            "foot force distribution: dissertation (eq 7.2 / §7.2.3.2) or general (the stance "
            "legs of any gait, limits inside the solution, §8.3.3)",
            lambda v: v in DISTRIBUTION_METHODS, f"one of {', '.join(DISTRIBUTION_METHODS)}"),
    }
    if walk_s is not None:
        opts["walk_s"] = Option(walk_s, float, "duration of each walk [s]", positive, "> 0")
    return opts


def _block_options() -> dict[str, Option]:
    return {
        "start_dx_m": Option(0.0, float, "start this much further back from the field [m]",
                             lambda v: 0 <= v <= 0.2, "in [0, 0.2]"),
        "start_dy_m": Option(0.0, float, "lateral start offset [m]",
                             lambda v: abs(v) <= 0.15, "in [-0.15, 0.15]"),
        "approach_m": Option(APPROACH_M, float, "{B} distance from the field edge at the ends [m]",
                             lambda v: 0 <= v <= 0.5, "in [0, 0.5]"),
        "blocks": Option(DEFAULT_BLOCK_MATERIAL, str,
                         "block material: foam (SPX 45, Appendix E-2; the default since issue "
                         "29) or rigid (the boxes of earlier results)",
                         lambda v: v in BLOCK_MATERIALS, f"one of {BLOCK_MATERIALS}"),
    }


def _json_object(option: str, text: str, what: str) -> dict[str, Any]:
    """A JSON-object option's items: "" -> {}; ValueError naming ``option`` for text that is
    not JSON or not an object (``what``: what the object holds, for the message)."""
    import json

    if not text:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{option}: not JSON ({exc}): {text!r}") from None
    if not isinstance(value, dict) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"{option}: expected a JSON object of {what}, got {text!r}")
    return value


def plant_overrides(text: str) -> dict[str, Any]:
    """The ``plant`` option's SimConfig overrides: "" -> {}; a JSON object -> its items.
    ValueError for anything else."""
    return _json_object("plant", text, "SimConfig fields")


def apply_plant(cfg: SimConfig, overrides: dict[str, Any]) -> SimConfig:
    """``cfg`` with the plant ``overrides`` (SimConfig fields, ``a__b`` for a nested field,
    e.g. ``actuator__compliance_slope_ticks``) replaced. ValueError naming an unknown field or
    a value the plant's own checks refuse."""
    if not overrides:
        return cfg
    try:
        return replace_nested(cfg, **overrides)
    except TypeError as exc:  # dataclasses.replace: an unknown field
        raise ValueError(f"plant: {exc} (fields of SimConfig, a__b for a nested one: "
                         f"{sorted(overrides)})") from None
    except AttributeError as exc:  # a__b on a field that is not a dataclass
        raise ValueError(f"plant: {exc}") from None


def _valid_plant(text: str) -> bool:
    """The ``plant`` option's check: raises the ValueError that names the problem (a check
    that only said False would lose which field and why)."""
    apply_plant(SimConfig(), plant_overrides(text))
    return True


def force_loop_scales(text: str) -> dict[str, float]:
    """The ``force_loop_scales`` option's scales: "" -> {}; a JSON object -> its items, each
    checked (:func:`~hexapod_gym.control.params.scale_force_loop`). ValueError otherwise."""
    value = _json_object("force_loop_scales", text, "force-loop scales")
    scale_force_loop(params_for("standing"), value)  # raises naming a bad key or value
    return value


def _valid_force_loop_scales(text: str) -> bool:
    force_loop_scales(text)
    return True


def calibrated_params(params: str | PostureParams, sim_config: SimConfig
                      ) -> str | PostureParams:
    """The controller parameters of a *simulated* run: ``params`` with its force loops' gains
    scaled by ``sim_config.force_loop`` (:class:`~hexapod_gym.backends.config.
    ForceLoopCalibration`, the simulator's calibration against the robot), or ``params``
    itself (the same object, a name stays a name) when every scale of its mode is 1. Every
    simulated front end builds its controller through it: :func:`plan` (the scenarios),
    ``envs.plan`` (the env's sim / mujoco backends), the simulated rollout's policies
    (``policies.robot``) and the standing tools; the robot's stack never calls it."""
    mode = params if isinstance(params, str) else params.mode
    scales = {k: v for k, v in sim_config.force_loop.scales().items()
              if k.startswith(f"{mode}_")}
    if not scales:
        return params
    return scale_force_loop(params_for(params), scales)


# ------------------------------------------------------------------ builders
def _sim(opts: dict[str, Any], **kw: Any) -> SimConfig:
    actuator = AX12AParams(compliance_slope_ticks=opts["compliance_slope_ticks"],
                           setpoint_time_constant_s=opts["servo_response_s"])
    period = opts["control_period_s"]
    if opts["servo_loop"] == "hexapod_ros":
        if abs(period - DEFAULT_CONTROL_PERIOD_S) < 1e-12:
            period = HEXAPOD_ROS_WRITE_PERIOD_S
        elif period > MAX_WRITE_PERIOD_S + 1e-12:
            raise ValueError(
                f"control_period_s={period:g} with servo_loop=hexapod_ros: the control period is "
                f"then the goal-write period, at most {MAX_WRITE_PERIOD_S:g} s (default "
                f"{HEXAPOD_ROS_WRITE_PERIOD_S:g})")
    cfg = SimConfig(control_period_s=period, actuator=actuator, **kw)
    cfg = apply_plant(cfg, plant_overrides(opts["plant"]))
    return cfg.noiseless() if opts["noiseless"] else cfg


def _cap(opts: dict[str, Any], duration: float) -> float:
    cap = opts["max_duration_s"]
    return duration if cap is None else min(duration, cap)


def _schedule(axis: str, opts: dict[str, Any]) -> schedules.StepSchedule:
    if axis == "height":
        return schedules.height_step_schedule(
            opts["hold_s"], opts["lead_s"], opts["max_offset"], opts["first_offset"],
            opts["increment"],
        )
    return schedules.angle_step_schedule(
        axis, opts["hold_s"], opts["lead_s"], opts["max_offset"], opts["first_offset"],  # type: ignore[arg-type]
        opts["increment"],
    )


def _build_step(axis: str, opts: dict[str, Any], seed: int, rocks: bool = False) -> RunPlan:
    schedule = _schedule(axis, opts)
    terrain: Terrain = FlatTerrain()
    if rocks:
        terrain = _rocks(opts, seed)
    return RunPlan("standing", terrain, _sim(opts), _cap(opts, schedule.duration_s),
                   schedule=schedule, settle_window_s=opts["settle_window_s"])


def _rocks(opts: dict[str, Any], seed: int) -> RockTerrain:
    rs = seed if opts["rock_seed"] is None else opts["rock_seed"]
    return RockTerrain.random(rs, span_m=opts["span_m"])


def _build_rocks(opts: dict[str, Any], seed: int) -> RunPlan:
    return RunPlan("standing", _rocks(opts, seed), _sim(opts),
                   _cap(opts, opts["duration_s"]), steady_window_s=opts["steady_window_s"])


def _build_stand(opts: dict[str, Any], seed: int) -> RunPlan:
    return RunPlan("standing", FlatTerrain(), _sim(opts), _cap(opts, opts["duration_s"]),
                   steady_window_s=opts["steady_window_s"])


def _build_board(opts: dict[str, Any], seed: int) -> RunPlan:
    rest = opts["rest_s"]
    board = BalanceBoard(profile=partial(dissertation_tilt_profile, rest_s=rest))
    return RunPlan("standing", board, _sim(opts), _cap(opts, board_duration_s(rest)),
                   board=board)


def _segments(opts: dict[str, Any], forward: Walk, back: Walk) -> list:
    seg: list = [Stand(opts["lead_s"])]
    if opts["directions"] in ("forward_back", "forward"):
        seg.append(forward)
    if opts["directions"] == "forward_back":
        seg.append(Stand(opts["pause_s"]))
    if opts["directions"] in ("forward_back", "back"):
        seg.append(back)
    seg.append(Stand(opts["tail_s"]))
    return seg


def _walk_params(opts: dict[str, Any]) -> str | PostureParams:
    """The walking parameter set of the ``gait`` / ``distribution`` options ("walking" itself
    at their defaults, so the default plan is unchanged)."""
    if opts["gait"] == "tripod" and opts["distribution"] == "dissertation":
        return "walking"
    return replace_nested(params_for("walking"), gait__gait=opts["gait"],
                          distribution__method=opts["distribution"])


def _build_walk_flat(opts: dict[str, Any], seed: int) -> RunPlan:
    segs = _segments(opts, Walk(1, seconds=opts["walk_s"]), Walk(-1, seconds=opts["walk_s"]))
    driver = WalkingOperator(segs, opts["speed_m_s"], 0.0, opts["lateral_gain_1_s"],
                        opts["max_lateral_m_s"])
    cfg = _sim(opts, initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M)
    return RunPlan(_walk_params(opts), FlatTerrain(), cfg,
                   _cap(opts, driver.planned_duration_s), driver=driver)


def _build_walk_field(field_: BlockField, opts: dict[str, Any]) -> RunPlan:
    """Start on the platform before the field, walk across, stop beyond it, walk back.

    With ``directions="back"`` the robot starts beyond the far edge and walks backward.
    """
    lo, hi = field_.x_range_m
    x_start = lo - opts["approach_m"] - opts["start_dx_m"]
    x_end = hi + opts["approach_m"] + opts["start_dx_m"]
    y0 = field_.center_xy_m[1] + opts["start_dy_m"]
    timeout = walk_timeout_s(x_end - x_start, opts["speed_m_s"])
    fwd = Walk(1, until_x_m=x_end, timeout_s=timeout)
    back = Walk(-1, until_x_m=x_start, timeout_s=timeout)
    driver = WalkingOperator(_segments(opts, fwd, back), opts["speed_m_s"], y0,
                        opts["lateral_gain_1_s"], opts["max_lateral_m_s"])
    x0 = x_end if opts["directions"] == "back" else x_start
    cfg = _sim(opts, initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M,
               initial_xy_m=(x0, y0))
    return RunPlan(_walk_params(opts), field_, cfg, _cap(opts, driver.planned_duration_s),
                   driver=driver)


def _build_walk_table_e1(opts: dict[str, Any], seed: int) -> RunPlan:
    return _build_walk_field(BlockField.table_e1(material=opts["blocks"]), opts)


def _build_walk_random(opts: dict[str, Any], seed: int) -> RunPlan:
    fs = seed if opts["field_seed"] is None else opts["field_seed"]
    return _build_walk_field(BlockField.random(fs, material=opts["blocks"]), opts)


def _gait_suffix(opts: dict[str, Any]) -> str:
    """"" at the default gait and distribution, else e.g. "_ripple_general" (variant labels)."""
    parts = [p for p, default in ((opts.get("gait", "tripod"), "tripod"),
                                  (opts.get("distribution", "dissertation"), "dissertation"))
             if p != default]
    return "".join(f"_{p}" for p in parts)


def _start_label(opts: dict[str, Any], seed: int) -> str:
    return (f"dx{100 * opts['start_dx_m']:g}cm_dy{100 * opts['start_dy_m']:+g}cm"
            f"{_gait_suffix(opts)}")


def _rocks_label(opts: dict[str, Any], seed: int) -> str:
    return f"rocks{seed if opts['rock_seed'] is None else opts['rock_seed']}"


# ------------------------------------------------------------------ the table
def _make_specs() -> dict[str, Experiment]:
    c = _common
    h_opts = _step_options(schedules.HEIGHT_MAX_OFFSET_M, schedules.HEIGHT_FIRST_OFFSET_M,
                           schedules.HEIGHT_INCREMENT_M, "m")
    a_opts = _step_options(schedules.ANGLE_MAX_OFFSET_RAD, schedules.ANGLE_FIRST_OFFSET_RAD,
                           schedules.ANGLE_INCREMENT_RAD, "rad")
    rocks_h = _step_options(schedules.ROCKS_HEIGHT_MAX_OFFSET_M, schedules.HEIGHT_FIRST_OFFSET_M,
                            schedules.HEIGHT_INCREMENT_M, "m")
    standing_flat = Episodic("standing", "flat")
    forward = (FULL_SPEED_M_S, 0.0, 0.0)
    specs = [
        Experiment(
            "stand", "Standing on flat ground", "§6.2", "stand",
            {"duration_s": Option(10.0, float, "standing time [s]", positive, "> 0"),
             "steady_window_s": Option(3.0, float, "final window of the steady metrics [s]",
                                       positive, "> 0"), **c()},
            _build_stand, standing_flat, reproduces=False,
        ),
        Experiment("height_step", "Height step test on flat ground", "§6.2.1, §6.3.1.1",
                   "step", {**h_opts, **c()}, partial(_build_step, "height"), standing_flat),
        Experiment("roll_step", "Roll step test on flat ground", "§6.2.1, §6.3.1.2",
                   "step", {**a_opts, **c()}, partial(_build_step, "roll"), standing_flat),
        Experiment("pitch_step", "Pitch step test on flat ground", "§6.2.1, §6.3.1.2",
                   "step", {**a_opts, **c()}, partial(_build_step, "pitch"), standing_flat),
        Experiment(
            "rocks", "Standing on rocks", "§6.2.2, §6.3.2.1", "stand",
            {"duration_s": Option(10.0, float, "standing time [s]", positive, "> 0"),
             "steady_window_s": Option(3.0, float, "final window of the steady metrics [s]",
                                       positive, "> 0"),
             **_rock_options(), **c()},
            _build_rocks, Episodic("standing", "rocks"),
            variants=lambda seed: [{"rock_seed": seed + k} for k in range(3)],
            label=_rocks_label,
        ),
        Experiment(
            "rocks_height_step", "Height step test standing on rocks", "§6.2.2, §6.3.2.2",
            "step", {**rocks_h, **_rock_options(), **c()},
            partial(_build_step, "height", rocks=True), Episodic("standing", "rocks"),
            label=_rocks_label,
        ),
        Experiment(
            "balance_board", "Balance board", "§6.2.3, §6.3.3", "stand",
            {"rest_s": Option(1.0, float, "level rest between the profile's parts [s]",
                              non_negative, ">= 0"), **c()},
            _build_board, Episodic("standing", "balance_board"),
        ),
        Experiment("walk_flat", "Walking on flat ground", "§7.3.2, §7.4.1", "walk",
                   {**_walk_options(26.0, 0.0), **c()}, _build_walk_flat,
                   Episodic("walking", "flat", forward, EPISODE_WALK_S),
                   label=lambda o, seed: _gait_suffix(o).lstrip("_")),
        Experiment(
            "walk_table_e1", "Walking across the Table E.1 block field", "§7.3.2, §7.4.2, E-2",
            "walk", {**_walk_options(None, 0.5), **_block_options(), **c()},
            _build_walk_table_e1, Episodic("walking", "table_e1", forward, EPISODE_WALK_S),
            variants=lambda seed: [{"start_dx_m": dx, "start_dy_m": dy}
                                   for dx, dy in BLOCK_STARTS_M],
            label=_start_label,
        ),
        Experiment(
            "walk_random_blocks", "Walking across seeded random block fields", "Appendix E-2",
            "walk",
            {"field_seed": Option(None, int, "seed of the random field (default: run seed)",
                                  allow_none=True),
             **_walk_options(None, 0.5), **_block_options(), **c()},
            _build_walk_random, Episodic("walking", "random_blocks", forward, EPISODE_WALK_S),
            variants=lambda seed: [{"field_seed": seed + k} for k in range(3)],
            label=lambda o, seed: (f"field{seed if o['field_seed'] is None else o['field_seed']}"
                                   f"{_gait_suffix(o)}"),
        ),
    ]
    return {s.name: s for s in specs}


EXPERIMENTS: dict[str, Experiment] = _make_specs()


def experiment_names(reproduced_only: bool = False) -> list[str]:
    """Names of the experiments (those of the dissertation only, with ``reproduced_only``)."""
    return [n for n, e in EXPERIMENTS.items() if e.reproduces or not reproduced_only]


def get_experiment(name: str) -> Experiment:
    """The experiment ``name``; ValueError listing the valid names."""
    try:
        return EXPERIMENTS[name]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown experiment {name!r}; valid experiments: {', '.join(EXPERIMENTS)}"
        ) from None


def plan(name: str, seed: int = 0, **options: Any) -> tuple[Experiment, dict[str, Any], RunPlan]:
    """Resolve and build without simulating: (spec, resolved options, plan). ValueError on any
    bad name, option or value."""
    spec = get_experiment(name)
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ValueError(f"seed must be an integer, got {seed!r}")  # noqa: TRY004 (issue 3)
    opts = spec.resolve(options)
    run_plan = spec.build(opts, seed)
    scales = force_loop_scales(opts["force_loop_scales"])
    if scales:  # the option replaces those scales of the plant's calibration
        cfg = run_plan.sim_config
        run_plan.sim_config = replace(cfg, force_loop=replace(cfg.force_loop, **scales))
    run_plan.params = calibrated_params(run_plan.params, run_plan.sim_config)
    run_plan.servo_loop = opts["servo_loop"]
    run_plan.force_source = opts["force_source"]
    return spec, opts, run_plan


__all__ = ["EXPERIMENTS", "Experiment", "RunPlan", "calibrated_params", "experiment_names",
           "get_experiment", "plan"]
