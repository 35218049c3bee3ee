"""Hardware-in-the-loop: the real backend, its drivers and a controller against the PyBullet
robot through real serial I/O.

:class:`HilRig` puts a :class:`~hexapod_gym.backends.sim.SimBackend` behind the three emulators
of :mod:`hexapod_gym.real.emulators` (each on its own pty and thread): present positions, IMU
orientation and foot forces come from the simulator; goal positions written to the emulated
servos go to the simulator. :meth:`HilRig.make_backend` returns a
:class:`~hexapod_gym.real.backend.RealBackend` whose config points at the ptys, so the
:class:`~hexapod_gym.real.bus.DynamixelBus` (dynamixel-sdk), :class:`~hexapod_gym.real.imu.Gx3Imu`
and :class:`~hexapod_gym.real.optoforce.OptoForceDaq` run unchanged.

Two clocks:

* ``mode="lockstep"`` (default; tests): :meth:`RealBackend.step` advances the simulator by one
  control period after every byte the backend wrote has been handled by the servo emulator,
  then pushes the new sensor state into the emulators (one IMU reply, ``control_period x 1000``
  DAQ frames; the IMU's timer and the DAQ's frame counter carry the simulated time: the DAQ's
  frames between two ticks sample the straight line between the simulator's forces at them,
  :mod:`~hexapod_gym.real.emulators.optoforce`). Sensor staleness is judged in simulated time
  and the bus timeout is raised to 500 ms, so a loaded host does not change the result. Serial
  I/O is real, the simulated time is exact, so a run differs from the same run on the
  SimBackend only by what the wire does to the numbers: float32 IMU matrices, integer DAQ
  counts (1/400 N; the DAQ driver's line through the tick's last five frames is the tick's
  force to that rounding), and the SYNC_WRITE/SYNC_READ path.
* ``mode="realtime"``: a thread steps the simulator on the wall clock; the backend uses its
  ordinary :class:`~hexapod_gym.real.backend.WallClock`, the IMU streams at 100 Hz and the DAQs
  at 1000 Hz on the wall clock, each sample carrying the state at its own slot on the stream's
  grid (the DAQs' forces ramp in over each 10 ms push, one push behind the simulator, as a
  15 Hz-filtered force is continuous). Timing then matters as on the robot (late reads,
  jitter).

The simulated servos are always powered: torque-enable writes are recorded by the servo
emulator (:attr:`ServoBusEmulator.torque_writes`) but do not make the simulated robot limp.
"""

from __future__ import annotations

import threading
import time
from dataclasses import replace

import numpy as np

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.real import optoforce as of
from hexapod_gym.real.backend import RealBackend, WallClock
from hexapod_gym.real.config import RealConfig, load_config
from hexapod_gym.real.emulators import Gx3Emulator, OptoForceDaqEmulator, ServoBusEmulator
from hexapod_gym.robot.ax12 import encode_present_load
from hexapod_gym.terrain.base import Terrain


class LockstepClock:
    """A :class:`~hexapod_gym.real.backend.TickClock` that advances the rig's simulator."""

    def __init__(self, rig: HilRig) -> None:
        self.rig = rig
        self._t0 = 0.0
        #: The backend's bus (set by :meth:`HilRig.make_backend`): its byte count makes the
        #: drain exact.
        self.bus = None

    def start(self) -> None:
        self._t0 = self.rig.sim.time_s

    def wait(self) -> float:
        self.rig.advance(None if self.bus is None else self.bus.bytes_written)
        return 0.0

    def now(self) -> float:
        return self.rig.sim.time_s - self._t0

    def sensor_time(self) -> float:
        """Sensor stamps and staleness in simulated time (a stalled host is not a stale
        sensor in lockstep)."""
        return self.rig.sim.time_s


class HilRig:
    """Simulator + emulated USB2AX bus, 3DM-GX3-25 and OptoForce DAQs. Context manager.

    config: the real robot's config (default: the shipped example); its ports are replaced by
        the emulators' ptys in :attr:`config`.
    sim_config, terrain, seed: for the SimBackend (its control period is set to the config's).
    mode: "lockstep" or "realtime" (module docstring).
    timing: let the servo emulator delay replies by the real bus time (~3 ms per SYNC_READ).
    """

    def __init__(
        self,
        config: RealConfig | None = None,
        *,
        sim_config: SimConfig | None = None,
        terrain: Terrain | None = None,
        seed: int | None = 0,
        mode: str = "lockstep",
        timing: bool = False,
    ) -> None:
        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be 'lockstep' or 'realtime', got {mode!r}")
        base = config if config is not None else load_config()
        self.mode = mode
        sc = sim_config or SimConfig()
        sc = replace(sc, control_period_s=base.control_period_s)
        self.sim = SimBackend(sc, terrain=terrain, seed=seed)
        self._lock = threading.RLock()
        self._raw_goal: dict[int, int] = {}
        self._goal_dirty = False
        self._emus: list = []
        try:
            lockstep = mode == "lockstep"
            self.bus_emu = ServoBusEmulator(base.bus.servo_ids, timing=timing, on_goal=self._on_goal)
            self._emus.append(self.bus_emu)
            self.imu_emu = None
            if base.imu is not None:
                self.imu_emu = Gx3Emulator(rate_hz=None if lockstep else 100.0,
                                           mounting=np.array(base.imu.mounting))
                self._emus.append(self.imu_emu)
            self.daq_emus: list[OptoForceDaqEmulator] = []
            if base.force is not None:
                per_push = max(1, round(base.control_period_s * base.force.speed_hz))
                for d in base.force.daqs:
                    sens = np.full((of.N_CHANNELS, 3), 400.0)
                    for c, ch in enumerate(d.channels):
                        if ch is not None:
                            sens[c] = ch.sensitivity
                    e = OptoForceDaqEmulator(sens, pushed=lockstep, frames_per_push=per_push)
                    self.daq_emus.append(e)
                    self._emus.append(e)
            if lockstep:
                # Exactness, not timing, is the point of lockstep: a status packet that a loaded
                # host delivers after 34 ms must not turn into a missing reading.
                base = replace(base, bus=replace(base.bus, timeout_ms=max(base.bus.timeout_ms, 500.0)))
            self.config = base.with_ports(
                bus=self.bus_emu.path,
                imu=self.imu_emu.path if self.imu_emu else None,
                daqs=[e.path for e in self.daq_emus] if self.daq_emus else None,
            )
            ids = list(base.bus.servo_ids)
            raw0 = self.config.to_raw_ticks(self.sim.initial_goal_ticks)
            for i, v in zip(ids, raw0):
                self.bus_emu.set_register(i, 30, int(v), 2)
                self._raw_goal[i] = int(v)
            for e in self._emus:
                e.start()
            self._push_state()
        except BaseException:
            self.close()
            raise
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.sim_steps = 0
        self.late_steps = 0
        if mode == "realtime":
            self._thread = threading.Thread(target=self._run_realtime, name="hil-sim", daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ emulator <-> sim
    def _on_goal(self, goals: dict[int, int]) -> None:
        with self._lock:
            self._raw_goal.update(goals)
            self._goal_dirty = True

    def _apply_goal(self) -> None:
        with self._lock:
            if not self._goal_dirty:
                return
            raw = np.array([self._raw_goal[i] for i in self.config.bus.servo_ids])
            self._goal_dirty = False
        self.sim.write_goal_ticks(self.config.from_raw_ticks(raw))

    def _push_state(self) -> None:
        cfg = self.config
        raw = cfg.to_raw_ticks(self.sim.read_present_ticks())
        self.bus_emu.set_present(dict(zip(cfg.bus.servo_ids, raw.tolist())))
        # Present Load (register 40-41): the simulated servos' drive, in the bus direction
        words = encode_present_load(np.asarray(cfg.bus.signs) * self.sim.read_present_load())
        self.bus_emu.set_present_load(dict(zip(cfg.bus.servo_ids, words.tolist())))
        imu = self.sim.read_imu()
        if self.imu_emu is not None:
            self.imu_emu.set_body_state(imu.quaternion_wxyz, imu.angular_rate_rad_s,
                                        stamp_s=self.sim.time_s if self.mode == "lockstep" else None)
        if cfg.force is not None:
            forces = self.sim.read_foot_forces_n()
            for e, d in zip(self.daq_emus, cfg.force.daqs):
                f = np.zeros((of.N_CHANNELS, 3))
                for c, ch in enumerate(d.channels):
                    if ch is not None:
                        f[c] = forces[ch.leg] * np.asarray(ch.axis_signs)
                e.set_forces(f, stamp_s=self.sim.time_s if self.mode == "lockstep" else None)

    def advance(self, bus_bytes_sent: int | None = None) -> None:
        """Lockstep: wait until the servo emulator has handled every byte sent
        (``bus_bytes_sent``: the client's total), apply the goal, step the simulator one
        control period, push the new sensor state and wait until the client can read it."""
        if not self.bus_emu.wait_drained(timeout_s=2.0, bytes_sent=bus_bytes_sent):
            raise TimeoutError("HIL: the servo emulator did not drain its input within 2 s")
        with self._lock:
            self._apply_goal()
            self.sim.step()
            self.sim_steps += 1
            sensors = [e for e in (self.imu_emu, *self.daq_emus) if e is not None]
            before = [(e.client_queued(), e.bytes_out) for e in sensors]
            self._push_state()
            for e, (q0, n0) in zip(sensors, before):
                if not e.wait_client_queued(q0 + e.bytes_out - n0, timeout_s=0.5):
                    raise TimeoutError(f"HIL: {e.name} data did not reach the client in 0.5 s")

    def _run_realtime(self) -> None:
        period = self.config.control_period_s
        nxt = time.monotonic() + period
        while not self._stop.is_set():
            with self._lock:
                self._apply_goal()
                self.sim.step()
                self.sim_steps += 1
                self._push_state()
            now = time.monotonic()
            if now > nxt:
                self.late_steps += 1
                nxt = now + period
            else:
                self._stop.wait(nxt - now)
                nxt += period

    # ------------------------------------------------------------------ backends
    def clock(self) -> LockstepClock | WallClock:
        if self.mode == "lockstep":
            return LockstepClock(self)
        return WallClock(self.config.control_period_s)

    def make_backend(self, **kwargs) -> RealBackend:
        """A RealBackend on the emulators' ptys (with the rig's clock)."""
        clock = self.clock()
        backend = RealBackend(self.config, clock=clock, **kwargs)
        if isinstance(clock, LockstepClock):
            clock.bus = backend.bus
        return backend

    def torque_states(self) -> dict[int, bool]:
        return {i: self.bus_emu.torque_enabled(i) for i in self.config.bus.servo_ids}

    def close(self) -> None:
        """Stop the simulator thread, the emulators and the simulator; safe to call twice."""
        stop = getattr(self, "_stop", None)
        if stop is not None:
            stop.set()
        t = getattr(self, "_thread", None)
        if t is not None:
            t.join(timeout=2.0)
        for e in getattr(self, "_emus", []):
            e.close()
        self.sim.close()

    def __enter__(self) -> HilRig:  # noqa: PYI034 (py3.10 has no typing.Self)
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["HilRig", "LockstepClock"]
