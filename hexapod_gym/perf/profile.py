"""Where the env's time goes: exclusive timed sections per control tick (this process's CPU time,
``time.process_time``, like the CPU columns of :mod:`hexapod_gym.perf.env_speed`).

:func:`section_breakdown` runs ``PhantomXPosture-v0`` (residual mode, zero action, the default
Table E.1 walk) with timing wrappers around

* PyBullet's ``stepSimulation`` (the physics) and every other PyBullet function (split by
  whether it is called inside a physics step of the backend or elsewhere: the ground-truth
  reads of the task, the IMU read);
* the backend's physics step (``SimBackend._physics_step``: the AX-12A law, contact forces,
  DAQ, sensor sampling) and its control step (``SimBackend.step``);
* the controller (``PostureController.step``: gait, posture estimate, VMC, force distribution,
  leg force control, inverse kinematics);
* the observation (``ObservationBuilder.read_sensors``, ``update_gait``, ``observe``);
* the env's own ``step`` (task hooks, rewards, metrics, info) and what lies outside it (the
  Gymnasium wrappers and the loop).

``backend="mujoco"`` does the same on the MuJoCo engine: ``mj_step`` is the physics and every
other ``mujoco`` function the engine's calls (:data:`MJ_ROWS`).

Each section's time is exclusive: a wrapped call inside another is subtracted from its caller,
so the rows add up to the loop's total. The wrappers themselves cost two CPU-clock reads per
call (6 wrapped calls per physics step, some 40 per control tick; their measured cost:
docs/results.md, "Performance"), which lands partly in the callers' rows (most in the
backend's): compare the rows, and the total only with an unwrapped run
(:mod:`hexapod_gym.perf.env_speed` prints both).

    python -m hexapod_gym.perf.env_speed --profile
"""

from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from collections.abc import Callable, Iterator

import gymnasium as gym
import numpy as np

#: Registered by hexapod_gym/__init__.py.
ENV_ID = "PhantomXPosture-v0"

PHYSICS = "PyBullet stepSimulation (physics)"
API_IN_STEP = "PyBullet queries/commands inside the backend's physics step"
API_OTHER = "PyBullet queries outside the physics step (IMU, ground truth)"
BACKEND_STEP = "backend Python per physics step (torque law, contacts, DAQ, sampling)"
BACKEND_TICK = "backend Python per control tick (goal latency, loop)"
CONTROLLER = "controller (PostureController.step)"
OBSERVATION = "observation (ObservationBuilder)"
ENV = "env step: task, rewards, metrics, info"
OUTSIDE = "Gymnasium wrappers + benchmark loop"
ROWS = (PHYSICS, API_IN_STEP, BACKEND_STEP, BACKEND_TICK, API_OTHER, CONTROLLER, OBSERVATION,
        ENV, OUTSIDE)
MJ_PHYSICS = "MuJoCo mj_step (physics)"
MJ_API_IN_STEP = "MuJoCo calls inside the backend's physics step"
MJ_API_OTHER = "MuJoCo calls outside the physics step (ground truth, contacts)"
#: The rows of ``section_breakdown(..., backend="mujoco")``.
MJ_ROWS = (MJ_PHYSICS, MJ_API_IN_STEP, BACKEND_STEP, BACKEND_TICK, MJ_API_OTHER, CONTROLLER,
           OBSERVATION, ENV, OUTSIDE)


def rows_for(backend: str = "sim") -> tuple[str, ...]:
    """The section rows of ``backend`` ("sim": PyBullet, or "mujoco")."""
    if backend not in ("sim", "mujoco"):
        raise ValueError(f"backend must be 'sim' or 'mujoco', got {backend!r}")
    return MJ_ROWS if backend == "mujoco" else ROWS


class _Sections:
    """Exclusive time per section from nested wrapped calls."""

    def __init__(self) -> None:
        self.exclusive: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._stack: list[list] = []

    def wrap(self, name: str | Callable[[list[list]], str], fn: Callable) -> Callable:
        stack, excl, calls, pc = self._stack, self.exclusive, self.calls, time.process_time

        def timed(*args, **kwargs):
            label = name if isinstance(name, str) else name(stack)
            frame = [label, pc(), 0.0]
            stack.append(frame)
            try:
                return fn(*args, **kwargs)
            finally:
                total = pc() - frame[1]
                stack.pop()
                excl[label] += total - frame[2]
                calls[label] += 1
                if stack:
                    stack[-1][2] += total

        timed.__wrapped__ = fn
        return timed


def _api_label(stack: list[list]) -> str:
    return API_IN_STEP if stack and stack[-1][0] == BACKEND_STEP else API_OTHER


def _mj_api_label(stack: list[list]) -> str:
    return MJ_API_IN_STEP if stack and stack[-1][0] == BACKEND_STEP else MJ_API_OTHER


@contextlib.contextmanager
def _patched(sections: _Sections, backend: str = "sim") -> Iterator[None]:
    # The backend's own engine module (this module imports neither engine itself: the
    # layering test keeps them behind their backends).
    from hexapod_gym.control.posture_controller import PostureController
    from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
    from hexapod_gym.episode.observation import ObservationBuilder

    saved: list[tuple[object, str, object]] = []

    def patch(owner, attr, label) -> None:
        fn = getattr(owner, attr, None)
        if fn is None:
            return
        saved.append((owner, attr, fn))
        setattr(owner, attr, sections.wrap(label, fn))

    # the engine's own module (the one the backend calls through), patched where it lives
    if backend == "mujoco":
        import mujoco

        from hexapod_gym.backends.mujoco_backend import MujocoBackend

        engine, backend_cls = mujoco, MujocoBackend
        physics, api_label = ("mj_step", MJ_PHYSICS), _mj_api_label
    else:
        import pybullet

        from hexapod_gym.backends.sim import SimBackend

        engine, backend_cls = pybullet, SimBackend
        physics, api_label = ("stepSimulation", PHYSICS), _api_label
    patch(engine, *physics)
    for attr in dir(engine):
        if (attr[:1].islower() and attr != physics[0] and not attr.startswith("__")
                and callable(getattr(engine, attr)) and not isinstance(getattr(engine, attr), type)):
            patch(engine, attr, api_label)
    # MuJoCo runs a control period's physics steps in one call (mujoco_backend.physics_steps)
    patch(backend_cls, "_physics_steps" if backend == "mujoco" else "_physics_step",
          BACKEND_STEP)
    patch(backend_cls, "step", BACKEND_TICK)
    patch(PostureController, "step", CONTROLLER)
    for attr in ("read_sensors", "update_gait", "observe"):
        patch(ObservationBuilder, attr, OBSERVATION)
    patch(PhantomXPostureEnv, "step", ENV)
    try:
        yield
    finally:
        for owner, attr, fn in reversed(saved):
            setattr(owner, attr, fn)


def section_breakdown(steps: int, warmup_steps: int = 20, backend: str = "sim") -> dict[str, float]:
    """Exclusive seconds per section (:func:`rows_for` ``backend``) over ``steps`` env steps,
    and "total"."""
    rows = rows_for(backend)
    env = gym.make(ENV_ID, backend=backend)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(warmup_steps):
        env.step(action)
    sections = _Sections()
    with _patched(sections, backend):
        t0 = time.process_time()
        run = sections.wrap(OUTSIDE, lambda: env.step(action))
        for _ in range(steps):
            _, _, term, trunc, _ = run()
            if term or trunc:
                raise RuntimeError("episode ended inside the profile: use fewer --seconds")
        total = time.process_time() - t0
    env.close()
    out = {row: sections.exclusive.get(row, 0.0) for row in rows}
    out["total"] = total
    return out


def format_breakdown(breakdown: dict[str, float], steps: int, bare_us_per_tick: float) -> str:
    """Markdown table: us per control tick per section and as a fraction of the bare replay
    (the rows of the breakdown given, PyBullet's or MuJoCo's)."""
    from hexapod_gym._tables import markdown_table

    total = breakdown["total"]
    rows = []
    for row in (r for r in breakdown if r != "total"):
        us = 1e6 * breakdown[row] / steps
        rows.append([row, f"{us:.0f}", f"{us / bare_us_per_tick:.2f}x",
                     f"{100 * breakdown[row] / total:.1f} %"])
    us = 1e6 * total / steps
    rows.append(["total (with the wrappers' own cost)", f"{us:.0f}",
                 f"{us / bare_us_per_tick:.2f}x", "100 %"])
    return markdown_table(["section", "us per control tick",
                           f"x bare walking replay ({bare_us_per_tick:.0f} us)", "share"], rows)


# ---------------------------------------------------------------------- the batched env
VB_CONTROLLER = "controller, all robots (BatchPostureController.step_robots: one kernel)"
VB_BEGIN = "env begin period, per robot (action check, task hook, goal write)"
VB_ENGINE = "MuJoCo Batch.step (physics of all robots)"
VB_BACKEND = "MujocoRobots.step besides the physics (kernels, per-robot Python)"
VB_EPISODE = "episode layer, all robots (BatchedEpisodes.end_period: kernels + infos)"
VB_EPISODE_ROBOT = "episode layer, per robot (PhantomXPostureEnv._end_period)"
VB_OUTSIDE = "vector env besides (autoreset, batched infos, observation copy)"
#: The rows of :func:`vector_breakdown`.
VB_ROWS = (VB_CONTROLLER, VB_BEGIN, VB_ENGINE, VB_BACKEND, VB_EPISODE, VB_EPISODE_ROBOT,
           VB_OUTSIDE)


def vector_breakdown(n: int, steps: int, warmup_steps: int = 5) -> dict[str, float]:
    """Exclusive CPU seconds per section (:data:`VB_ROWS`) of ``PhantomXVectorEnv(n,
    backend="mujoco")`` stepping zero actions ``steps`` times (the default Table E.1 walk),
    and "total": where the batched env's time goes, robot-periods = n x steps."""
    import mujoco.batch

    from hexapod_gym.backends.mujoco_batch import MujocoRobots
    from hexapod_gym.control.posture_controller import BatchPostureController
    from hexapod_gym.envs.batched_episodes import BatchedEpisodes
    from hexapod_gym.envs.phantomx_posture import PhantomXPostureEnv
    from hexapod_gym.envs.vector import PhantomXVectorEnv

    env = PhantomXVectorEnv(n, backend="mujoco")
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    for _ in range(warmup_steps):
        env.step(action)
    sections = _Sections()
    targets = ((BatchPostureController, "step_robots", VB_CONTROLLER),
               (PhantomXPostureEnv, "_begin_period", VB_BEGIN),
               (mujoco.batch.Batch, "step", VB_ENGINE),  # the backend's engine
               (MujocoRobots, "step", VB_BACKEND),
               (BatchedEpisodes, "end_period", VB_EPISODE),
               (PhantomXPostureEnv, "_end_period", VB_EPISODE_ROBOT))
    saved = [(owner, attr, getattr(owner, attr)) for owner, attr, _ in targets]
    try:
        for owner, attr, label in targets:
            setattr(owner, attr, sections.wrap(label, getattr(owner, attr)))
        run = sections.wrap(VB_OUTSIDE, lambda: env.step(action))
        t0 = time.process_time()
        for _ in range(steps):
            run()
        total = time.process_time() - t0
    finally:
        for owner, attr, fn in saved:
            setattr(owner, attr, fn)
        env.close()
    out = {row: sections.exclusive.get(row, 0.0) for row in VB_ROWS}
    out["total"] = total
    return out
