"""N simulated PhantomX robots in MuJoCo, stepped at once: :class:`MujocoRobots`.

Each robot is a :class:`~hexapod_gym.backends.mujoco_backend.MujocoBackend` (the servo
interface and the ground truth, its own model: terrain, friction, masses), and all N share one
:class:`~hexapod_gym.core.servo.ServoRows` (row i is robot i's servo and foot-sensor state).
A robot is reset and settled on its own MjData, exactly as a backend alone; then its state is
loaded into a persistent ``mujoco.batch.Batch`` (one MjData per simulation; each simulation on
its robot's own model, ``set_models``), and :meth:`MujocoRobots.step` advances every robot it
is given by one control period: per physics step, one servo kernel call for all of them
(:func:`~hexapod_gym.core.servo.servo_drive` on the batch's live ``qpos`` / ``qvel`` /
``qfrc_applied`` rows), one ``Batch.step`` and one DAQ, one present-position and one IMU
kernel call (:func:`~hexapod_gym.core.imu.imu_sample`); once per period the goal latency queue
of all of them (:func:`~hexapod_gym.core.servo.activate_due_goals` on (N, L, 18) rows) and the
period's DAQ and IMU noise, one ``standard_normal`` draw of each robot's own generator scaled
by :func:`~hexapod_gym.core.imu.scatter_noise` (the numbers the per-step draws give). Python per
robot only for what is per robot by nature: that generator call and a tilting board's drive.
:meth:`MujocoRobots.write_goal_ticks` writes the goals of many robots in one call.

The trajectories are those of N backends stepped one by one, bit for bit (``Batch`` is
bit-identical to a loop of ``mj_step``, MuJoCo's documentation of ``mujoco.batch``;
``tests/backends/test_mujoco_batch.py`` checks the readings against the recorded fixtures).
Robots whose models give MjData different sizes (terrains with other numbers of geoms) run in
separate batches. ``robot.data`` of a batched robot is a copy of its simulation, made when
first read after a step (contact loads, rendering); the per-period readings (joints, IMU,
forces, pose, velocity, body contacts from contact sensors) come straight from the batch's
arrays.

    robots = MujocoRobots(16, SimConfig(), terrain=make_terrain("table_e1"), seed=0)
    robots.write_goal_ticks(range(16), goals)   # (16, 18) ticks; or robot by robot
    robots.step()              # all 16 robots, one control period
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import mujoco.batch
import numpy as np

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.mujoco_backend import MujocoBackend, MujocoOptions, physics_steps
from hexapod_gym.core.servo import ServoRows
from hexapod_gym.robot import geometry
from hexapod_gym.robot.servo_map import validate_ticks
from hexapod_gym.terrain.base import Terrain

#: The integration state of a simulation (what a batch row holds), field by field.
_STATE_FIELDS = tuple(mujoco.batch._STATE_FIELDS)


def _layout(model: mujoco.MjModel) -> tuple[int, ...]:
    """What MjData's sizes depend on: models with equal layouts can share a batch (and the
    free joint's addresses, which the kernels take once per batch). Not the model's own
    buffer (``nbuffer``): it grows with the names' length (foam fields of one grid differ in
    it by a few bytes) and MjData holds nothing of its size (``Batch.set_models``: "the same
    sizes of everything MjData holds")."""
    free = model.joint("base_link_free").id
    return tuple(int(getattr(model, k)) for k in (
        "nq", "nv", "nu", "na", "nbody", "njnt", "ngeom", "nsite", "ncam", "nlight", "nmocap",
        "nsensor", "nsensordata", "neq", "ntendon", "nwrap", "nflex", "nhfield", "nhfielddata",
        "nmesh", "nuserdata", "nplugin", "npluginstate", "nconmax", "njmax")) + (
        int(model.jnt_qposadr[free]), int(model.jnt_dofadr[free]))


class _Batch:
    """One ``mujoco.batch.Batch`` over the robots ``members`` (indices into the robots)."""

    def __init__(self, robots: list[MujocoBackend], members: list[int], nthread: int) -> None:
        models = [robots[i].model for i in members]
        self.members = members
        self.batch = mujoco.batch.Batch(models[0], len(members), nthread=nthread,
                                        persistent=True)
        self.batch.set_models(models)
        b = self.batch
        self.qpos, self.qvel, self.qfrc = b.bind("qpos"), b.bind("qvel"), b.bind("qfrc_applied")
        self.time = b.bind("time")
        self.site_xmat, self.sensordata = b.bind("site_xmat"), b.bind("sensordata")
        self.xmat = b.bind("xmat")
        self.frictionloss = np.stack([robots[i].model.dof_frictionloss for i in members])
        self.rows = np.array(members, dtype=np.int64)


class MujocoRobots:
    """N MuJoCo robots stepped at once (see the module docstring).

    n: number of robots. config, terrain: one for all, or a sequence of N (per-robot
    configurations must agree on the physics and control rates). seed: robot i's backend seed
    is ``seed + i`` (None: fresh), or one seed per robot. options: the MuJoCo modelling choices (one for all).
    nthread: the batch's threads (1: this process's core; the 2-core layouts run one batch
    per process).
    """

    def __init__(
        self,
        n: int,
        config: SimConfig | Sequence[SimConfig] | None = None,
        terrain: Terrain | Sequence[Terrain] | None = None,
        seed: int | Sequence[int | None] | None = None,
        options: MujocoOptions | None = None,
        nthread: int = 1,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        n = int(n)
        configs = list(config) if isinstance(config, (list, tuple)) else [config] * n
        terrains = list(terrain) if isinstance(terrain, (list, tuple)) else [terrain] * n
        seeds = (list(seed) if isinstance(seed, (list, tuple))
                 else [None if seed is None else int(seed) + i for i in range(n)])
        if len(configs) != n or len(terrains) != n or len(seeds) != n:
            raise ValueError(f"config, terrain and seed: one, or one per robot ({n})")
        first = configs[0] or SimConfig()
        self.n = n
        self.nthread = int(nthread)
        self._substeps = round(first.control_period_s * first.physics_hz)
        self.rows = ServoRows(n, self._substeps)
        self.robots: list[MujocoBackend] = []
        for i in range(n):
            self.robots.append(MujocoBackend(configs[i], terrains[i], seeds[i], options,
                                             _rows=(self.rows, i)))
        self._batches: list[_Batch] = []
        self._models: list[mujoco.MjModel | None] = [None] * n
        for robot in self.robots:
            robot._group = self
        self._rebuild()

    # ------------------------------------------------------------------ batches
    def _rebuild(self) -> None:
        """Group the robots by model layout into batches and load every robot's state from its
        own MjData (which must be current: its reset, or a sync)."""
        groups: dict[tuple[int, ...], list[int]] = {}
        for i, robot in enumerate(self.robots):
            groups.setdefault(_layout(robot.model), []).append(i)
        self._batches = [_Batch(self.robots, members, self.nthread)
                         for members in groups.values()]
        self._where = [None] * self.n
        for b in self._batches:
            for sim, i in enumerate(b.members):
                self._where[i] = (b, sim)
                self._load(i)
        self._models = [robot.model for robot in self.robots]

    def _load(self, i: int) -> None:
        """Robot i's own MjData state into its batch row; its readers stay on its own MjData
        (whose derived fields are its last step's) until it is stepped in the batch."""
        b, sim = self._where[i]
        robot = self.robots[i]
        d = robot._d
        for name in _STATE_FIELDS:
            arr = b.batch.bind(name)
            if arr.ndim > 1 and arr.shape[1] == 0:
                continue
            arr[sim] = np.asarray(getattr(d, name), dtype=float).reshape(arr.shape[1:])
        robot._sim = sim
        robot._data_stale = False
        robot._bind_own()

    def _adopt(self, robot: MujocoBackend) -> None:
        """After ``robot``'s reset on its own MjData: load it into its batch (rebuilding the
        batches if its model changed)."""
        i = self.robots.index(robot)
        if robot.model is not self._models[i]:
            for j, other in enumerate(self.robots):
                if j != i and other._data_stale:
                    other.data  # noqa: B018 - sync its own MjData before the batches go
            self._rebuild()
            return
        b, _ = self._where[i]
        b.batch.set_models([self.robots[j].model for j in b.members])  # friction edits
        self._load(i)

    def _sync_data(self, robot: MujocoBackend) -> None:
        """Copy robot's batch simulation (state and derived fields) into its own MjData."""
        b, sim = self._where[self.robots.index(robot)]
        b.batch.get_data(sim, robot._d)

    # ------------------------------------------------------------------ stepping
    def step(self, robots: Sequence[int] | None = None) -> None:
        """Advance robots ``robots`` (indices, default all) by one control period."""
        idx = range(self.n) if robots is None else robots
        chosen = set(idx)
        for b in self._batches:
            members = [sim for sim, i in enumerate(b.members) if i in chosen]
            if members:
                self._step_batch(b, members)

    def write_goal_ticks(self, robots: Sequence[int], goal_ticks: np.ndarray) -> None:
        """Goal positions of several robots at once: ``goal_ticks`` (R, 18) [ticks, integers
        0..1023], row k robot ``robots[k]``'s; the same as ``self.robots[i].write_goal_ticks
        (goal_ticks[k])`` for each k in order (latency queue included), validated in one go.
        Raises ValueError naming the first bad robot and, as
        :func:`~hexapod_gym.robot.servo_map.validate_ticks`, the problem."""
        rows = np.asarray(robots, dtype=np.int64).reshape(-1)
        a = np.asarray(goal_ticks)
        if a.shape != (rows.size, geometry.N_SERVOS):
            raise ValueError(f"goal_ticks must have shape ({rows.size}, 18) for {rows.size} "
                             f"robots, got {a.shape}")
        if rows.size and (rows.min() < 0 or rows.max() >= self.n):
            raise ValueError(f"robot indices must be in 0..{self.n - 1}, got {rows.tolist()}")
        if a.dtype.kind not in "iuf":
            raise ValueError(f"goal_ticks must be numeric, got dtype {a.dtype}")
        bad = ~((a >= geometry.MIN_TICK) & (a <= geometry.MAX_TICK))
        if a.dtype.kind == "f":
            bad |= a != np.rint(a)
        if bad.any():
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            try:
                validate_ticks(a[k])
            except ValueError as exc:
                raise ValueError(f"robot {int(rows[k])}: {exc}") from None
        self.rows.push_goals(rows, a.astype(np.int64))

    def _step_batch(self, b: _Batch, sims: list[int]) -> None:
        st = self.rows
        robots = [self.robots[b.members[s]] for s in sims]
        rows = b.rows[sims]
        sim_ids = np.array(sims, dtype=np.int64)
        dynamic = []
        for robot, sim in zip(robots, sims):
            if robot._closed:
                raise RuntimeError("backend is closed")
            if not robot._on_batch:
                robot._bind_engine(b.qpos, b.qvel, b.qfrc, b.frictionloss, b.site_xmat,
                                   b.sensordata, b.xmat, sim)
                robot._on_batch = True
            if robot._dynamic_terrain:
                dynamic.append(robot)
            robot._data_stale = True
        st.activate_due_goals(rows)
        load_friction = bool(st.load_friction_on[rows].any())
        t_before = b.time[sim_ids].copy()
        ids = list(sims)

        def engine_step() -> None:
            if load_friction:
                for robot, sim in zip(robots, sims):
                    robot.model.dof_frictionloss[:] = b.frictionloss[sim]
                b.batch.set_models([self.robots[i].model for i in b.members])
            for robot in dynamic:
                robot._built_terrain.update(robot._time_s)
            b.batch.step(ids, nstep=1)

        physics_steps(st, rows, sim_ids, self._substeps, robots[0], b.qpos, b.qvel, b.qfrc,
                      b.frictionloss, b.site_xmat, b.sensordata, robots, engine_step)
        # MuJoCo resets a simulation whose accelerations blow up: its clock goes back
        bad = np.flatnonzero(b.time[sim_ids] < t_before)
        if bad.size:
            robot = robots[int(bad[0])]
            raise RuntimeError(
                f"the MuJoCo simulation of robot {self.robots.index(robot)} diverged at t = "
                f"{robot._time_s:.3f} s (physics_hz={robot.config.physics_hz:g}); MuJoCo "
                f"reset it")

    def close(self) -> None:
        for robot in self.robots:
            robot._group = None
            robot.close()
        self._batches = []

    def __enter__(self) -> MujocoRobots:  # noqa: PYI034
        return self

    def __exit__(self, *exc) -> None:
        self.close()
