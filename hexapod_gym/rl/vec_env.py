"""stable-baselines3 VecEnvs on the batched vector env: robots per process x processes.

* :class:`SB3VectorEnv` - an SB3 ``VecEnv`` on one
  :class:`~hexapod_gym.envs.vector.PhantomXVectorEnv` (N robots in this process, one batched
  controller). SB3's conventions: ``step`` returns (obs, rewards, dones, infos) with infos a
  list of the robots' own info dicts; a robot whose episode ends is reset in the same step
  (the vector env runs with ``autoreset_mode=SAME_STEP``), its info holds the last observation
  as ``terminal_observation`` and ``TimeLimit.truncated`` (truncated and not terminated), and
  the Monitor statistics ``episode`` = {"r": return, "l": length in control periods, "t": wall
  seconds since the start}, which SB3's logger reads (the robots are not Monitor-wrapped).
* :class:`GroupedVecEnv` - several SB3VectorEnvs in this process, each its own env keyword
  arguments (a task mixture's groups, :mod:`hexapod_gym.rl.mixture`), as one VecEnv.
* :class:`MultiProcessVecEnv` - P worker processes, each an SB3VectorEnv (or GroupedVecEnv) of
  k robots, concatenated into one VecEnv of P x k robots (:func:`make_robot_vec_env` builds
  any of them).

Seeds follow SB3: ``seed(s)`` gives robot j (over all processes) the seed s + j at the next
``reset``, as SB3's DummyVecEnv / SubprocVecEnv of single envs do; every robot's trajectory is
then the single env's reset with that seed, whatever the split into processes.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    CloudpickleWrapper,
    VecEnv,
    VecEnvIndices,
    VecEnvStepReturn,
)

from hexapod_gym.envs.vector import PhantomXVectorEnv
from hexapod_gym.rl.mixture import RobotGroup, process_segments

__all__ = ["GroupedVecEnv", "MultiProcessVecEnv", "SB3VectorEnv", "make_robot_vec_env",
           "split_robots"]


class SB3VectorEnv(VecEnv):
    """SB3 VecEnv of N robots stepped in this process by one PhantomXVectorEnv.

    num_envs: robots N. action_repeat, controller, curriculum: as PhantomXVectorEnv.
    **env_kwargs: PhantomXPostureEnv keyword arguments (the same for every robot).
    """

    def __init__(self, num_envs: int, *, action_repeat: int = 1, controller: str = "auto",
                 curriculum: dict[str, Any] | None = None, **env_kwargs: Any) -> None:
        self.vec = PhantomXVectorEnv(num_envs, autoreset_mode=AutoresetMode.SAME_STEP,
                                     action_repeat=action_repeat, controller=controller,
                                     copy=False, curriculum=curriculum, **env_kwargs)
        self.vec.batch_infos = False
        self.render_mode = self.vec.render_mode
        super().__init__(num_envs, self.vec.single_observation_space,
                         self.vec.single_action_space)
        self._returns = np.zeros(num_envs)
        self._t0 = time.perf_counter()
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        opts = self._options
        if all(o == opts[0] for o in opts):
            options = dict(opts[0]) or None
        elif all(set(o) == {"terrain_seed"} for o in opts):
            options = {"terrain_seed": [o["terrain_seed"] for o in opts]}
        else:
            raise ValueError(f"reset options must be the same for every robot (or each only a "
                             f"terrain_seed), got {opts}")
        obs, _ = self.vec.reset(seed=list(self._seeds), options=options)
        self.reset_infos = [dict(i) for i in self.vec.robot_infos]
        self._returns[:] = 0.0
        self._reset_seeds()
        self._reset_options()
        return obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() before step_wait()")
        actions, self._actions = self._actions, None
        obs, rewards, terminated, truncated, _ = self.vec.step(actions)
        dones = terminated | truncated
        self._returns += rewards
        infos: list[dict[str, Any]] = []
        for i in range(self.num_envs):
            final = self.vec.robot_finals[i]
            if final is None:
                info = dict(self.vec.robot_infos[i])
                info["TimeLimit.truncated"] = False
            else:
                last_obs, last_info = final
                info = dict(last_info)
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                info["terminal_observation"] = last_obs
                steps = round(last_info["time_s"] / self.vec.envs[i].dt)
                info["episode"] = {"r": round(float(self._returns[i]), 6), "l": int(steps),
                                   "t": round(time.perf_counter() - self._t0, 6)}
                self.reset_infos[i] = dict(self.vec.robot_infos[i])
                self._returns[i] = 0.0
            infos.append(info)
        return obs.copy(), rewards, dones, infos

    def close(self) -> None:
        self.vec.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.vec.render()
        return list(frames) if frames is not None else [None] * self.num_envs

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.vec.envs[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for i in self._get_indices(indices):
            setattr(self.vec.envs[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        return [getattr(self.vec.envs[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        # The robots are bare PhantomXPostureEnvs (the action repeat is the vector env's).
        return [False for _ in self._get_indices(indices)]


class GroupedVecEnv(VecEnv):
    """Several SB3VectorEnvs stepped in this process as one VecEnv, robots numbered group by
    group: a task mixture's groups (:mod:`hexapod_gym.rl.mixture`), each its own batched vector
    env (its own controller parameter set and mode).

    segments: (robots, env_kwargs) per group. action_repeat, controller: as SB3VectorEnv.
    Every group must give the same observation and action spaces (ValueError otherwise).
    """

    def __init__(self, segments: Sequence[tuple[int, dict[str, Any]]], *,
                 action_repeat: int = 1, controller: str = "auto") -> None:
        if not segments:
            raise ValueError("GroupedVecEnv needs at least one (robots, env_kwargs) segment")
        self.groups: list[SB3VectorEnv] = []
        try:
            for n, kwargs in segments:
                self.groups.append(SB3VectorEnv(int(n), action_repeat=action_repeat,
                                                controller=controller, **kwargs))
        except BaseException:
            self.close()
            raise
        first = self.groups[0]
        for k, g in enumerate(self.groups[1:], start=1):
            if g.observation_space != first.observation_space or \
                    g.action_space != first.action_space:
                self.close()
                raise ValueError(
                    f"task mixture group {k} ({segments[k][1].get('task')}) has observation "
                    f"space {g.observation_space.shape} and action space "
                    f"{g.action_space.shape}, group 0 ({segments[0][1].get('task')}) "
                    f"{first.observation_space.shape} and {first.action_space.shape}: one "
                    f"policy acts on every group")
        self.offsets = np.cumsum([0, *(g.num_envs for g in self.groups)])
        self.render_mode = first.render_mode
        super().__init__(int(self.offsets[-1]), first.observation_space, first.action_space)

    def _split(self, indices: VecEnvIndices) -> dict[int, list[int]]:
        return split_indices(self.offsets, self._get_indices(indices))

    def reset(self) -> np.ndarray:
        obs = []
        for g, env in enumerate(self.groups):
            a, b = self.offsets[g], self.offsets[g + 1]
            env._seeds, env._options = list(self._seeds[a:b]), list(self._options[a:b])
            obs.append(env.reset())
        self.reset_infos = [i for env in self.groups for i in env.reset_infos]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate(obs)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for g, env in enumerate(self.groups):
            env.step_async(actions[self.offsets[g]:self.offsets[g + 1]])

    def step_wait(self) -> VecEnvStepReturn:
        results = [env.step_wait() for env in self.groups]
        self.reset_infos = [i for env in self.groups for i in env.reset_infos]
        return (np.concatenate([r[0] for r in results]), np.concatenate([r[1] for r in results]),
                np.concatenate([r[2] for r in results]), [i for r in results for i in r[3]])

    def close(self) -> None:
        for env in self.groups:
            env.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [f for env in self.groups for f in env.get_images()]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [v for g, idx in self._split(indices).items()
                for v in self.groups[g].get_attr(attr_name, idx)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for g, idx in self._split(indices).items():
            self.groups[g].set_attr(attr_name, value, idx)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        return [v for g, idx in self._split(indices).items()
                for v in self.groups[g].env_method(method_name, *method_args, indices=idx,
                                                   **method_kwargs)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


# ---------------------------------------------------------------------- processes
def _worker(remote, parent_remote, fn_wrapper: CloudpickleWrapper) -> None:
    parent_remote.close()
    try:
        env: SB3VectorEnv = fn_wrapper.var()
    except Exception as exc:  # noqa: BLE001 - a bad env kwarg: re-raised in the parent
        remote.send(("error", exc))
        remote.close()
        return
    try:
        while True:
            try:
                cmd, data = remote.recv()
            except EOFError:
                break
            try:
                if cmd == "step":
                    env.step_async(data)
                    remote.send(("ok", (*env.step_wait(), env.reset_infos)))
                elif cmd == "reset":
                    seeds, options = data
                    env._seeds, env._options = list(seeds), list(options)
                    remote.send(("ok", (env.reset(), env.reset_infos)))
                elif cmd == "get_spaces":
                    remote.send(("ok", (env.observation_space, env.action_space, env.num_envs,
                                        env.render_mode)))
                elif cmd == "get_attr":
                    remote.send(("ok", env.get_attr(data[0], data[1])))
                elif cmd == "set_attr":
                    remote.send(("ok", env.set_attr(data[0], data[1], data[2])))
                elif cmd == "env_method":
                    name, args, kwargs, idx = data
                    remote.send(("ok", env.env_method(name, *args, indices=idx, **kwargs)))
                elif cmd == "get_images":
                    remote.send(("ok", env.get_images()))
                elif cmd == "close":
                    remote.send(("ok", None))
                    break
                else:
                    raise NotImplementedError(f"worker command {cmd!r}")
            except Exception as exc:  # noqa: BLE001 - sent back and re-raised in the parent
                remote.send(("error", exc))
    except KeyboardInterrupt:
        pass
    finally:
        env.close()
        remote.close()


class MultiProcessVecEnv(VecEnv):
    """One VecEnv of several worker processes, each stepping an SB3VectorEnv of its robots.

    robots_per_process: robots in each process, e.g. [4, 4, 4, 4] (:func:`split_robots`).
    start_method: multiprocessing start method ("forkserver" default, as training uses).
    action_repeat, controller, **env_kwargs: for every SB3VectorEnv.
    groups: a task mixture (:class:`~hexapod_gym.rl.mixture.RobotGroup` list) instead of
        ``env_kwargs``: the robots numbered group by group, each process its share of them
        (:func:`~hexapod_gym.rl.mixture.process_segments`).
    The robots are numbered process by process; an exception in a worker is re-raised here.
    """

    def __init__(self, robots_per_process: Sequence[int], *, start_method: str = "forkserver",
                 action_repeat: int = 1, controller: str = "auto",
                 groups: Sequence[RobotGroup] | None = None, **env_kwargs: Any) -> None:
        counts = [int(k) for k in robots_per_process]
        if not counts or min(counts) < 1:
            raise ValueError(f"robots_per_process must list >= 1 robots per process, "
                             f"got {robots_per_process!r}")
        if groups is not None and env_kwargs:
            raise ValueError("give the env keyword arguments or the mixture's groups (each "
                             "holds its own), not both")
        segments = (process_segments(groups, counts) if groups is not None
                    else [[(k, env_kwargs)] for k in counts])
        self.counts = counts
        self.offsets = np.cumsum([0, *counts])
        self.waiting = False
        self.closed = False
        ctx = mp.get_context(start_method)
        self.remotes, work_remotes = zip(*[ctx.Pipe() for _ in counts], strict=True)
        self.processes = []
        for work, remote, segs in zip(work_remotes, self.remotes, segments, strict=True):
            fn = _SB3VectorEnvFactory(segs, action_repeat, controller)
            proc = ctx.Process(target=_worker, args=(work, remote, CloudpickleWrapper(fn)),
                               daemon=True)
            proc.start()
            self.processes.append(proc)
            work.close()
        try:
            obs_space, act_space, _, render_mode = self._call(0, "get_spaces", None)
        except BaseException:
            for remote in self.remotes:
                remote.close()
            for proc in self.processes:
                proc.join(timeout=30)
                if proc.is_alive():
                    proc.terminate()
            self.closed = True
            raise
        self.render_mode = render_mode
        super().__init__(int(sum(counts)), obs_space, act_space)

    def _recv(self, p: int) -> Any:
        status, value = self.remotes[p].recv()
        if status == "error":
            raise value
        return value

    def _call(self, p: int, cmd: str, data: Any) -> Any:
        self.remotes[p].send((cmd, data))
        return self._recv(p)

    def _split(self, indices: VecEnvIndices) -> dict[int, list[int]]:
        return split_indices(self.offsets, self._get_indices(indices))

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        for p, remote in enumerate(self.remotes):
            a, b = self.offsets[p], self.offsets[p + 1]
            remote.send(("reset", (self._seeds[a:b], self._options[a:b])))
        results = [self._recv(p) for p in range(len(self.remotes))]
        self.reset_infos = [i for _, infos in results for i in infos]
        self._reset_seeds()
        self._reset_options()
        return np.concatenate([obs for obs, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions)
        for p, remote in enumerate(self.remotes):
            remote.send(("step", actions[self.offsets[p]:self.offsets[p + 1]]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        results = [self._recv(p) for p in range(len(self.remotes))]
        self.waiting = False
        obs = np.concatenate([r[0] for r in results])
        rewards = np.concatenate([r[1] for r in results])
        dones = np.concatenate([r[2] for r in results])
        infos = [i for r in results for i in r[3]]
        self.reset_infos = [i for r in results for i in r[4]]
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self.closed:
            return
        if self.waiting:
            for p in range(len(self.remotes)):
                with contextlib.suppress(Exception):  # closing anyway: a failed worker too
                    self._recv(p)
        for p, remote in enumerate(self.remotes):
            try:
                self._call(p, "close", None)
            except (EOFError, BrokenPipeError, OSError):
                pass
        for proc in self.processes:
            proc.join(timeout=30)
        for remote in self.remotes:
            remote.close()
        self.closed = True

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [f for p in range(len(self.remotes)) for f in self._call(p, "get_images", None)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [v for p, idx in self._split(indices).items()
                for v in self._call(p, "get_attr", (attr_name, idx))]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for p, idx in self._split(indices).items():
            self._call(p, "set_attr", (attr_name, value, idx))

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        return [v for p, idx in self._split(indices).items()
                for v in self._call(p, "env_method", (method_name, method_args, method_kwargs,
                                                      idx))]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper],
                       indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def split_indices(offsets: np.ndarray, indices) -> dict[int, list[int]]:
    """{part: [index within the part]} of global robot ``indices``, the parts' robots starting
    at ``offsets`` (cumulative counts, 0 first): the groups of a GroupedVecEnv, the processes
    of a MultiProcessVecEnv."""
    out: dict[int, list[int]] = {}
    for j in indices:
        k = int(np.searchsorted(offsets, j, side="right") - 1)
        out.setdefault(k, []).append(int(j - offsets[k]))
    return out


class _SB3VectorEnvFactory:
    """Picklable constructor of a worker's VecEnv: an SB3VectorEnv of its one (robots,
    env_kwargs) segment, a GroupedVecEnv of several."""

    def __init__(self, segments: Sequence[tuple[int, dict[str, Any]]], action_repeat: int,
                 controller: str) -> None:
        self.segments = [(int(n), dict(kw)) for n, kw in segments]
        self.action_repeat, self.controller = action_repeat, controller

    def __call__(self) -> VecEnv:
        return _segments_vec_env(self.segments, self.action_repeat, self.controller)


def _segments_vec_env(segments: Sequence[tuple[int, dict[str, Any]]], action_repeat: int,
                      controller: str) -> VecEnv:
    if len(segments) == 1:
        (n, kwargs), = segments
        return SB3VectorEnv(n, action_repeat=action_repeat, controller=controller, **kwargs)
    return GroupedVecEnv(segments, action_repeat=action_repeat, controller=controller)


def split_robots(n_envs: int, robots_per_process: int) -> list[int]:
    """Robots of each process: ``n_envs`` robots, at most ``robots_per_process`` per process,
    spread as evenly as possible (e.g. 10, 4 -> [4, 3, 3])."""
    if n_envs < 1 or robots_per_process < 1:
        raise ValueError(f"n_envs and robots_per_process must be >= 1, got {n_envs}, "
                         f"{robots_per_process}")
    processes = -(-n_envs // robots_per_process)
    base, extra = divmod(n_envs, processes)
    return [base + (1 if p < extra else 0) for p in range(processes)]


def make_robot_vec_env(
    n_envs: int,
    seed: int | None,
    env_kwargs: dict[str, Any] | None = None,
    robots_per_process: int | None = None,
    subprocess: bool = True,
    action_repeat: int = 1,
    controller: str = "auto",
    groups: Sequence[RobotGroup] | None = None,
) -> VecEnv:
    """``n_envs`` PhantomX robots as one SB3 VecEnv: ``robots_per_process`` robots per worker
    process (None: all in one), or all in this process when ``subprocess`` is False or one
    process would do. Robot j is seeded ``seed + j`` at the first reset. ``groups``: a task
    mixture (:mod:`hexapod_gym.rl.mixture`; its robots must number ``n_envs``), each group's
    robots with their own env keyword arguments (``env_kwargs`` is then unused)."""
    if groups is None:  # one group: every robot the same env
        groups = [RobotGroup("all", n_envs, dict(env_kwargs or {}))]
    elif sum(g.robots for g in groups) != n_envs:
        raise ValueError(f"the task mixture has {sum(g.robots for g in groups)} robots, "
                         f"n_envs is {n_envs}")
    counts = split_robots(n_envs, n_envs if robots_per_process is None
                          else int(robots_per_process))
    if subprocess and len(counts) > 1:
        venv: VecEnv = MultiProcessVecEnv(counts, action_repeat=action_repeat,
                                          controller=controller, groups=groups)
    else:
        venv = _segments_vec_env([(g.robots, g.vector_env_kwargs) for g in groups],
                                 action_repeat, controller)
    venv.seed(seed)
    return venv
