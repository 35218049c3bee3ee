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
* Counter: the DAQ numbers its samples, one count per sample at the configured speed (1 ms at
  1000 Hz); it wraps at 2**16 (65.5 s). It is the DAQ's clock: :class:`OptoForceDaq` maps it
  onto the host sensor clock (:mod:`~hexapod_gym.real.sample_clock`; only frames that continue
  the counter of the frame before update the mapping, so a counter moved by line noise never
  does), and a reading's sample time is that of its frames, not of their arrival.

Readings and the agreement window (what a reading may hold, and for how long). A two-byte error
that cancels in the u16 sum passes the checksum, so a reading comes from AGREE_WINDOW = 5
consecutive error-free frames (counters n-4 .. n: 5 ms at 1000 Hz): per channel and axis a
robust straight line through them (Theil-Sen: the median of the ten pairwise slopes, then the
median intercept), and the reading is that line's value at the newest frame, n, whose sample
time it carries. The window agrees when AGREE_MIN = 4 frames, the newest two among them, lie
within AGREE_TOL_N of the line on every used axis (a frame with counts beyond
PLAUSIBLE_CAPACITY_FACTOR x capacity, a high-byte error, ends the run like a lost one). So a reading is within the tolerance (the
sensor's accuracy on x and y) of its newest frame, and one bad frame in five moves neither
the slope nor the intercept of a signal that is locally a straight line (six of the ten
pairs are clean). A line, not a flat median, because the 15 Hz-filtered force ramps by more
than 0.2 N across five frames whenever a foot loads or unloads (and a median would lag by two
frames). When the newest frame disagrees (noise in it, a step), the window ending one frame
earlier is tried, and so on back to the current reading. After a break in the run (a lost or
reordered frame: a counter gap; a frame with a bad checksum, lost to the parser; an error
frame; a repeated counter, not counted as a frame) or a window that disagrees (line noise in
two frames, a fast touchdown), :attr:`OptoForceDaq.verified` holds the last verified reading:
for at least the AGREE_WINDOW frames a new run needs, and for as long as no later window agrees.
:meth:`OptoForceDaq.forces_n` passes the held reading as valid only while its sample time is at
most :attr:`OptoForceDaq.max_age_s` old (min(stale_s, STALL_FRAMES / speed) = 20 ms at
1000 Hz); beyond, it is invalid (NaN). So a valid reading is at most 20 ms old, and the
RealBackend reports its true age. (The age is the sample time's, not the newest frame's
arrival: in lockstep every frame of a tick arrives at once, so a reading held from the tick
before would pass as fresh.) A frame carrying a sensor or DAQ error makes the reading invalid
at once.
"""

from __future__ import annotations

import struct
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from hexapod_gym.real.sample_clock import DeviceClock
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
#: OMD-20-SE-40N accuracy per axis (Fx, Fy, Fz) [N]: the data sheet's full-scale
#: non-linearity, 2 % of the nominal capacity in both z and xy (dissertation §4.2.3.1, its
#: ref [83]): 0.2 N shear, 0.8 N normal. (Hysteresis < 2 % and crosstalk < 5 % come on top of
#: it on a real sensor.) What a passed force is judged against in the fault tests.
OMD20_ACCURACY_N = (0.2, 0.2, 0.8)
#: A reading is the value at the newest frame of a robust line through AGREE_WINDOW
#: consecutive frames (counters n-4 .. n, 1 ms apart at 1000 Hz) of which AGREE_MIN, the
#: newest two among them, lie within AGREE_TOL_N (Fx, Fy, Fz) [N] of it (module docstring).
#: The reading is then within the tolerance of the newest frame, so the tolerance is the
#: sensor's accuracy on x and y (0.2 N; a wider tolerance about a flat median let windows
#: across a shear step pass off the force: docs/running_on_the_robot.md) and 0.5 N on z
#: (design choice, below the 0.8 N accuracy: ~1 % of the capacity).
AGREE_WINDOW = 5
AGREE_MIN = 4
AGREE_TOL_N = (OMD20_ACCURACY_N[0], OMD20_ACCURACY_N[1], 0.5)
#: A reading whose sample time is more than this many frame periods old is invalid whatever
#: ``stale_s`` says: 20 ms at 1000 Hz, two 100 Hz control ticks. The newest reading of a
#: working stream is about a frame old; a tick with no five consecutive good frames (lost
#: frames among its ten) may hold the reading of the tick before through it (10-15 ms), not
#: through two. Design choice (without such a bound, forces several ticks old passed as
#: valid: docs/running_on_the_robot.md).
STALL_FRAMES = 20
#: The frame counter's modulus.
COUNTER_WRAP = 1 << 16
#: Consecutive frames kept for the agreement windows of one poll (a backlog beyond this is
#: older than STALL_FRAMES anyway).
RUN_FRAMES = AGREE_WINDOW + STALL_FRAMES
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
    """One 34-byte data frame: counter, status and counts (4, 3) int (Fx, Fy, Fz per channel);
    host_stamp_s: its arrival on the driver's clock [s]; sample_s: (a verified reading) its
    sample time on that clock, from the counter (module docstring)."""

    counter: int
    status: int
    counts: np.ndarray
    host_stamp_s: float = 0.0
    sample_s: float | None = None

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


_PAIR_I, _PAIR_J = np.triu_indices(AGREE_WINDOW, 1)
_OFFSETS = np.arange(AGREE_WINDOW, dtype=float) - (AGREE_WINDOW - 1)


def robust_line(stack: np.ndarray, tol: np.ndarray, used: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Theil-Sen line through a window of frames (W, 4, 3) counts, per channel and axis:
    (its value at the newest frame (4, 3), which frames lie within ``tol`` (4, 3) of it on
    every used channel (W,) bool)."""
    slopes = (stack[_PAIR_J] - stack[_PAIR_I]) / (_PAIR_J - _PAIR_I)[:, None, None].astype(float)
    s = np.median(slopes, axis=0)
    trend = _OFFSETS[:, None, None] * s
    b = np.median(stack - trend, axis=0)
    resid = np.abs(stack - (b + trend))
    return b, np.all((resid <= tol)[:, used], axis=(1, 2))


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
    stale_s: a reading older than this [s] is reported invalid (capped by STALL_FRAMES).
    clock: the host sensor clock [s] (time.monotonic; the lockstep HIL rig passes the
        simulator's clock): frames are stamped with their arrival on it, readings with their
        sample time on it (the counter mapped by :attr:`clock_map`).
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
        #: The frame counter on the host sensor clock.
        self.clock_map = DeviceClock(speed_hz or 1000.0, COUNTER_WRAP)
        self._limit = PLAUSIBLE_CAPACITY_FACTOR * np.asarray(OMD20_CAPACITY_N)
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
        #: The current run of consecutive error-free frames (newest last).
        self._run: deque[DaqFrame] = deque(maxlen=RUN_FRAMES)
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
            self._run.clear()
            self.clock_map.reset()  # a new stream
            self.verified = None
            if self.wait_reading(per_try):
                return
        if self.frames == 0:
            raise OptoForceError(
                f"DAQ at {self.port}: no data frame in {START_ATTEMPTS} attempts of "
                f"{per_try:.2f} s after the configuration (check the port and the USB cable)")
        raise OptoForceError(
            f"DAQ at {self.port}: no {AGREE_MIN} of {AGREE_WINDOW} consecutive frames agreeing "
            f"within {AGREE_TOL_N} N (x, y, z) in {START_ATTEMPTS} attempts of {per_try:.2f} s: "
            f"{self.frames} frames, {self.bad_frames} with a bad checksum, {self.error_frames} "
            f"with an error status, {self.repeated_frames} repeated, {self.disagreements} "
            "windows disagreeing (a noisy or lossy link, not the wiring)")

    def _breaks_run(self, f: DaqFrame) -> bool:
        """An error frame, or one whose counts no OMD-20 can give (a valid-checksum error in a
        count's high byte; PLAUSIBLE_CAPACITY_FACTOR): it ends the run like a lost frame."""
        if not f.ok:
            return True
        forces = (f.counts[self.used] - self.tare_counts[self.used]) / self.sensitivities[self.used]
        return bool(np.any(np.abs(forces) > self._limit))

    def _ingest(self, f: DaqFrame) -> bool:
        """Add a frame to the run of consecutive error-free frames; True if it extends it."""
        run = self._run
        if not f.ok:
            self.error_frames += 1
            run.clear()
            return False
        if self._breaks_run(f):
            self.implausible += 1
            run.clear()
            return False
        if run and f.counter == run[-1].counter:
            self.repeated_frames += 1  # a stalled stream repeats its last frame
            return False
        if run and f.counter == (run[-1].counter + 1) % COUNTER_WRAP:
            # the counter continues the frame before: a true stamp, so it times the stream
            self.clock_map.observe(f.counter, f.host_stamp_s)
        else:
            run.clear()  # a gap: a window must be consecutive frames
        run.append(f)
        return True

    def _verify(self, n_new: int) -> None:
        """Update :attr:`verified` from the newest agreeing window that ends at one of the
        ``n_new`` frames just added (a backlog is drained at once: only its newest reading
        counts, and no window older than the current reading is looked at)."""
        run = list(self._run)
        w_n = AGREE_WINDOW
        if len(run) < w_n:
            return
        tol = np.asarray(AGREE_TOL_N) * np.abs(self.sensitivities)
        limit = PLAUSIBLE_CAPACITY_FACTOR * np.asarray(OMD20_CAPACITY_N)
        for end in range(len(run), max(w_n, len(run) - n_new + 1) - 1, -1):
            w = run[end - w_n:end]
            newest = w[-1]
            t = self.clock_map.to_host(newest.counter, newest.host_stamp_s)
            v = self.verified
            if v is not None and v.sample_s is not None and t <= v.sample_s:
                return
            stack = np.stack([x.counts for x in w]).astype(float)  # (W, 4, 3)
            line, agree = robust_line(stack, tol, self.used)
            if int(agree.sum()) < AGREE_MIN or not (agree[-1] and agree[-2]):
                self.disagreements += 1
                continue
            forces = (line - self.tare_counts) / self.sensitivities
            if np.any(np.abs(forces[self.used]) > limit):
                self.implausible += 1
                continue
            self.verified = DaqFrame(newest.counter, newest.status, line, newest.host_stamp_s, t)
            return

    def poll(self) -> DaqFrame | None:
        """Read what has arrived (never blocks: a backlog is drained at once); the latest frame
        (None: none yet)."""
        data = self._read_available()
        if data:
            now = self.clock()
            n_new = 0  # frames of the current run not looked at yet
            run = self._run
            for f in self.parser.feed(data, now):
                self.frames += 1
                if n_new and (self._breaks_run(f) or (
                        f.counter != run[-1].counter
                        and f.counter != (run[-1].counter + 1) % COUNTER_WRAP)):
                    self._verify(min(n_new, len(run)))  # the run ends here: its windows first
                    n_new = 0
                if self._ingest(f):
                    n_new += 1
                self.latest = f
            if n_new:
                self._verify(min(n_new, len(run)))
        return self.latest

    def reading_age_s(self, now_s: float | None = None) -> float:
        """Age [s] of :attr:`verified` on the sensor clock: now minus its sample time (inf:
        none yet)."""
        v = self.verified
        if v is None or v.sample_s is None:
            return float("inf")
        return (self.clock() if now_s is None else now_s) - v.sample_s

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
        """(forces (4, 3) [N] per channel, valid) of :attr:`verified`, sampled at its
        ``sample_s``. Invalid: no verified reading yet (see AGREE_WINDOW), the newest frame
        carrying a sensor/DAQ error, or a verified reading whose sample time is more than
        :attr:`max_age_s` old (repeated counters are not new frames); the forces are then NaN."""
        self.poll()
        f, v = self.latest, self.verified
        now = self.clock() if now_s is None else now_s
        if f is None or not f.ok or v is None or self.reading_age_s(now) > self.max_age_s:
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
