"""``PhantomXVectorEnv``: N simulated PhantomX robots stepped in one process, a native
:class:`gymnasium.vector.VectorEnv` (Gymnasium 1.x API).

Each robot is a :class:`~hexapod_gym.envs.phantomx_posture.PhantomXPostureEnv` built from the
same keyword arguments, with its own :class:`~hexapod_gym.backends.sim.SimBackend` (its own
PyBullet world), terrain, task and observation builder: per robot, the observation, action,
reward, termination, truncation and ``info`` are exactly the single env's, bit for bit (the
vector env composes the single env's pieces rather than copying its logic). What the vector
env adds is the batch: one action array (N, 6) or (N, 18) in, batched results out, one
controller for all N robots (``controller="batch"``, the default for N > 1:
:class:`~hexapod_gym.control.posture_controller.BatchPostureController`, the Figure 7.4 blocks with a
leading robot axis; ``controller="scalar"``: each robot's own PostureController), and an
optional action repeat done for all robots in lock step.

With ``backend="mujoco"`` the N simulations step at once
(:class:`~hexapod_gym.backends.mujoco_batch.MujocoRobots`), and the episode layer after them -
the observation, reward terms, fall and crossing tests, running metrics and info of each robot
- runs for all stepping robots at once through the numba kernels of
:mod:`hexapod_gym.core.episode` (``batched_episode=True``; :class:`BatchedEpisodes`), bit for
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

from collections.abc import Sequence
from copy import deepcopy
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from hexapod_gym.envs.batched_episodes import BatchedEpisodes
from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
from hexapod_gym.envs.repeat import RepeatSums, repeated_metadata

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
    controller: "batch" (one :class:`~hexapod_gym.control.posture_controller.BatchPostureController` for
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
    curriculum: the terrain ladder's curriculum over the robots
        (:class:`~hexapod_gym.envs.curriculum.LadderCurriculum`'s keyword arguments, e.g.
        ``{"max_init_level": 3, "seed": 0}``; the env's terrain a ladder level): each reset
        of robot i walks its present level (the ``ladder_level`` reset option), each ended
        walk moves it up (crossed) or down, and the ended episode's info holds its
        ``ladder_level``. None (default): no curriculum.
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
        curriculum: dict[str, Any] | None = None,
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
        if curriculum is not None and not isinstance(curriculum, dict):
            raise ValueError(f"curriculum must be a dict of LadderCurriculum keyword arguments "
                             f"or None, got {curriculum!r}")
        self.num_envs = int(num_envs)
        #: The terrain ladder's curriculum (None: none); its level of each robot's episode.
        self.curriculum = None
        self.episode_ladder_level: list[int | None] = [None] * self.num_envs
        if curriculum is not None:
            from hexapod_gym.envs.curriculum import LadderCurriculum

            self.curriculum = LadderCurriculum(self.num_envs, **curriculum)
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
        # One step is action_repeat control periods: a frame per step (envs.repeat).
        self.metadata = repeated_metadata(self.metadata, self.action_repeat)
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
            from hexapod_gym.control.posture_controller import BatchPostureController

            self.batch_controller = BatchPostureController(
                first.controller_params, first.controller_mode, first.control_period_s,
                self.num_envs)
            for i, env in enumerate(self.envs):
                env.controller = self.batch_controller.robot(i)

        #: The batched episode layer of the MuJoCo robots (None: each robot's own).
        self.batched_episodes = (BatchedEpisodes(self)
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

    def _reset_robot(self, i: int, seed: int | None = None,
                     options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Robot i's env reset (on its curriculum level, where there is one), its episode
        taken into the batched episode layer."""
        if self.curriculum is not None:
            options = {**self.curriculum.reset_options(i), **(options or {})}
            self.episode_ladder_level[i] = int(options["ladder_level"])
        out = self.envs[i].reset(seed=seed, options=options)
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
                    if self.curriculum is not None:
                        info = {**info, "ladder_level": self.episode_ladder_level[i]}
                        self.curriculum.episode_end(i, info)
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
        sums = {i: RepeatSums() for i in robots}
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
                goals = [self.envs[i]._begin_period(actions[i], write=False) for i in active]
                self.mujoco_robots.write_goal_ticks(active, np.stack(goals))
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
                    sums[i].add(reward, info)
                if not (term or trunc):
                    still.append(i)
            active = still
        if self.action_repeat == 1:
            return last
        return {i: sums[i].result(obs, term, trunc, info)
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
