"""Benchmark suites: which experiments of the registry (:mod:`hexapod_gym.episode.experiments`)
run, in their episodic form, and in which variants - a ``quick`` and a ``full`` suite.

A :class:`Scenario` names one experiment and lists its variants (episode length, the
experiment's own options, start offsets, directions, terrain seeds); :func:`expand` turns a
suite into concrete :class:`Variant` runs (repeats included). The ``gaits`` suite (issue 18,
§8.3.1) walks Table E.1 (forward and back) and three held-out random fields with every gait of
the gait engine (the phase gaits with the general foot force distribution over their 4-5
stance legs, the tripod with the dissertation's); the ``force_sources`` suite runs the step
tests and the block-field walks on each foot force source; both leave ``quick`` and ``full`` as
they were.
Everything else - parameter set,
terrain, command, setpoint schedule - is the experiment's. Random fields come from the test
pool (``hexapod_gym.terrain.seeds.TEST_SEEDS``): never trained on, never used to select a model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hexapod_gym.control.params import GAITS, replace_nested, walking_params
from hexapod_gym.envs.randomization import TEST_TERRAIN_SEEDS
from hexapod_gym.episode.experiments import FULL_SPEED_M_S, get_experiment

#: Start of the block-field walks: the flat platform before (forward) or after (backward) the
#: field [m] (the env's default start is -0.7 m).
BLOCK_START_X_M = 0.7
#: Length of a backward block-field walk [s]: from x = +0.7 m across the field (to -0.5 m) and
#: still on the platform (|x| <= 1.2 m) at the gait's ~0.1 m/s.
BACKWARD_WALK_S = 13.0

#: The step tests' short holds in the benchmark (the experiment's default holds are 5 s after 2 s
#: of standing): 11 steps of 1.75 s after 0.75 s fill 20 s.
SHORT_STEP_HOLDS = {"hold_s": 1.75, "lead_s": 0.75}


@dataclass(frozen=True)
class Scenario:
    """One experiment of a suite and how to vary it (``name`` is the experiment's)."""

    name: str
    env_kwargs: dict[str, Any]
    #: (dx, dy) start offsets [m] added to the start position (block-field walks).
    start_offsets_m: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    #: Walk directions: +1 forward, -1 backward (start on the far platform, walk back).
    directions: tuple[int, ...] = (1,)
    #: Terrain seeds (random fields, rocks); None = the scenario's fixed terrain.
    terrain_seeds: tuple[int, ...] | None = None
    description: str = ""


@dataclass(frozen=True)
class Variant:
    """One concrete run of a scenario (before the policy is chosen)."""

    scenario: str
    label: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0


def _kw(name: str, seconds: float, **task_options: Any) -> dict[str, Any]:
    get_experiment(name)  # a suite names registered experiments only
    kw: dict[str, Any] = {"task": name, "episode_seconds": seconds}
    if task_options:
        kw["task_options"] = task_options
    return kw


def scenarios(quick: bool) -> dict[str, Scenario]:
    """The scenarios of a suite; ``quick`` shortens runs and uses fewer variants."""
    step_s = 10.0 if quick else 20.0
    walk_s = 20.0
    e1_offsets = ((0.0, 0.0),) if quick else ((0.0, 0.0), (0.025, 0.075), (0.05, -0.075))
    e1_dirs = (1,) if quick else (1, -1)
    random_seeds = tuple(TEST_TERRAIN_SEEDS[:1] if quick else TEST_TERRAIN_SEEDS[:5])
    rock_seeds = (0,) if quick else (0, 1, 2)
    out = [
        Scenario("height_step", _kw("height_step", step_s, **SHORT_STEP_HOLDS),
                 description="h_d steps around 0.123 m (§6.2.1)"),
        Scenario("roll_step", _kw("roll_step", step_s, **SHORT_STEP_HOLDS),
                 description="roll setpoint steps (§6.2.1)"),
        Scenario("pitch_step", _kw("pitch_step", step_s, **SHORT_STEP_HOLDS),
                 description="pitch setpoint steps (§6.2.1)"),
        Scenario("rocks", _kw("rocks", 5.0 if quick else 10.0),
                 terrain_seeds=rock_seeds, description="standing on seeded rocks, span 7 cm (§6.2.2)"),
        Scenario("balance_board", _kw("balance_board", 8.0 if quick else 20.0),
                 description="board tilted +-10.5/11.5 deg at <= 10.5 deg/s (§6.2.3)"),
        Scenario("walk_flat", _kw("walk_flat", 10.0 if quick else walk_s),
                 description="tripod gait at full speed on flat ground (§7.3.1)"),
        Scenario("walk_table_e1", _kw("walk_table_e1", walk_s), start_offsets_m=e1_offsets,
                 directions=e1_dirs, description="across the Table E.1 block field (§7.3.2)"),
        Scenario("walk_random_blocks", _kw("walk_random_blocks", walk_s),
                 terrain_seeds=random_seeds,
                 description="across held-out random block fields (Appendix E-2 method)"),
    ]
    return {s.name: s for s in out}


def gait_scenarios() -> dict[str, Scenario]:
    """The ``gaits`` suite: ``walk_table_e1_<gait>`` (forward and back) and
    ``walk_random_blocks_<gait>`` (three test-pool fields) per gait of :data:`GAITS`."""
    general = replace_nested(walking_params(), distribution__method="general")
    out = []
    for gait in GAITS:
        extra: dict[str, Any] = {"gait": gait}
        if gait != "tripod":
            extra["controller_params"] = general
        out.append(Scenario(f"walk_table_e1_{gait}", {**_kw("walk_table_e1", 20.0), **extra},
                            directions=(1, -1),
                            description=f"Table E.1 with the {gait} gait (§8.3.1)"))
        out.append(Scenario(f"walk_random_blocks_{gait}",
                            {**_kw("walk_random_blocks", 20.0), **extra},
                            terrain_seeds=tuple(TEST_TERRAIN_SEEDS[:3]),
                            description=f"held-out random fields with the {gait} gait"))
    return {s.name: s for s in out}


def force_source_scenarios() -> dict[str, Scenario]:
    """The ``force_sources`` suite (issue 18, §8.3.2/§8.3.3): the standing step tests, Table
    E.1 (forward) and three test-pool fields per foot force source of
    :data:`~hexapod_gym.episode.force_source.FORCE_SOURCES` (``<experiment>_<source>``): the
    3-axis sensors, their z axis only, and the two estimates from the servos' own registers."""
    from hexapod_gym.episode.force_source import FORCE_SOURCES

    out = []
    for source in FORCE_SOURCES:
        extra = {"force_source": source}
        for name in ("height_step", "roll_step", "pitch_step"):
            out.append(Scenario(f"{name}_{source}",
                                {**_kw(name, 20.0, **SHORT_STEP_HOLDS), **extra},
                                description=f"{name} on force source {source}"))
        out.append(Scenario(f"walk_table_e1_{source}", {**_kw("walk_table_e1", 20.0), **extra},
                            description=f"Table E.1 on force source {source}"))
        out.append(Scenario(f"walk_random_blocks_{source}",
                            {**_kw("walk_random_blocks", 20.0), **extra},
                            terrain_seeds=tuple(TEST_TERRAIN_SEEDS[:3]),
                            description=f"held-out random fields on force source {source}"))
    return {s.name: s for s in out}


SUITES = ("quick", "full", "gaits", "force_sources")
#: The walks across a block field: from the platform before it, or back from beyond it.
BLOCK_FIELD_WALKS = ("walk_table_e1", "walk_random_blocks")


def expand(suite: str, only: list[str] | None = None, repeats: int = 1,
           seed: int = 0) -> list[Variant]:
    """The concrete runs of ``suite`` (optionally only some scenarios), ``repeats`` seeds each.

    Raises ValueError for an unknown suite or scenario name (before anything is simulated).
    """
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; choose one of {SUITES}")
    table = {"gaits": gait_scenarios, "force_sources": force_source_scenarios}.get(
        suite, lambda: scenarios(quick=suite == "quick"))()
    names = list(table) if not only else list(only)
    unknown = [n for n in names if n not in table]
    if unknown:
        raise ValueError(f"unknown experiment(s) {unknown} in suite {suite!r}; known: {sorted(table)}")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    runs: list[Variant] = []
    for name in names:
        sc = table[name]
        seeds = sc.terrain_seeds if sc.terrain_seeds is not None else (None,)
        for terrain_seed in seeds:
            for dx, dy in sc.start_offsets_m:
                for direction in sc.directions:
                    for r in range(repeats):
                        kw = dict(sc.env_kwargs)
                        parts = []
                        if terrain_seed is not None:
                            kw["terrain_seed"] = int(terrain_seed)
                            parts.append(f"terrain{terrain_seed}")
                        if kw["task"] in BLOCK_FIELD_WALKS:
                            x0 = -BLOCK_START_X_M if direction > 0 else BLOCK_START_X_M
                            kw["start_xy_m"] = (x0 + direction * dx, dy)
                            kw["command"] = (direction * FULL_SPEED_M_S, 0.0, 0.0)
                            if direction < 0:
                                # The env's finish line is one-sided (+x): end a backward
                                # walk by time, once across the field and before the
                                # platform's end (1.3 m at ~0.1 m/s).
                                kw["finish_x_m"] = None
                                kw["episode_seconds"] = min(kw["episode_seconds"],
                                                            BACKWARD_WALK_S)
                            parts.append(("fwd" if direction > 0 else "back")
                                         + f"_dx{100 * dx:g}_dy{100 * dy:g}")
                        if repeats > 1:
                            parts.append(f"rep{r}")
                        runs.append(Variant(name, "_".join(parts), kw, seed + r))
    return runs
