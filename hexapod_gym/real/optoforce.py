"""OptoForce 4-channel 3-axis DAQ (OMD-20-SE-40N sensors): configuration, frames, newtons, tare.

Sources: ``shared/reference/protocols.md`` (after the Shadow Robot ``optoforce`` ROS driver,
dissertation ref [90]); dissertation §4.2.3.1 (two DAQs of four sensors, six used), §4.3.2.3
(1000 Hz sampling, 15 Hz filter, §6.1.4.2 for why 1000 Hz) and Appendix A-2 (per-sensor z
sensitivities in counts/N, 398-407).

* Configuration (host to DAQ, USB CDC-ACM at 1 Mbps): ``AA 00 32 03 SPEED FILTER ZERO CHK_H
  CHK_L``, checksum the big-endian u16 sum of the first 7 bytes. SPEED 1 = 1000 Hz, 3 = 333,
  10 = 100, 33 = 30 (0 = stop); FILTER 0 = none, 1 = 500 Hz, 2 = 150, 3 = 50, 4 = 15, 5 = 5,
  6 = 1.5; ZERO 255 = tare in the DAQ, 0 = no tare.
* Data, 4-channel 3-axis DAQ: ``AA 07 08 1C``, counter (u16), status (u16), 12 x int16
  (Fx, Fy, Fz per channel), checksum (u16 sum of all previous bytes) = 34 bytes, big-endian.
  The fourth header byte is the payload length 28 = 0x1C (the Shadow driver's header tree lists
  0x10 for this frame; protocols.md and the payload length say 0x1C, which is used here).
* Status: 0 = no error; bits 4-9 overload flags, 10-12 sensor error, 13-15 DAQ error. A frame
  with a nonzero status marks the DAQ's readings invalid (overload is reported separately).
* Newtons = (counts - tare counts) / sensitivity [counts/N, per sensor and axis].
"""

from __future__ import annotations

import struct
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from hexapod_gym.real.stream_port import StreamPort

BAUDRATE = 1_000_000
DATA_HEADER = bytes([0xAA, 0x07, 0x08, 0x1C])
CONFIG_HEADER = bytes([0xAA, 0x00, 0x32, 0x03])
FRAME_LENGTH = 34
N_CHANNELS = 4

SPEED_CODES = {0: 0, 1000: 1, 333: 3, 100: 10, 30: 33}
FILTER_CODES = {0: 0, 500: 1, 150: 2, 50: 3, 15: 4, 5: 5, 1.5: 6}
SPEED_HZ = {v: k for k, v in SPEED_CODES.items()}
FILTER_HZ = {v: k for k, v in FILTER_CODES.items()}

#: OMD-20-SE-40N nominal capacity (Fx, Fy, Fz) [N] (OptoForce data sheet: 40 N compression,
#: +-10 N shear). A reading beyond PLAUSIBLE_CAPACITY_FACTOR x capacity is not physical.
OMD20_CAPACITY_N = (10.0, 10.0, 40.0)
PLAUSIBLE_CAPACITY_FACTOR = 2.0
#: A two-byte error that cancels in the u16 sum passes the checksum, so a reading is only
#: taken when AGREE_MIN of the last AGREE_WINDOW frames (consecutive counters, 1 ms apart at
#: 1000 Hz) agree within AGREE_TOL_N on every axis; it is their median. Design choice: 0.5 N
#: (200 counts) is ~1 % of the capacity; through the 15 Hz filter (§4.3.2.3) consecutive frames
#: differ by more only in the first ~20 ms of a hard touchdown (slope <= 2 pi 15 Hz x step).
AGREE_WINDOW = 5
AGREE_MIN = 4
AGREE_TOL_N = 0.5
#: A reading whose newest frame is older than this many frame periods is stale whatever
#: ``stale_s`` says (the stream stalled: at 1000 Hz, 20 ms = two 100 Hz control ticks).
STALL_FRAMES = 20
#: Configurations :meth:`OptoForceDaq.start` sends before it gives up (a bound; design choice).
START_ATTEMPTS = 3

STATUS_OVERLOAD_MASK = 0x03F0
STATUS_SENSOR_ERROR_MASK = 0x1C00
STATUS_DAQ_ERROR_MASK = 0xE000


class OptoForceError(RuntimeError):
    """A DAQ failure naming the port and the problem."""


class OptoForceDisconnected(OptoForceError):
    """The DAQ's serial device went away."""


def u16_sum(data: bytes) -> int:
    return sum(data) & 0xFFFF


def config_frame(speed_hz: float = 1000, filter_hz: float = 15, zero: bool = False) -> bytes:
    """The 9-byte configuration frame (§4.3.2.3 uses 1000 Hz and the 15 Hz filter).

    >>> config_frame(1000, 15, False).hex(" ").upper()
    'AA 00 32 03 01 04 00 00 E4'
    """
    if speed_hz not in SPEED_CODES:
        raise ValueError(f"speed_hz must be one of {sorted(SPEED_CODES)}, got {speed_hz}")
    if filter_hz not in FILTER_CODES:
        raise ValueError(f"filter_hz must be one of {sorted(FILTER_CODES)}, got {filter_hz}")
    body = CONFIG_HEADER + bytes([SPEED_CODES[speed_hz], FILTER_CODES[filter_hz], 255 if zero else 0])
    return body + struct.pack(">H", u16_sum(body))


def parse_config_frame(frame: bytes) -> tuple[float, float, bool]:
    """(speed_hz, filter_hz, zero) of a configuration frame; raises ValueError if malformed."""
    if len(frame) != 9 or frame[:4] != CONFIG_HEADER:
        raise ValueError(f"not an OptoForce configuration frame: {frame.hex(' ')}")
    if struct.unpack(">H", frame[7:9])[0] != u16_sum(frame[:7]):
        raise ValueError(f"configuration frame with a bad checksum: {frame.hex(' ')}")
    if frame[4] not in SPEED_HZ or frame[5] not in FILTER_HZ:
        raise ValueError(f"unknown speed/filter code in {frame.hex(' ')}")
    return SPEED_HZ[frame[4]], FILTER_HZ[frame[5]], frame[6] == 255


@dataclass(frozen=True)
class DaqFrame:
    """One 34-byte data frame: counter, status and counts (4, 3) int (Fx, Fy, Fz per channel)."""

    counter: int
    status: int
    counts: np.ndarray
    host_stamp_s: float = 0.0

    @property
    def ok(self) -> bool:
        """No sensor or DAQ error (overload flags alone do not make a frame invalid)."""
        return not (self.status & (STATUS_SENSOR_ERROR_MASK | STATUS_DAQ_ERROR_MASK))

    @property
    def overloaded(self) -> bool:
        return bool(self.status & STATUS_OVERLOAD_MASK)


def encode_frame(counter: int, status: int, counts: np.ndarray) -> bytes:
    """A 34-byte data frame (what the emulator sends); counts (4, 3), clipped to int16."""
    c = np.clip(np.rint(np.asarray(counts, float)), -32768, 32767).astype(int).reshape(12)
    body = DATA_HEADER + struct.pack(">HH12h", counter & 0xFFFF, status & 0xFFFF, *c.tolist())
    return body + struct.pack(">H", u16_sum(body))


def decode_frame(frame: bytes, host_stamp_s: float = 0.0) -> DaqFrame:
    """Decode one 34-byte frame; raises ValueError naming the problem."""
    if len(frame) != FRAME_LENGTH:
        raise ValueError(f"OptoForce frame must be {FRAME_LENGTH} bytes, got {len(frame)}")
    if frame[:4] != DATA_HEADER:
        raise ValueError(f"OptoForce frame header {frame[:4].hex(' ')} is not AA 07 08 1C")
    (chk,) = struct.unpack(">H", frame[-2:])
    if chk != u16_sum(frame[:-2]):
        raise ValueError(f"OptoForce frame with a bad checksum {chk:04X}")
    v = struct.unpack(">HH12h", frame[4:32])
    return DaqFrame(v[0], v[1], np.array(v[2:], dtype=np.int64).reshape(4, 3), host_stamp_s)


class DaqStreamParser:
    """Splits the DAQ's byte stream into frames, resynchronising on the header.

    A candidate frame with a bad checksum is skipped by one byte and counted in
    :attr:`bad_frames`; unknown bytes (e.g. a configuration response) are dropped.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.bad_frames = 0

    def feed(self, data: bytes, host_stamp_s: float = 0.0) -> list[DaqFrame]:
        buf = self._buf
        buf += data
        out: list[DaqFrame] = []
        while True:
            i = buf.find(DATA_HEADER)
            if i < 0:
                del buf[: max(0, len(buf) - 3)]
                return out
            if i:
                del buf[:i]
            if len(buf) < FRAME_LENGTH:
                return out
            frame = bytes(buf[:FRAME_LENGTH])
            if struct.unpack(">H", frame[-2:])[0] == u16_sum(frame[:-2]):
                out.append(decode_frame(frame, host_stamp_s))
                del buf[:FRAME_LENGTH]
            else:
                self.bad_frames += 1
                del buf[:1]


class OptoForceDaq:
    """One 4-channel DAQ on a serial port.

    sensitivities: (4, 3) counts per newton for (Fx, Fy, Fz) of each channel (Appendix A-2 gives
        z; the x/y values of the example config are placeholders).
    speed_hz, filter_hz: 1000 and 15 (§4.3.2.3).
    stale_s: a reading older than this [s] is reported invalid.
    clock: what stamps the frames and judges staleness [s] (time.monotonic; the lockstep HIL
        rig passes the simulator's clock).
    used: (4,) channels with a sensor; spare ones are not checked.
    """

    def __init__(
        self,
        port: str,
        sensitivities: np.ndarray,
        *,
        speed_hz: float = 1000,
        filter_hz: float = 15,
        stale_s: float = 0.1,
        timeout_s: float = 0.5,
        clock=time.monotonic,
        used: tuple[bool, ...] = (True,) * N_CHANNELS,
    ) -> None:
        self.clock = clock
        #: Channels with a sensor (the plausibility checks ignore spare ones).
        self.used = np.asarray(used, dtype=bool).reshape(N_CHANNELS)
        s = np.asarray(sensitivities, dtype=float)
        if s.shape != (N_CHANNELS, 3) or np.any(~np.isfinite(s)) or np.any(s == 0):
            raise ValueError(
                f"DAQ {port}: sensitivities must be (4, 3) finite nonzero counts/N, got {s.tolist()}"
            )
        self.port = port
        self.sensitivities = s
        self.speed_hz = speed_hz
        self.filter_hz = filter_hz
        self.stale_s = float(stale_s)
        #: Age beyond which a reading is invalid [s]: stale_s, capped at STALL_FRAMES periods.
        self.max_age_s = min(self.stale_s, STALL_FRAMES / speed_hz) if speed_hz else self.stale_s
        self.timeout_s = float(timeout_s)
        self.parser = DaqStreamParser()
        self.latest: DaqFrame | None = None
        self.frames = 0
        self.error_frames = 0
        self.tare_counts = np.zeros((N_CHANNELS, 3))
        #: The last plausible reading: median counts of agreeing frames (None: none yet).
        self.verified: DaqFrame | None = None
        #: Frames repeating the last counter (a stalled stream) and windows that did not agree.
        self.repeated_frames = 0
        self.disagreements = 0
        self.implausible = 0
        self._window: deque[DaqFrame] = deque(maxlen=AGREE_WINDOW)
        self._config = config_frame(speed_hz, filter_hz, False)  # validates both
        self._port = StreamPort(port, BAUDRATE, self.timeout_s, "the OptoForce DAQ",
                                OptoForceError, OptoForceDisconnected)

    def _write(self, data: bytes) -> None:
        self._port.write(data)

    def _read_available(self) -> bytes:
        return self._port.read_available()

    def start(self, zero_in_daq: bool = False) -> None:
        """Send the configuration (speed, filter, optional DAQ tare) and wait for a verified
        reading (AGREE_WINDOW consecutive frames); up to START_ATTEMPTS configurations, each
        waiting timeout_s / START_ATTEMPTS. Raises OptoForceError saying what was received."""
        per_try = self.timeout_s / START_ATTEMPTS
        for _ in range(START_ATTEMPTS):
            self._write(config_frame(self.speed_hz, self.filter_hz, zero_in_daq))
            self._window.clear()
            self.verified = None
            if self.wait_reading(per_try):
                return
        if self.frames == 0:
            raise OptoForceError(
                f"DAQ at {self.port}: no data frame in {START_ATTEMPTS} attempts of "
                f"{per_try:.2f} s after the configuration (check the port and the USB cable)")
        raise OptoForceError(
            f"DAQ at {self.port}: no {AGREE_MIN} of {AGREE_WINDOW} consecutive frames agreeing "
            f"within {AGREE_TOL_N} N in {START_ATTEMPTS} attempts of {per_try:.2f} s: "
            f"{self.frames} frames, {self.bad_frames} with a bad checksum, {self.error_frames} "
            f"with an error status, {self.repeated_frames} repeated, {self.disagreements} "
            "windows disagreeing (a noisy or lossy link, not the wiring)")

    def _verify(self, f: DaqFrame) -> None:
        """Add an error-free frame to the agreement window; update :attr:`verified`."""
        w = self._window
        if w and f.counter == w[-1].counter:
            self.repeated_frames += 1
            return
        if w and f.counter != (w[-1].counter + 1) & 0xFFFF:
            w.clear()  # a gap: the window must be consecutive frames
        w.append(f)
        if len(w) < AGREE_WINDOW:
            return
        stack = np.stack([x.counts for x in w]).astype(float)  # (W, 4, 3)
        med = np.median(stack, axis=0)
        tol = AGREE_TOL_N * np.abs(self.sensitivities)
        agree = np.all((np.abs(stack - med) <= tol)[:, self.used], axis=(1, 2))
        if int(agree.sum()) < AGREE_MIN:
            self.disagreements += 1
            return
        forces = (med - self.tare_counts) / self.sensitivities
        limit = PLAUSIBLE_CAPACITY_FACTOR * np.asarray(OMD20_CAPACITY_N)
        if np.any(np.abs(forces[self.used]) > limit):
            self.implausible += 1
            return
        newest = [x for x, a in zip(w, agree) if a][-1]  # the reading's frame: its counter, arrival
        self.verified = DaqFrame(newest.counter, newest.status, med, newest.host_stamp_s)

    def poll(self) -> DaqFrame | None:
        """Read what has arrived (never blocks); the latest frame (None: none yet)."""
        data = self._read_available()
        if data:
            now = self.clock()
            for f in self.parser.feed(data, now):
                self.frames += 1
                if not f.ok:
                    self.error_frames += 1
                    self._window.clear()
                else:
                    self._verify(f)
                self.latest = f
        return self.latest

    def wait_frame(self, timeout_s: float) -> DaqFrame | None:
        n0 = self.frames
        t_end = time.monotonic() + timeout_s
        while True:
            self.poll()
            if self.frames > n0:
                return self.latest
            if time.monotonic() >= t_end:
                return None
            time.sleep(0.0005)

    def wait_reading(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` [s] for a new verified reading; False on timeout."""
        v0 = self.verified
        t_end = time.monotonic() + timeout_s
        while True:
            self.poll()
            if self.verified is not None and self.verified is not v0:
                return True
            if time.monotonic() >= t_end:
                return False
            time.sleep(0.0005)

    def forces_n(self, now_s: float | None = None) -> tuple[np.ndarray, bool]:
        """(forces (4, 3) [N] per channel, valid). Invalid: no verified reading yet (see
        AGREE_WINDOW), the newest frame carrying a sensor/DAQ error, or a verified reading
        whose newest frame arrived more than :attr:`max_age_s` ago (repeated counters do not
        count as new frames); the forces are then NaN."""
        self.poll()
        f, v = self.latest, self.verified
        now = self.clock() if now_s is None else now_s
        if f is None or not f.ok or v is None or now - v.host_stamp_s > self.max_age_s:
            return np.full((N_CHANNELS, 3), np.nan), False
        return (v.counts - self.tare_counts) / self.sensitivities, True

    def tare(self, duration_s: float = 0.2) -> np.ndarray:
        """Software tare: average the counts over ``duration_s`` [s] (feet in the air!) and
        subtract them from now on. Returns the tare counts (4, 3)."""
        acc = []
        t_end = time.monotonic() + duration_s
        n_seen = self.frames
        while time.monotonic() < t_end or not acc:
            self.poll()
            if self.frames > n_seen and self.latest is not None and self.latest.ok:
                acc.append(self.latest.counts.astype(float))
                n_seen = self.frames
            if time.monotonic() > t_end + self.timeout_s:
                raise OptoForceError(f"DAQ at {self.port}: no valid frames to tare with")
            time.sleep(0.0005)
        self.tare_counts = np.mean(acc, axis=0)
        return self.tare_counts.copy()

    @property
    def bad_frames(self) -> int:
        return self.parser.bad_frames

    def close(self) -> None:
        """Stop the stream (best effort) and close the port; safe to call twice."""
        self._port.close(config_frame(0, self.filter_hz, False))
