"""``PhantomXVectorEnv``: N simulated PhantomX robots stepped in one process, a native
:class:`gymnasium.vector.VectorEnv` (Gymnasium 1.x API).

Each robot is a :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv` built from the
same keyword arguments, with its own :class:`~hexapod_gym.backends.sim.SimBackend` (its own
PyBullet world), terrain, task and observation builder: per robot, the observation, action,
reward, termination, truncation and ``info`` are exactly the single env's, bit for bit (the
vector env composes the single env's pieces rather than copying its logic). What the vector
env adds is the batch: one action array (N, 6) or (N, 18) in, batched results out, one
controller for all N robots (``controller="batch"``, the default for N > 1:
:class:`~hexapod_gym.control.batch.BatchPostureController`, the Figure 7.4 blocks with a
leading robot axis; ``controller="scalar"``: each robot's own PostureController), and an
optional action repeat done for all robots in lock step.

With ``backend="mujoco"`` the N simulations step at once
(:class:`~hexapod_gym.backends.mujoco_batch.MujocoRobots`), and the episode layer after them -
the observation, reward terms, fall and crossing tests, running metrics and info of each robot
- runs for all stepping robots at once through the numba kernels of
:mod:`hexapod_gym.core.episode` (``batched_episode=True``; :class:`_BatchedEpisodes`), bit for
bit what each robot's own :meth:`PhantomXPostureEnv._end_period` gives
(``tests/envs/test_vector_batched_episode.py``).

One PyBullet world per robot: N robots in one world step no faster per robot (PyBullet's cost
is per body and contact, ``python -m hexapod_gym.perf.vector_speed --one-world``), and the
backend builds one robot per world.

Seeds: ``reset(seed=s)`` seeds robot i with ``s + i`` (as :class:`gymnasium.vector.SyncVectorEnv`
does); a list gives one seed per robot; None draws fresh ones. Each robot's terrain (random
block fields), domain randomisation draws and backend seed come from its own seed, so robot i
of a vector env reset with ``s`` runs exactly the single env reset with ``s + i``.

Autoreset (``autoreset_mode``, ``metadata["autoreset_mode"]``)
-------------------------------------------------------------
``NEXT_STEP`` (default, Gymnasium 1.x's convention): when robot i's episode ends on a step
(``terminations[i] or truncations[i]``), that step returns its last observation and info
(with ``episode_metrics``) as usual; on the *next* ``step`` robot i is reset instead of stepped
- its action is ignored, its reward is 0.0, terminated and truncated False, and its
observation and info are those of ``reset()`` (no seed: its generator goes on). The other
robots step normally.

``SAME_STEP``: robot i is reset in the step that ends its episode; the step returns the new
episode's first observation and reset info, with the last observation in
``infos["final_obs"][i]`` and the last info in ``infos["final_info"]`` (masked by
``infos["_final_obs"]``, ``infos["_final_info"]``), as SyncVectorEnv. The SB3 adapter
(:mod:`hexapod_gym.rl.vec_env`) uses this mode.

``DISABLED``: no autoreset; call ``reset(options={"reset_mask": mask})`` for the robots that
are done (stepping a done robot raises RuntimeError).

Infos are Gymnasium 1.x's dict of arrays: every key of the single env's info is an array over
the robots with a boolean ``_key`` mask of the robots that have it (``episode_metrics`` only
on the robots whose episode ended); nested dicts (``metrics``, ``episode_metrics``) likewise.

``episode_metrics["sim_s_per_wall_s"]`` is each robot's simulated time over the wall time since
its reset, so in the vector env it counts the other robots' share of the process too.

Actions are checked for the whole batch before anything moves: a wrong shape or a NaN / inf
entry raises ValueError naming the robot index (also for a robot about to be autoreset, whose
action is otherwise ignored). Values outside [-1, 1] are clipped per robot, as the single env.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from copy import deepcopy
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv

__all__ = ["CONTROLLERS", "PhantomXVectorEnv"]

#: Controller implementations of the vector env in residual mode ("auto": batch for N > 1).
CONTROLLERS = ("auto", "batch", "scalar")


class PhantomXVectorEnv(VectorEnv):
    """N PhantomX robots in one process, a Gymnasium 1.x vector env.

    num_envs: number of robots N >= 1.
    autoreset_mode: ``AutoresetMode`` or its value ("NextStep" (default), "SameStep",
        "Disabled"); see the module docstring.
    action_repeat: control periods (10 ms each) per ``step``, the action held, rewards and the
        ``reward_*`` info terms summed, stopping at a robot's episode end - exactly
        :class:`hexapod_gym.rl.wrappers.ActionRepeat` on each robot, done in lock step.
    controller: "batch" (one :class:`~hexapod_gym.control.batch.BatchPostureController` for
        all robots), "scalar" (each robot's own PostureController) or "auto" (default: batch
        for N > 1, scalar for N = 1, where the batch has nothing to amortise its per-call
        cost over); residual mode only (servo mode runs no controller). All give the same
        results bit for bit.
    copy: return copies of the observation buffer (True, default) or the buffer itself.
    batched_physics: with ``backend="mujoco"``, step the N simulations at once
        (:class:`~hexapod_gym.backends.mujoco_batch.MujocoRobots`, the default) or one
        MujocoBackend per robot (False; the same trajectories, bit for bit, slower).
    batched_episode: with the batched physics, run the episode layer (observation, reward,
        termination, metrics, info) of all stepping robots at once through the kernels of
        :mod:`hexapod_gym.core.episode` (True, the default) or robot by robot (False); the
        same results bit for bit. A robot with a setpoint schedule still to apply or an
        estimated force source keeps the per-robot path for that episode.
    **env_kwargs: the keyword arguments of :class:`PhantomXPostureEnv`, the same for every
        robot (``render_mode="human"`` only with N = 1).
    """

    def __init__(
        self,
        num_envs: int = 1,
        *,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        action_repeat: int = 1,
        controller: str = "auto",
        copy: bool = True,
        batched_physics: bool = True,
        batched_episode: bool = True,
        **env_kwargs: Any,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or \
                num_envs < 1:
            raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if isinstance(action_repeat, bool) or not isinstance(action_repeat, (int, np.integer)) \
                or action_repeat < 1:
            raise ValueError(f"action_repeat must be an integer >= 1, got {action_repeat!r}")
        if controller not in CONTROLLERS:
            raise ValueError(f"controller must be one of {CONTROLLERS}, got {controller!r}")
        try:
            self.autoreset_mode = (autoreset_mode if isinstance(autoreset_mode, AutoresetMode)
                                   else AutoresetMode(autoreset_mode))
        except ValueError:
            raise ValueError(f"autoreset_mode must be one of "
                             f"{[m.value for m in AutoresetMode]}, got {autoreset_mode!r}") \
                from None
        if env_kwargs.get("render_mode") == "human" and num_envs > 1:
            raise ValueError("render_mode='human' opens one GUI window: only with num_envs=1; "
                             "use render_mode='rgb_array' for N robots")
        if env_kwargs.get("backend") == "real" and num_envs > 1:
            raise ValueError("backend='real' is the one robot of backend_config: only with "
                             "num_envs=1")
        self.num_envs = int(num_envs)
        self.action_repeat = int(action_repeat)
        self.copy = bool(copy)
        self.env_kwargs = dict(env_kwargs)
        self.envs: list[PhantomXPostureEnv] = []
        try:
            for _ in range(self.num_envs):
                self.envs.append(PhantomXPostureEnv(**env_kwargs))
        except BaseException:
            for env in self.envs:
                env.close()
            raise
        first = self.envs[0]
        #: backend="mujoco": the N robots' MuJoCo simulations, stepped at once
        #: (:class:`~hexapod_gym.backends.mujoco_batch.MujocoRobots`); each env's backend is
        #: one of its robots. None on PyBullet (one world per robot).
        self.mujoco_robots = None
        if env_kwargs.get("backend") == "mujoco" and batched_physics:
            from hexapod_gym.backends.mujoco_batch import MujocoRobots

            try:
                self.mujoco_robots = MujocoRobots(self.num_envs, first.sim_config)
            except BaseException:
                for env in self.envs:
                    env.close()
                raise
            for env, robot in zip(self.envs, self.mujoco_robots.robots):
                env._slot.backend = robot  # the env's reset reconfigures and resets it
        self.control_mode = first.control_mode
        self.metadata = dict(first.metadata)
        self.metadata["autoreset_mode"] = self.autoreset_mode
        # One step is action_repeat control periods and render() gives a frame per step, so
        # frames come at the env's rate / action_repeat (as hexapod_gym.rl.wrappers.ActionRepeat).
        fps = self.metadata.get("render_fps")
        if fps is not None and self.action_repeat > 1:
            self.metadata["render_fps"] = (fps // self.action_repeat if isinstance(fps, int)
                                           and fps % self.action_repeat == 0
                                           else fps / self.action_repeat)
        self.render_mode = first.render_mode
        self.observation_slices = first.observation_slices
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        #: Control period of one env step [s] (action_repeat periods of 10 ms).
        self.dt = first.dt * self.action_repeat

        if controller == "auto":
            controller = "batch" if self.num_envs > 1 else "scalar"
        self.controller_kind = controller if self.control_mode == "residual" else None
        self.batch_controller = None
        if self.controller_kind == "batch":
            from hexapod_gym.control.batch import BatchPostureController

            self.batch_controller = BatchPostureController(
                first.controller_params, first.controller_mode, first.control_period_s,
                self.num_envs)
            for i, env in enumerate(self.envs):
                env.controller = self.batch_controller.robot(i)

        #: The batched episode layer of the MuJoCo robots (None: each robot's own).
        self.batched_episodes = (_BatchedEpisodes(self)
                                 if self.mujoco_robots is not None and batched_episode else None)
        self._observations = create_empty_array(self.single_observation_space,
                                                n=self.num_envs, fn=np.zeros)
        self._env_obs: list[np.ndarray | None] = [None] * self.num_envs
        self._rewards = np.zeros(self.num_envs, dtype=np.float64)
        self._terminations = np.zeros(self.num_envs, dtype=np.bool_)
        self._truncations = np.zeros(self.num_envs, dtype=np.bool_)
        self._autoreset_envs = np.zeros(self.num_envs, dtype=np.bool_)
        self._needs_reset = np.ones(self.num_envs, dtype=np.bool_)
        #: Each robot's own info dict of the last reset / step (the single env's, unbatched),
        #: and on the robots whose episode ended in the last SAME_STEP step their
        #: (final observation, final info); None elsewhere.
        self.robot_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        self.robot_finals: list[tuple[np.ndarray, dict[str, Any]] | None] = [None] * self.num_envs
        #: Build Gymnasium's batched infos (dict of arrays with masks); False returns {} and
        #: leaves the per-robot infos in ``robot_infos`` only (what the SB3 adapter reads).
        self.batch_infos = True

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ):
        """Reset every robot (or those of ``options["reset_mask"]``, a (N,) bool array).

        seed: None (fresh seeds), an int s (robot i gets s + i) or one seed per robot.
        options: the single env's reset options, the same for every robot, except that
            ``terrain_seed`` may also be a sequence of N terrain seeds (one per robot);
            ``reset_mask`` selects the robots to reset.
        Returns the batched observations (N, obs_dim) and the infos (dict of arrays).
        """
        self._check_open()
        n = self.num_envs
        if seed is None:
            seeds: list[int | None] = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: one per robot: expected {n} seeds, got {len(seeds)}")
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=np.bool_)
        else:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
                raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape "
                                 f"({n},), got {mask!r}")
            if not mask.any():
                raise ValueError("options['reset_mask'] selects no robot")
        per_robot = [dict(options) for _ in range(n)]
        ts = options.get("terrain_seed")
        if ts is not None and not isinstance(ts, (int, np.integer)):
            ts = list(ts)
            if len(ts) != n:
                raise ValueError(f"options['terrain_seed']: one per robot: expected {n}, "
                                 f"got {len(ts)}")
            for i in range(n):
                per_robot[i]["terrain_seed"] = ts[i]
        got: list[dict[str, Any] | None] = [None] * n
        for i in np.flatnonzero(mask):
            obs, info = self._reset_robot(i, seed=seeds[i], options=per_robot[i] or None)
            self._env_obs[i] = obs
            self.robot_infos[i] = got[i] = info
            self.robot_finals[i] = None
        infos = self._batch_infos(got) if self.batch_infos else {}
        self._terminations[mask] = False
        self._truncations[mask] = False
        self._autoreset_envs[mask] = False
        self._needs_reset[mask] = False
        self._observations = concatenate(self.single_observation_space,
                                         self._obs_list(), self._observations)
        return (deepcopy(self._observations) if self.copy else self._observations), infos

    def _reset_robot(self, i: int, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        """Robot i's env reset, its episode taken into the batched episode layer."""
        out = self.envs[i].reset(**kwargs)
        if self.batched_episodes is not None:
            self.batched_episodes.load(i)
        return out

    def _obs_list(self) -> list[np.ndarray]:
        return [o if o is not None else np.zeros(self.single_observation_space.shape,
                                                 self.single_observation_space.dtype)
                for o in self._env_obs]

    # ------------------------------------------------------------------ step
    def step(self, actions):
        """One step of every robot (``action_repeat`` control periods); see the module
        docstring for the autoreset convention. Returns (obs (N, obs_dim) float32, rewards (N,)
        float64, terminations (N,) bool, truncations (N,) bool, infos)."""
        self._check_open()
        a = self._check_actions(actions)
        n = self.num_envs
        mode = self.autoreset_mode
        if mode == AutoresetMode.NEXT_STEP:
            resetting = self._autoreset_envs.copy()
        else:
            resetting = np.zeros(n, dtype=np.bool_)
        pending = self._needs_reset & ~resetting
        if pending.any():
            raise RuntimeError(
                f"robot(s) {np.flatnonzero(pending).tolist()} need reset() before step() (not "
                f"begun, or autoreset_mode={mode.value}: reset them with options['reset_mask'])")
        stepping = [i for i in range(n) if not resetting[i]]
        results = self._step_robots(stepping, a)
        step_infos: list[dict[str, Any] | None] = [None] * n
        finals: list[dict[str, Any] | None] = [None] * n
        for i in range(n):
            self.robot_finals[i] = None
            if resetting[i]:
                self._env_obs[i], info = self._reset_robot(i)
                self._rewards[i] = 0.0
                self._terminations[i] = False
                self._truncations[i] = False
                self._needs_reset[i] = False
            else:
                obs, reward, term, trunc, info = results[i]
                self._env_obs[i] = obs
                self._rewards[i] = reward
                self._terminations[i] = term
                self._truncations[i] = trunc
                if term or trunc:
                    self._needs_reset[i] = True
                    if mode == AutoresetMode.SAME_STEP:
                        self.robot_finals[i] = (obs, info)
                        finals[i] = {"final_obs": obs, "final_info": info}
                        self._env_obs[i], info = self._reset_robot(i)
                        self._needs_reset[i] = False
            self.robot_infos[i] = step_infos[i] = info
        infos: dict[str, Any] = {}
        if self.batch_infos:
            if any(f is not None for f in finals):
                infos = self._batch_infos(finals)
            infos.update(self._batch_infos(step_infos))
        self._observations = concatenate(self.single_observation_space,
                                         self._obs_list(), self._observations)
        self._autoreset_envs = np.logical_or(self._terminations, self._truncations)
        return ((deepcopy(self._observations) if self.copy else self._observations),
                np.copy(self._rewards), np.copy(self._terminations), np.copy(self._truncations),
                infos)

    def _step_robots(self, robots: list[int], actions: np.ndarray) -> dict[int, tuple]:
        """``action_repeat`` control periods of ``robots`` in lock step (those whose episode
        ends stop there), as ActionRepeat on each: rewards and scalar ``reward_*`` terms summed,
        the last period's info otherwise."""
        totals = {i: 0.0 for i in robots}
        sums: dict[int, dict[str, float]] = {i: {} for i in robots}
        last: dict[int, tuple] = {}
        active = list(robots)
        for _ in range(self.action_repeat):
            if not active:
                break
            if self.batch_controller is not None:
                self.batch_controller.step_robots(
                    active, [self.envs[i] for i in active], [actions[i] for i in active])
            still = []
            batched: dict[int, tuple] = {}
            if self.mujoco_robots is not None:  # the N simulations advance at once
                for i in active:
                    self.envs[i]._begin_period(actions[i])
                self.mujoco_robots.step(active)
                eps = self.batched_episodes
                if eps is not None:
                    fast = [i for i in active if eps.ready(i)]
                    if fast:
                        batched = eps.end_period(fast)
            for i in active:
                if i in batched:
                    obs, reward, term, trunc, info = batched[i]
                elif self.mujoco_robots is not None:
                    obs, reward, term, trunc, info = self.envs[i]._end_period()
                else:
                    obs, reward, term, trunc, info = self.envs[i].step(actions[i])
                last[i] = (obs, reward, term, trunc, info)
                if self.action_repeat > 1:
                    totals[i] += float(reward)
                    s = sums[i]
                    for k, v in info.items():
                        if k.startswith("reward_") and np.isscalar(v):
                            s[k] = s.get(k, 0.0) + float(v)
                if not (term or trunc):
                    still.append(i)
            active = still
        if self.action_repeat == 1:
            return last
        return {i: (obs, totals[i], term, trunc, {**info, **sums[i]})
                for i, (obs, _, term, trunc, info) in last.items()}

    def _check_actions(self, actions) -> np.ndarray:
        shape = self.action_space.shape
        try:
            a = np.asarray(actions, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"actions must be numeric with shape {shape} "
                             f"(num_envs, action size): {exc}") from None
        if a.shape != shape:
            hint = ""
            if a.ndim == 2 and a.shape[0] == shape[0]:
                hint = f" (every robot's action must have shape {shape[1:]})"
            elif a.ndim >= 1 and a.shape[0] != shape[0]:
                hint = f" (one row per robot: num_envs={shape[0]})"
            raise ValueError(f"actions must have shape {shape} ({self.control_mode} mode), "
                             f"got {a.shape}{hint}")
        finite = np.isfinite(a).all(axis=1)
        if not finite.all():
            bad = np.flatnonzero(~finite).tolist()
            raise ValueError(f"actions of robot {bad[0] if len(bad) == 1 else bad} contain NaN "
                             f"or inf: {a[bad[0]]}")
        return a

    # ------------------------------------------------------------------ infos
    def _batch_infos(self, infos: Sequence[dict[str, Any] | None]) -> dict[str, Any]:
        """Gymnasium 1.x's batched infos of the robots' info dicts (None: that robot has none)
        - what ``VectorEnv._add_info`` builds robot by robot, built key by key: one array per
        key (typed by the first robot that has it: bool, int, float, numpy scalar -> that
        dtype; array -> (N, *shape) of its dtype; else object; ``final_obs`` always object),
        a ``_key`` bool mask, nested dicts batched alike."""
        n = self.num_envs
        present = [info for info in infos if info is not None]
        if len(present) == n and all(info.keys() == present[0].keys() for info in present):
            return self._batch_full(present)  # every robot, the same keys: the common case
        keys: dict[str, None] = {}
        for info in present:
            keys.update(dict.fromkeys(info))
        out: dict[str, Any] = {}
        for key in keys:
            mask = np.array([info is not None and key in info for info in infos], dtype=np.bool_)
            have = np.flatnonzero(mask)
            first = infos[have[0]][key]  # type: ignore[index]
            if isinstance(first, dict) and key != "final_obs":
                array: Any = self._batch_infos([infos[i][key] if mask[i] else None  # type: ignore
                                                for i in range(n)])
            else:
                array = _empty_like_info(key, first, n)
                for i in have:
                    array[i] = infos[i][key]  # type: ignore[index]
            out[key], out[f"_{key}"] = array, mask
        return out

    def _batch_full(self, infos: list[dict[str, Any]]) -> dict[str, Any]:
        """:meth:`_batch_infos` when every robot has an info with the same keys."""
        n = len(infos)
        ones = np.ones(n, dtype=np.bool_)
        out: dict[str, Any] = {}
        for key, first in infos[0].items():
            tp = type(first)
            if tp is float or tp is bool or tp is int:
                array: Any = np.array([info[key] for info in infos], dtype=tp)
            elif key != "final_obs" and tp is dict:
                sub = [info[key] for info in infos]
                if all(type(d) is dict and d.keys() == first.keys() for d in sub):
                    array = self._batch_full(sub)
                else:
                    array = self._batch_infos(sub)
            elif key != "final_obs" and isinstance(first, dict):
                array = self._batch_infos([info[key] for info in infos])
            else:
                array = _empty_like_info(key, first, n)
                for i, info in enumerate(infos):
                    array[i] = info[key]
            out[key], out[f"_{key}"] = array, ones.copy()
        return out

    # ------------------------------------------------------------------ misc
    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("vector environment is closed")

    def render(self):
        """One frame per robot (``render_mode="rgb_array"``), or None."""
        if self.render_mode is None:
            return None
        return tuple(env.render() for env in self.envs)

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call (or read) attribute ``name`` of every robot's env."""
        out = []
        for env in self.envs:
            attr = getattr(env, name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Attribute ``name`` of every robot's env."""
        return tuple(getattr(env, name) for env in self.envs)

    def set_attr(self, name: str, values: Any) -> None:
        """Set attribute ``name`` on every robot's env (one value, or one per robot)."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr: expected {self.num_envs} values, got {len(values)}")
        for env, v in zip(self.envs, values):
            setattr(env, name, v)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
        if self.mujoco_robots is not None:
            self.mujoco_robots.close()

    @property
    def np_random_seed(self) -> tuple[int, ...]:
        return tuple(env.np_random_seed for env in self.envs)

    def __repr__(self) -> str:
        return (f"PhantomXVectorEnv(num_envs={self.num_envs}, "
                f"autoreset_mode={self.autoreset_mode.value!r}, controller="
                f"{self.controller_kind!r}, action_repeat={self.action_repeat}, "
                f"{', '.join(f'{k}={v!r}' for k, v in self.env_kwargs.items())})")


def _empty_like_info(key: str, first: Any, n: int) -> np.ndarray:
    """The array ``VectorEnv._add_info`` makes for ``key`` when its first value is ``first``."""
    if key == "final_obs":
        return np.full(n, fill_value=None, dtype=object)
    tp = type(first)
    if tp in (int, float, bool) or issubclass(tp, np.number):
        return np.zeros(n, dtype=tp)
    if isinstance(first, np.ndarray):
        return np.zeros((n, *first.shape), dtype=first.dtype)
    return np.full(n, fill_value=None, dtype=object)


class _BatchedEpisodes:
    """The episode layer of the vector env's MuJoCo robots for all stepping robots at once
    (``batched_episode=True``): what each robot's
    :meth:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv._end_period` computes - the
    readings taken into the observation, the state source, the reward terms, the fall and
    crossing tests, the running metrics, the observation and the info - as one call of each
    kernel of :mod:`hexapod_gym.core.episode` over the robots, bit for bit the same.

    The per-period state of a batched robot's episode (gait parity, last height, last
    position, attitude and energy, running metrics, the trace's samples) lives in the (N, ...)
    arrays here from its reset (:meth:`load`) to its episode's end (:meth:`store` writes the
    running metrics back into its task for the episode metrics; the trace's samples go into
    its PostureTrace whenever that is read). Each period's inputs come from the (N, ...) arrays
    where they exist - present ticks and servo energy from the backends' ServoRows, the gait
    and controller signals from the batched controller's diagnostics rows - and from each
    robot's backend otherwise (sensor reading, pose, body contacts, base velocity: still
    gathered robot by robot). Each robot's task attributes and info are set from the results.
    A robot whose episode needs the per-robot path - a setpoint schedule still to apply, an
    estimated force source - keeps it for that episode.
    """

    def __init__(self, venv: PhantomXVectorEnv) -> None:
        from hexapod_gym.core import episode as kernels

        self.k = kernels
        self.envs = envs = venv.envs
        n = len(envs)
        first = envs[0]
        ob = first._obs
        self.eligible = [env.backend_name == "mujoco" and env.force_source == "sensor"
                         and env.render_mode != "human" for env in envs]
        self.batched = np.zeros(n, dtype=np.bool_)
        self._loaded: list[Any] = [None] * n  # the Episode each row's state was loaded from
        names = ("present_ticks", "imu_quaternion", "imu_roll_pitch", "imu_angular_rate",
                 "foot_forces", "command", "setpoints", "height_estimate", "gait_phase",
                 "gait_swing", "vmc_output", "base_position")
        self.idx = np.array([ob.slices[k].start if k in ob.slices else -1 for k in names],
                            dtype=np.int64)
        self.low, self.high = ob.low, ob.high
        self.residual = ob.control_mode == "residual"
        self.privileged = ob.privileged
        self.obs_dim = ob.size
        self.dt = float(first.control_period_s)
        weights = first.reward_weights
        self.weights = np.array([float(getattr(weights, t)) for t in kernels.TERM_NAMES])
        self.widths = np.array([weights.posture_sigma_rad, weights.height_sigma_m,
                                weights.tilt_scale_rad, weights.tilt_rate_scale_rad_s,
                                weights.progress_target], dtype=float)
        self.active_terms = [(t, f"reward_{name}") for t, name in enumerate(kernels.TERM_NAMES)
                             if self.weights[t] != 0]
        self.n_act = first.action_space.shape[0]
        self.speed = np.array([env._task._command_speed for env in envs])
        self.command = np.array([env._task._command_tuple for env in envs], dtype=float)
        self.target = float(weights.progress_target)
        post = first.controller_params.posture
        self.threshold = np.full(n, float(post.contact_threshold_n))
        self.from_contact = np.full(n, bool(post.height_from_contact_feet))
        z = np.zeros
        # per-episode state
        self.parity = z(n, dtype=np.int64)
        self.prev_phase = z(n)
        self.last_height = z(n)
        self.has_last = z(n, dtype=np.bool_)
        self.prev_xy = z((n, 2))
        self.prev_rp = z((n, 2))
        self.last_energy = z(n)
        self.setpoints = z((n, 3))
        self.finish_x = np.full(n, np.nan)
        self.tick = z(n, dtype=np.int64)
        self.sf = z((n, len(kernels.SUMMARY_FLOATS)))
        self.si = z((n, len(kernels.SUMMARY_INTS)), dtype=np.int64)
        # per-period inputs and outputs
        self.quat = z((n, 4))
        self.rate = z((n, 3))
        self.forces = z((n, 6, 3))
        self.x, self.y, self.yaw = z(n), z(n), z(n)
        self.roll, self.pitch = z(n), z(n)
        self.body_contacts = z(n, dtype=np.int64)
        self.phase = z(n)
        self.active = z(n, dtype=np.bool_)
        self.swing = z((n, 6))
        self.diag_on = z(n, dtype=np.bool_)
        self.diag = z((n, 21))
        self.priv = z((n, 11))
        self.action = z((n, self.n_act))
        self.action_sq = z(n)
        self.height = z(n)
        self.feet = z(n, dtype=np.int64)
        self.gait_obs = z((n, 3))
        self.v_along = z(n)
        self.rates = z((n, 2))
        self.d_energy = z(n)
        self.fell = z(n, dtype=np.bool_)
        self.crossed = z(n, dtype=np.bool_)
        self.errors = z((n, 3))
        self.t = z(n)
        self.total = z(n)
        self.terms = z((n, 10))
        self.metrics = z((n, len(kernels.METRIC_KEYS)))
        self.has_energy = np.ones(n, dtype=np.bool_)
        # keep_trace: the samples since the last flush into the task's PostureTrace
        self.keep_trace = np.array([env._task.keep_trace for env in envs], dtype=np.bool_)
        self.trace_buf = z((n, 256, 11))
        self.trace_len = z(n, dtype=np.int64)
        rows_state = venv.mujoco_robots.rows
        # the backends' (N, ...) arrays: robot i is row i of MujocoRobots
        assert all(env._slot.backend._r == i for i, env in enumerate(envs))
        self.present = rows_state.present
        self.energy = rows_state.energy_j
        #: The batched controller, whose diagnostics rows (N, ...) give each period's gait
        #: and controller signals (None: each robot's ControllerDiagnostics).
        self.controller = venv.batch_controller
        if self.controller is not None:
            from hexapod_gym.core import controller as ckern

            self.fd_cols = {k: slice(ckern.FD[k][0], ckern.FD[k][0] + ckern.FD[k][1])
                            if ckern.FD[k][1] > 1 else ckern.FD[k][0]
                            for k in ("phase", "vmc_out", "f_set", "dz")}
            self.bd_cols = {k: slice(ckern.BD[k][0], ckern.BD[k][0] + ckern.BD[k][1])
                            if ckern.BD[k][1] > 1 else ckern.BD[k][0]
                            for k in ("active", "gait_swing", "leg_swing")}

    # ------------------------------------------------------------------ episode boundaries
    def ready(self, i: int) -> bool:
        """Whether robot i's period ends here (its episode loaded, batched)."""
        if self._loaded[i] is not self.envs[i]._episode:  # reset other than through the
            self.load(i)                                   # vector env: take it now
        return bool(self.batched[i])

    def load(self, i: int) -> None:
        """Robot i has just been reset: batch its episode where it can, from its objects."""
        env = self.envs[i]
        task = env._task
        self._loaded[i] = env._episode
        self.batched[i] = ok = (self.eligible[i] and task.state is not None
                                and task.state.ground_truth
                                and task._schedule_index >= len(task.schedule))
        if not ok:
            return
        ob = env._obs
        self.parity[i] = ob._gait_parity
        self.prev_phase[i] = ob._gait_prev_phase
        self.gait_obs[i] = ob._gait_obs
        self.has_last[i] = ob._has_last[0]
        self.last_height[i] = ob._last_h[0]
        self.prev_xy[i] = task._prev_xy
        self.prev_rp[i] = task._prev_roll_pitch
        self.last_energy[i] = task._last_energy
        self.setpoints[i] = task.setpoints
        self.finish_x[i] = np.nan if task.finish_x_m is None else task.finish_x_m
        self.tick[i] = env._episode.tick
        self.trace_len[i] = 0
        if task.keep_trace:
            task.pending_trace = lambda: self._flush_trace(i)
        s = task.running
        self.sf[i] = [getattr(s, name) for name in self.k.SUMMARY_FLOATS]
        self.si[i] = [getattr(s, name) for name in self.k.SUMMARY_INTS]

    def store(self, i: int) -> None:
        """Robot i's episode ends: its running metrics back into its task."""
        s = self.envs[i]._task.running
        f = self.sf[i].tolist()
        (s.sum_r2, s.sum_p2, s.max_r, s.max_p, s.sum_h2, s.max_h, min_feet, s.x0, s.y0, s.t0,
         s.x, s.y, s.t, s.path) = f
        s.min_feet = int(min_feet) if math.isfinite(min_feet) else min_feet
        n, n_within, n_h, sum_feet, fell = self.si[i].tolist()
        s.n, s.n_within, s.n_h, s.sum_feet, s.fell = (n, np.int64(n_within), n_h, sum_feet,
                                                      bool(fell))

    def _flush_trace(self, i: int) -> None:
        """Robot i's samples since the last flush appended to its task's trace, as
        PostureTrace.append stores them (floats, int feet, bool body contact)."""
        m = int(self.trace_len[i])
        if m == 0:
            return
        b = self.trace_buf[i, :m]
        tr = self.envs[i]._task._trace
        for col, name in enumerate(("t_s", "roll_rad", "pitch_rad", "height_m",
                                    "height_setpoint_m", "roll_setpoint_rad",
                                    "pitch_setpoint_rad")):
            getattr(tr, name).extend(b[:, col].tolist())
        tr.feet_in_contact.extend(b[:, 7].astype(np.int64).tolist())
        tr.x_m.extend(b[:, 8].tolist())
        tr.y_m.extend(b[:, 9].tolist())
        tr.body_on_ground.extend((b[:, 10] != 0).tolist())
        self.trace_len[i] = 0

    # ------------------------------------------------------------------ one period
    def end_period(self, robots: list[int]) -> dict[int, tuple]:
        """:meth:`PhantomXPostureEnv._end_period` of ``robots`` (batched, all stepped)."""
        k = self.k
        envs = self.envs
        rows = np.array(robots, dtype=np.int64)
        priv_on = self.privileged
        residual = self.residual
        big_action = self.n_act >= 16
        ctrl = self.controller
        ticks, quat, rate, forces = self.present, self.quat, self.rate, self.forces
        x, y, yaw, roll, pitch = self.x, self.y, self.yaw, self.roll, self.pitch
        positions = {}
        for i in robots:
            env = envs[i]
            ep, task = env._episode, env._task
            ep.tick += 1
            ep._stale = True
            s = ep.sensors
            imu = s.imu
            quat[i] = imu.quaternion_wxyz
            rate[i] = imu.angular_rate_rad_s
            forces[i] = s.foot_forces_n
            backend = ep.backend
            pos, roll[i], pitch[i], yaw[i] = backend.true_body_state()
            positions[i] = pos
            x[i] = pos[0]
            y[i] = pos[1]
            self.body_contacts[i] = backend.body_contacts()
            a = task.action
            self.action[i] = a
            if big_action:
                self.action_sq[i] = float(np.dot(a, a))
            if ctrl is None:  # the gait and the controller's signals robot by robot
                gait = task._gait
                d = ep.diagnostics if residual else None
                if gait is None:
                    gait = (d.gait_phase, d.gait_active, d.gait_swing)
                self.phase[i] = gait[0]
                self.active[i] = gait[1]
                self.swing[i] = gait[2]
                if residual:
                    self.diag_on[i] = on = d is not None
                    if on:
                        row = self.diag[i]
                        row[0:3] = d.vmc_output
                        row[3:9] = d.force_setpoints_n
                        row[9:15] = d.delta_z_m
                        row[15:21] = d.leg_swing
            if priv_on:
                lin, ang = backend.true_base_velocity()
                row = self.priv[i]
                row[0:3] = pos
                row[3:6] = lin
                row[6:9] = ang
        if ctrl is not None:  # the batched controller's diagnostics rows of this period
            fd, bd = ctrl._fd[rows], ctrl._bd[rows]
            fcol, bcol = self.fd_cols, self.bd_cols
            self.phase[rows] = fd[:, fcol["phase"]]
            self.active[rows] = bd[:, bcol["active"]]
            self.swing[rows] = bd[:, bcol["gait_swing"]]
            self.diag_on[rows] = ctrl._has_diag[rows]
            self.diag[rows, 0:3] = fd[:, fcol["vmc_out"]]
            self.diag[rows, 3:9] = fd[:, fcol["f_set"]]
            self.diag[rows, 9:15] = fd[:, fcol["dz"]]
            self.diag[rows, 15:21] = bd[:, bcol["leg_swing"]]
        if priv_on:
            self.priv[rows, 9] = roll[rows]
            self.priv[rows, 10] = pitch[rows]
        self.tick[rows] += 1
        k.proprioceptive_height(rows, ticks, forces, k.INV_SIGN_TPR, k.OFFSET_FEMUR_RAD,
                                k.OFFSET_TIBIA_RAD, self.threshold, self.from_contact,
                                self.last_height, self.has_last, self.height, self.feet)
        k.gait_observation(rows, self.phase, self.active, self.parity, self.prev_phase,
                           self.gait_obs)
        k.step_terms(rows, x, y, yaw, self.prev_xy, self.command, self.speed, self.dt, roll,
                     pitch, self.prev_rp, self.body_contacts, self.energy, self.last_energy,
                     self.finish_x, self.v_along, self.rates, self.d_energy, self.fell,
                     self.crossed)
        k.setpoint_errors(rows, roll, pitch, self.height, self.setpoints, self.errors)
        k.reward_terms(rows, self.errors, self.v_along, self.speed, self.action,
                       self.action_sq, self.d_energy, self.has_energy, self.dt, self.fell,
                       self.rates, self.weights, self.widths, 2.0, self.total, self.terms)
        np.multiply(self.tick, self.dt, out=self.t)
        k.running_summary_add(rows, self.t, self.errors[:, 0], self.errors[:, 1],
                              self.errors[:, 2], self.feet, x, y, self.fell, self.sf, self.si)
        k.running_summary_metrics(rows, self.sf, self.si, self.metrics)
        if self.trace_len[rows].max() >= self.trace_buf.shape[1]:
            grown = np.zeros((len(envs), 2 * self.trace_buf.shape[1], 11))
            grown[:, :self.trace_buf.shape[1]] = self.trace_buf
            self.trace_buf = grown
        k.trace_record(rows, self.keep_trace, self.trace_buf, self.trace_len, self.t, roll,
                       pitch, self.height, self.setpoints, self.feet, x, y, self.body_contacts)
        obs = np.empty((len(envs), self.obs_dim), dtype=np.float32)
        k.build_observations(rows, self.idx, ticks, quat, rate, forces, self.command,
                             self.setpoints, self.height, self.gait_obs, self.swing, residual,
                             self.diag_on, self.diag, priv_on, self.priv, self.low, self.high,
                             obs)
        return self._results(robots, obs, positions)

    def _results(self, robots: list[int], obs: np.ndarray, positions: dict) -> dict[int, tuple]:
        """Each robot's (obs, reward, terminated, truncated, info), its task's attributes set
        as its own after_step sets them."""
        envs = self.envs
        height, feet = self.height.tolist(), self.feet.tolist()
        roll_l, pitch_l, yaw_l = self.roll.tolist(), self.pitch.tolist(), self.yaw.tolist()
        bc, d_energy = self.body_contacts.tolist(), self.d_energy.tolist()
        fell, crossed, total = self.fell.tolist(), self.crossed.tolist(), self.total.tolist()
        terms, metrics = self.terms.tolist(), self.metrics.tolist()
        v_along, speed = self.v_along, self.speed
        active_terms = self.active_terms
        target = self.target
        keys = self.k.METRIC_KEYS
        f64 = np.float64
        out = {}
        for i in robots:
            env = envs[i]
            ep, task = env._episode, env._task
            tick = ep.tick
            env.elapsed_steps = tick
            pos = positions[i]
            rp = (roll_l[i], pitch_l[i])
            # the numpy scalar types the Python terms give (dx is a numpy float64)
            v = v_along[i]
            s = speed[i]
            term_row = terms[i]
            reward_info = {}
            for t, name in active_terms:
                val = term_row[t]
                if (t == 0 and s > 0.0 and -2.0 < v / s < 2.0) or (
                        t == 9 and s > 0.0 and target - v / s > 0.0):
                    val = f64(val)
                reward_info[name] = val
            task.height_m = h = height[i]
            task.feet_in_contact = nf = feet[i]
            task.position_m = pos
            task.roll_pitch_rad = rp
            task.yaw_rad = yaw_l[i]
            task.body_contacts = nb = bc[i]
            task.setpoints_in_force = sp = task.setpoints
            task.reward = rew = total[i]
            task.reward_info = reward_info
            task.velocity_along_command_m_s = v
            task.energy_j = de = d_energy[i]
            task.fell = fl = fell[i]
            task.crossed = cr = crossed[i]
            m = dict(zip(keys, metrics[i]))
            m["fraction_within_2deg"] = f64(m["fraction_within_2deg"])
            truncated = not fl and (tick >= task.episode_steps or cr)
            o = obs[i]
            env._last_obs = o
            info = {
                **reward_info,
                "time_s": tick * env.dt,
                "roll_rad": rp[0],
                "pitch_rad": rp[1],
                "height_m": h,
                "setpoints": sp,
                "base_position_m": pos.copy(),
                "velocity_along_command_m_s": v,
                "feet_in_contact": nf,
                "body_contacts": nb,
                "energy_j": de,
                "fell": fl,
                "crossed": cr,
                "ground_truth": True,
                "metrics": m,
                "clipped_actions": env.clipped_actions,
            }
            if fl or truncated:
                env._needs_reset = True
                self.store(i)
                info["episode_metrics"] = env._episode_metrics()
            out[i] = (o, rew, fl, truncated, info)
        return out
