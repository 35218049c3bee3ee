"""A task mixture for training: groups of robots, each group its own task (env keyword arguments).

The training set of a residual is more than block fields (issue 32): flat walking, standing and
the height / roll / pitch steps, rocks and slopes. A mixture gives each task a share of the
robots; the robots of one group share their env keyword arguments (the base ``env_kwargs``
with the group's over them), so each group is stepped by its own batched vector env (one
controller parameter set and mode per batch: a standing group and a walking group cannot share
one). In a hyperparameter file's pipeline section::

    hexapod_gym:
      PhantomXPosture-v0:
        task_mixture:                 # robots per group; their sum is n_envs
          - {name: blocks, robots: 20}                          # the entry's env_kwargs
          - {name: flat, robots: 4, env_kwargs: {task: walk_flat, terrain_seeds: null}}
          - {name: steps, robots: 8, env_kwargs: {task: height_step, terrain_seeds: null}}
          - {name: ladder, robots: 8, env_kwargs: {terrain: ladder_0},
             curriculum: {max_init_level: 3}}       # the terrain ladder's curriculum

A group's ``curriculum`` (the keyword arguments of
:class:`~hexapod_gym.envs.curriculum.LadderCurriculum`) moves each of its robots up and down
the terrain ladder by its walks (its terrain must be a ladder level, ``ladder_<k>``). An
override value of ``null`` removes the key (the env's default: the task's). Robots are
numbered group by group, so robot j is seeded ``seed + j`` as without a mixture, and the worker
processes split the numbered robots as :func:`~hexapod_gym.rl.vec_env.split_robots` does (a
process may hold parts of two groups: :func:`process_segments`). Every group must give the same
observation and action spaces (one policy acts on all of them), and correct the same base
controller (the run folder's params.json says which): the options of :data:`SHARED_KEYS`
belong in the base ``env_kwargs`` only.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

__all__ = ["SHARED_KEYS", "RobotGroup", "parse_task_mixture", "process_segments",
           "robot_group_names"]

#: Env options every group shares (the base env_kwargs only): they shape the observation or
#: the action, or name the base controller the residual corrects.
SHARED_KEYS = ("observation_history", "privileged_observations", "control_mode",
               "controller_params", "controller_mode")


@dataclass(frozen=True)
class RobotGroup:
    """``robots`` robots that run the env built from ``env_kwargs`` (the base's with the
    group's overrides over them); ``name`` labels the group's TensorBoard curves."""

    name: str
    robots: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    #: LadderCurriculum keyword arguments (None: no curriculum).
    curriculum: dict[str, Any] | None = None

    @property
    def vector_env_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of the group's vector env: the env's and the curriculum."""
        if self.curriculum is None:
            return dict(self.env_kwargs)
        return {**self.env_kwargs, "curriculum": dict(self.curriculum)}


def parse_task_mixture(value: Any, n_envs: int, env_kwargs: dict[str, Any],
                       source: str = "task_mixture") -> list[RobotGroup]:
    """The groups of a ``task_mixture`` entry (module docstring), checked: a non-empty list of
    ``{robots, name?, env_kwargs?, curriculum?}`` with robots >= 1 summing to ``n_envs``, unique names,
    overrides a dict that leaves :data:`SHARED_KEYS` alone and that the env accepts
    (:class:`~hexapod_gym.envs.config.EnvConfig`). ValueError naming the group otherwise."""
    from hexapod_gym.envs.config import EnvConfig

    if not isinstance(value, list) or not value:
        raise ValueError(f"{source}: task_mixture must be a non-empty list of "
                         f"{{robots, name, env_kwargs}} groups, got {value!r}")
    groups: list[RobotGroup] = []
    for k, item in enumerate(value):
        where = f"{source}: task_mixture group {k}"
        if not isinstance(item, dict):
            raise ValueError(f"{where} must be a mapping {{robots, name, env_kwargs}}, "  # noqa: TRY004 - a config file's value, as load_config's checks
                             f"got {item!r}")
        unknown = sorted(set(item) - {"robots", "name", "env_kwargs", "curriculum"})
        if unknown:
            raise ValueError(f"{where}: unknown keys {unknown} (robots, name, env_kwargs, "
                             f"curriculum)")
        robots = item.get("robots")
        if isinstance(robots, bool) or not isinstance(robots, int) or robots < 1:
            raise ValueError(f"{where}: robots must be an integer >= 1, got {robots!r}")
        overrides = item.get("env_kwargs") or {}
        if not isinstance(overrides, dict):
            raise ValueError(f"{where}: env_kwargs must be a mapping, "  # noqa: TRY004 - as above
                             f"got {overrides!r}")
        shared = sorted(set(overrides) & set(SHARED_KEYS))
        if shared:
            raise ValueError(f"{where}: {shared} shape the observation or action or name the "
                             f"base controller, which every group shares: set them in the "
                             f"entry's env_kwargs")
        name = item.get("name", overrides.get("task", env_kwargs.get("task", f"group{k}")))
        if not isinstance(name, str) or not name or "/" in name:
            raise ValueError(f"{where}: name must be a non-empty string without '/', "
                             f"got {name!r}")
        merged = {**env_kwargs, **overrides}
        merged = {key: v for key, v in merged.items()
                  if not (key in overrides and overrides[key] is None)}
        try:
            EnvConfig.from_kwargs(**merged)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{where} ({name}): {exc}") from None
        curriculum = _checked_curriculum(item.get("curriculum"), robots, merged,
                                         f"{where} ({name})")
        groups.append(RobotGroup(name, robots, merged, curriculum))
    names = [g.name for g in groups]
    if len(set(names)) != len(names):
        raise ValueError(f"{source}: task_mixture group names must be unique, got {names} "
                         f"(give each group a name)")
    total = sum(g.robots for g in groups)
    if total != n_envs:
        raise ValueError(f"{source}: task_mixture has {total} robots in all, n_envs is {n_envs}")
    return groups


def _checked_curriculum(value: Any, robots: int, env_kwargs: dict[str, Any],
                        where: str) -> dict[str, Any] | None:
    """A group's curriculum: None, or LadderCurriculum keyword arguments on a ladder terrain."""
    if value is None:
        return None
    from hexapod_gym.envs.curriculum import LadderCurriculum
    from hexapod_gym.terrain.registry import LADDER_TERRAINS

    if not isinstance(value, dict):
        raise ValueError(f"{where}: curriculum must be a mapping of LadderCurriculum keyword "  # noqa: TRY004 - a config file's value
                         f"arguments (max_init_level, seed, n_levels), got {value!r}")
    terrain = env_kwargs.get("terrain")
    if not isinstance(terrain, str) or terrain.removesuffix("_rigid") not in LADDER_TERRAINS:
        raise ValueError(f"{where}: a curriculum walks the terrain ladder: the group's terrain "
                         f"must be a ladder level (ladder_0 .. ladder_{len(LADDER_TERRAINS) - 1})"
                         f", got {terrain!r}")
    try:
        LadderCurriculum(robots, **value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{where}: curriculum: {exc}") from None
    return dict(value)


def process_segments(groups: Sequence[RobotGroup],
                     robots_per_process: Sequence[int]) -> list[list[tuple[int, dict[str, Any]]]]:
    """Each process's (robots, vector env kwargs) segments: the robots numbered group by group,
    process p holding the next ``robots_per_process[p]`` of them (parts of one or more
    groups; a curriculum is then one per part)."""
    if sum(robots_per_process) != sum(g.robots for g in groups):
        raise ValueError(f"robots_per_process {list(robots_per_process)} does not add up to the "
                         f"mixture's {sum(g.robots for g in groups)} robots")
    remaining = [[g.robots, g.vector_env_kwargs] for g in groups]
    out: list[list[tuple[int, dict[str, Any]]]] = []
    k = 0
    for count in robots_per_process:
        segments: list[tuple[int, dict[str, Any]]] = []
        while count > 0:
            take = min(count, remaining[k][0])
            segments.append((take, remaining[k][1]))
            remaining[k][0] -= take
            count -= take
            if remaining[k][0] == 0:
                k += 1
        out.append(segments)
    return out


def robot_group_names(groups: Sequence[RobotGroup]) -> list[str]:
    """The group name of each robot, in robot order."""
    return [g.name for g in groups for _ in range(g.robots)]
