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
                self.backend = make_sim_backend(SIM_BACKENDS[self.kind], cfg, terrain, seed)
            else:
                self.backend.reconfigure(cfg, terrain)
                self.backend.reset(seed)
            return self.backend, SimTruth(self.backend)
        if self.kind == "emulated":
            from hexapod_gym.real.hil import HilRig

            self.close()
            self._rig = HilRig(self.real_config, sim_config=cfg, terrain=terrain, seed=seed,
                               mode=self.hil_mode)
            try:
                self.backend = self._rig.make_backend()
            except BaseException:
                self.close()
                raise
        elif self.backend is None:
            from hexapod_gym.real.backend import make_real_backend

            try:
                self.backend = make_real_backend(self.real_config)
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
