"""Opening the robot an episode runs on: the simulator, the emulated robot or the real one.

:class:`BackendSlot` holds the backend of a sequence of episodes and (re)opens it per episode:

* ``"sim"``: one :class:`~hexapod_gym.backends.sim.SimBackend`, reconfigured and reset for each
  episode (simulator ground truth: :class:`~hexapod_gym.episode.state.SimTruth`);
* ``"mujoco"``: the same in MuJoCo (:class:`~hexapod_gym.backends.mujoco_backend.
  MujocoBackend`, the optional second engine), with the same ground truth;
* ``"emulated"``: a fresh hardware-in-the-loop rig per episode (:class:`~hexapod_gym.real.hil.
  HilRig`: the real robot's stack over the pty emulators, driven by the simulator), since a
  :class:`~hexapod_gym.real.backend.RealBackend` cannot be put back;
* ``"real"``: the robot of the config, opened once; a reset restarts its clock and counters,
  it cannot move the robot.

On the emulated and real robot the state source is the robot's own estimate
(:class:`~hexapod_gym.episode.state.RobotEstimate`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hexapod_gym.backends.base import ServoBackend
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.engines import make_sim_backend
from hexapod_gym.episode.state import RobotEstimate, SimTruth
from hexapod_gym.terrain.base import Terrain

#: What a backend name may be.
BACKENDS = ("sim", "mujoco", "emulated", "real")
#: The simulated ones, and their physics engine (:data:`hexapod_gym.backends.engines.ENGINES`).
SIM_BACKENDS = {"sim": "pybullet", "mujoco": "mujoco"}
#: How the emulated robot's rig advances: with each step, or in real time.
HIL_MODES = ("lockstep", "realtime")


def open_backend(kind: str, *, sim_config: SimConfig | None = None,
                 terrain: Terrain | None = None, seed: int | None = 0, real_config: Any = None,
                 hil_mode: str = "lockstep") -> tuple[ServoBackend, Any]:
    """The one place a robot is opened by name, for the env, the rollout and the
    identification: (backend, rig).

    kind: one of :data:`BACKENDS`. "sim" / "mujoco": the simulator in that engine
    (``sim_config``, ``terrain``, ``seed``); "emulated": a hardware-in-the-loop rig (the real
    robot's stack over the pty emulators, the simulator of ``sim_config`` / ``terrain`` /
    ``seed`` behind them, ``hil_mode``), returned as ``rig`` to close after the backend;
    "real": the robot of ``real_config`` (a :class:`~hexapod_gym.real.config.RealConfig` or
    its YAML's path). ``rig`` is None but for "emulated". ValueError naming a bad kind or a
    missing robot config; the device errors of the real robot's drivers as they come."""
    if kind not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {kind!r}")
    if hil_mode not in HIL_MODES:
        raise ValueError(f"hil_mode must be one of {HIL_MODES}, got {hil_mode!r}")
    if kind in SIM_BACKENDS:
        return make_sim_backend(SIM_BACKENDS[kind], sim_config, terrain, seed), None
    if real_config is None:
        raise ValueError(f"backend={kind!r} needs the robot's config")
    if kind == "emulated":
        from hexapod_gym.real.hil import HilRig

        rig = HilRig(real_config, sim_config=sim_config, terrain=terrain, seed=seed,
                     mode=hil_mode)
        try:
            return rig.make_backend(), rig
        except BaseException:
            rig.close()
            raise
    from hexapod_gym.real.backend import make_real_backend

    return make_real_backend(real_config), None


class BackendSlot:
    """The backend of consecutive episodes (see the module docstring).

    kind: one of :data:`BACKENDS`. real_config: the robot's
    :class:`~hexapod_gym.real.config.RealConfig` (emulated, real). hil_mode: one of
    :data:`HIL_MODES` (emulated).
    """

    def __init__(self, kind: str, real_config: Any = None, hil_mode: str = "lockstep") -> None:
        if kind not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {kind!r}")
        if hil_mode not in HIL_MODES:
            raise ValueError(f"hil_mode must be one of {HIL_MODES}, got {hil_mode!r}")
        if kind not in SIM_BACKENDS and real_config is None:
            raise ValueError(f"backend={kind!r} needs the robot's config")
        self.kind = kind
        self.real_config = real_config
        self.hil_mode = hil_mode
        self.backend: ServoBackend | None = None
        self._rig = None

    def open(self, cfg: SimConfig, terrain: Terrain, seed: int,
             start_xy_m: Sequence[float]) -> tuple[ServoBackend, SimTruth | RobotEstimate]:
        """Create (first episode) or reset the backend; returns it and the episode's state
        source. cfg, terrain, seed: the simulator's (behind the emulators, on "emulated")."""
        if self.kind in SIM_BACKENDS:
            if self.backend is None:
                self.backend, _ = open_backend(self.kind, sim_config=cfg, terrain=terrain,
                                               seed=seed)
            else:
                self.backend.reconfigure(cfg, terrain)
                self.backend.reset(seed)
            return self.backend, SimTruth(self.backend)
        if self.kind == "emulated":
            self.close()
            self.backend, self._rig = open_backend("emulated", sim_config=cfg, terrain=terrain,
                                                   seed=seed, real_config=self.real_config,
                                                   hil_mode=self.hil_mode)
        elif self.backend is None:
            try:
                self.backend, _ = open_backend("real", real_config=self.real_config)
            except Exception as exc:
                exc.add_note(f"PhantomXPosture-v0 backend='real': the robot of "
                             f"{self.real_config.source} could not be opened")
                raise
        else:
            self.backend.reset(seed)  # the real robot stays where it is: clock, counters
        return self.backend, RobotEstimate(start_xy_m)

    def close(self) -> None:
        """Close the backend (the real backend's close switches the torque off) and the rig."""
        if self.backend is not None:
            self.backend.close()
        self.backend = None
        if self._rig is not None:
            self._rig.close()
        self._rig = None
