"""OptoForce 4-channel 3-axis DAQ emulated on a pseudo-terminal.

It streams 34-byte frames only after a valid configuration frame (``AA 00 32 03 SPEED FILTER
ZERO CHK``), at the configured speed (1000 Hz for SPEED 1), from forces set with
:meth:`OptoForceDaqEmulator.set_forces` [N] and the per-channel sensitivities [counts/N]. ZERO 255
tares: the current counts become the zero. SPEED 0 stops the stream.

``pushed=True`` (hardware-in-the-loop) emits ``frames_per_push`` frames on each
:meth:`set_forces` instead of streaming on the wall clock. The reply faults of
:class:`~hexapod_gym.real.emulators.pty_device.Faults` apply to every frame; ``status`` sets
the status word (e.g. a sensor error, bit 10).
"""

from __future__ import annotations

import threading
import time

import numpy as np

from hexapod_gym.real import optoforce as of
from hexapod_gym.real.emulators.pty_device import PtyDevice


class OptoForceDaqEmulator(PtyDevice):
    """A 4-channel DAQ on a pty."""

    name = "optoforce"

    def __init__(
        self,
        sensitivities: np.ndarray,
        *,
        pushed: bool = False,
        frames_per_push: int = 1,
        noise_counts: float = 0.0,
        seed: int = 0,
    ) -> None:
        super().__init__()
        self.sensitivities = np.asarray(sensitivities, float).reshape(of.N_CHANNELS, 3)
        self.pushed = pushed
        self.frames_per_push = int(frames_per_push)
        self.noise_counts = float(noise_counts)
        self.status = 0
        self.configs: list[tuple[float, float, bool]] = []
        self.speed_hz: float = 0
        self.filter_hz: float = 0
        self.frames_sent = 0
        #: Set to a dict to record the ground truth: counter -> the counts (4, 3) sent.
        self.truth: dict[int, np.ndarray] | None = None
        self._rng = np.random.default_rng(seed)
        self._forces = np.zeros((of.N_CHANNELS, 3))
        self._zero_counts = np.zeros((of.N_CHANNELS, 3))
        self._counter = 0
        self._buf = bytearray()
        self._state_lock = threading.Lock()
        self._next = 0.0

    def set_forces(self, forces_n: np.ndarray) -> None:
        """Set the force on each channel (4, 3) [N]; in pushed mode also emit frames."""
        with self._state_lock:
            self._forces = np.asarray(forces_n, float).reshape(of.N_CHANNELS, 3).copy()
        if self.pushed and self.speed_hz:
            for _ in range(self.frames_per_push):
                self._emit()

    def _counts(self) -> np.ndarray:
        with self._state_lock:
            c = self._forces * self.sensitivities
        if self.noise_counts:
            c = c + self._rng.normal(0.0, self.noise_counts, c.shape)
        return c - self._zero_counts

    def _emit(self) -> None:
        self.frames_sent += 1

        def make() -> bytes:
            self._counter = (self._counter + 1) & 0xFFFF
            counts = self._counts()
            if self.truth is not None:  # the clean counts, before any fault touches the frame
                self.truth[self._counter] = np.clip(np.rint(counts), -32768, 32767)
            return of.encode_frame(self._counter, self.status, counts)

        self.send_frame(make)

    def noise_span(self, data: bytes) -> tuple[int, int]:
        return 4, len(data) - 2  # counter, status, counts; not the header or the checksum

    def on_bytes(self, data: bytes) -> None:
        buf = self._buf
        buf += data
        while True:
            i = buf.find(of.CONFIG_HEADER)
            if i < 0:
                del buf[: max(0, len(buf) - 3)]
                return
            del buf[:i]
            if len(buf) < 9:
                return
            try:
                speed, filt, zero = of.parse_config_frame(bytes(buf[:9]))
            except ValueError:
                del buf[:1]
                continue
            del buf[:9]
            self.configs.append((speed, filt, zero))
            if zero:
                with self._state_lock:
                    self._zero_counts = self._forces * self.sensitivities
            self.speed_hz, self.filter_hz = speed, filt
            self._next = time.monotonic()
            if self.pushed and speed:
                for _ in range(self.frames_per_push):
                    self._emit()  # the current sample at once

    def next_deadline(self) -> float | None:
        if self.pushed or not self.speed_hz:
            return None
        return self._next

    def on_idle(self, now: float) -> None:
        if self.pushed or not self.speed_hz:
            return
        period = 1.0 / self.speed_hz
        n = 0
        while now >= self._next and n < 20:
            self._emit()
            self._next += period
            n += 1
        if self._next < now:  # fell behind: skip rather than burst
            self._next = now + period
