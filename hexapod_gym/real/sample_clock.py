"""A streaming sensor's own sample clock mapped onto the host's sensor clock.

The 3DM-GX3-25 stamps each reply with its timer (u32, 62 500 ticks/s) and the OptoForce DAQ
numbers its frames (u16 counter, one count per sample at the configured speed); both stamp the
sample on the device's clock, not when the host gets it. :class:`DeviceClock` turns such a
stamp into the time on the host's sensor clock (``time.monotonic`` on the robot, simulated time
in the lockstep rig) at which the sample was taken, so that a reading's age is the age of the
sample, not of its arrival.

Method (the minimum-delay filter of network clock synchronisation, e.g. NTP's clock filter):
with ``host = device + offset``, a frame that arrives at host time ``a`` and was sampled at
device time ``d`` has ``a - d = offset + delay`` with ``delay >= 0`` (the wire, USB, the OS and
how long the frame waited for the driver to read the port). Every frame is therefore an upper
bound on the offset, and the estimate is the least ``a - d`` over the frames that arrived in the
last :data:`WINDOW_S` (a sliding-window minimum): the mapping of the least-delayed frame.

* Error: the estimate is late by the least delay in the window, so ages come out short by that
  much (never long). The backend drains the ports every :data:`~hexapod_gym.real.backend.
  SENSOR_POLL_S` while it waits for the next tick, so a frame waits at most about that long
  to be read; over a window of hundreds of frames the least delay is that of a frame read
  promptly (the wire time of the fastest frame plus a fraction of a poll).
* So a mapped sample time is exact to within :data:`MAPPING_TOL_S`, late (never early): a
  reading is the truth at some instant in ``[sample_s - MAPPING_TOL_S, sample_s]``, which is
  what the fault tests check. (That is also the resolution of the DAQ's stamp: its counter
  names a 1 ms slot, not an instant in it.)
* A mapped sample time is never later than the frame's own arrival (``min(offset, a - d)``).
* A frame whose ``a - d`` lies more than :data:`LEAD_TOL_S` below the estimate claims to have
  been sampled after it arrived: its stamp was moved (valid-checksum line noise in the timer
  bytes) unless the next frame shows the same offset (the device clock stepped, or the first
  frames were delayed): :meth:`DeviceClock.host_time` returns None for the first such frame
  and re-anchors the window on the second.
* The estimate falls at once to a new least value, but rises (when the least-delayed frame
  leaves the window) no faster than :data:`MAX_DRIFT` allows: a stream that is late for a
  while (a blocked line, a stalled host: every frame of the window delayed) is not a clock
  that moved, and its samples must keep their true, old times.
* Wrap-around: the stamp is unwrapped to the value nearest the one the current estimate
  predicts for the arrival time (unambiguous while the device is heard at least every half
  wrap period: 32.8 s for the DAQ at 1000 Hz, 9.5 h for the GX3 timer).
* A device clock that steps back (a reset) makes its samples look old, so its readings go
  invalid; the drivers start a new mapping (:meth:`DeviceClock.reset`) when they (re)start a
  stream.
"""

from __future__ import annotations

from collections import deque

#: Length of the sliding window of the minimum [s]. Long enough to hold hundreds of frames of
#: a 100 Hz stream (one promptly read frame in it suffices), short enough that two crystals'
#: drift (100 ppm, a generous figure for both clocks together) moves the offset by 0.2 ms
#: only. Design choice.
WINDOW_S = 2.0
#: How fast the estimate may rise [s/s]: the drift of two crystal clocks, 100 ppm each (a
#: generous tolerance for a microcontroller's crystal; design choice). A delay that lasts T
#: seconds makes the estimate late by at most MAX_DRIFT x T (0.2 ms per second).
MAX_DRIFT = 2e-4
#: The mapping's lateness taken as its bound [s]: twice SENSOR_POLL_S (1 ms), the longest a
#: frame waits to be read while the port is drained every millisecond (the backend's drain
#: between ticks, the drivers' own waits at start), with the thread's scheduling slack. Over a
#: window of hundreds of frames the least wait is well below it (the real-time HIL rig's
#: figures: docs/running_on_the_robot.md). On the robot
#: the least delay also holds the wire time (a 67-byte GX3 reply takes 5.8 ms at 115200 baud,
#: a 34-byte DAQ frame 0.34 ms at 1 Mbps), by which its ages come out short; and while the
#: backend sits in a SYNC_READ (~3 ms) nothing is drained. Design choice.
MAPPING_TOL_S = 0.002
#: How far below the estimate a frame's ``arrival - device time`` may lie before it counts as
#: sampled after it arrived [s]: the estimate's own lateness (about one host poll of
#: SENSOR_POLL_S, 1 ms, and up to 5 ms where a driver is polled at a test's pace). A GX3 timer
#: moved by line noise stays on its 100 Hz grid (imu.TIMER_GRID_TOL_TICKS, 0.5 ms) only when
#: it moved by two periods or more (20.4 ms for +-5 x 255 ticks; single-byte moves: 90 ms),
#: well beyond it. Design choice.
LEAD_TOL_S = 0.005


class DeviceClock:
    """Maps a device's sample stamps (integer ticks that wrap) onto the host sensor clock.

    ticks_per_s: the device clock's rate (62 500 for the GX3 timer, the DAQ's speed in Hz for
        its frame counter); wrap: the stamp's modulus (2**32, 2**16).
    """

    def __init__(self, ticks_per_s: float, wrap: int, *, window_s: float = WINDOW_S,
                 lead_tol_s: float = LEAD_TOL_S, max_drift: float = MAX_DRIFT) -> None:
        self.ticks_per_s = float(ticks_per_s)
        self.wrap = int(wrap)
        self.window_s = float(window_s)
        self.lead_tol_s = float(lead_tol_s)
        self.max_drift = float(max_drift)
        self._t_last = 0.0
        #: The estimate [s] (host = device + offset); None before the first frame.
        self.offset_s: float | None = None
        #: Frames judged sampled after their arrival (see the module docstring).
        self.ahead_frames = 0
        self.reanchors = 0
        self._min: deque[tuple[float, float]] = deque()  # (arrival, arrival - device), increasing
        self._ahead: float | None = None

    def device_s(self, ticks: int, arrival_s: float) -> float:
        """The device time [s] of a stamp, unwrapped near what the estimate predicts."""
        if self.offset_s is None:
            return ticks / self.ticks_per_s
        expected = (arrival_s - self.offset_s) * self.ticks_per_s
        k = round((expected - ticks) / self.wrap)
        return (ticks + k * self.wrap) / self.ticks_per_s

    def host_time(self, ticks: int, arrival_s: float) -> float | None:
        """Host sensor-clock time [s] at which the sample with this stamp was taken, for a frame
        that arrived at ``arrival_s``; None for a stamp that claims a sample taken after its
        arrival (more than LEAD_TOL_S ahead of the estimate) and is not confirmed by the frame
        before it. Does not update the estimate (:meth:`observe` does)."""
        d = self.device_s(ticks, arrival_s)
        v = arrival_s - d
        if self.offset_s is None or v >= self.offset_s - self.lead_tol_s:
            self._ahead = None
            return d + (v if self.offset_s is None else min(self.offset_s, v))
        if self._ahead is not None and abs(v - self._ahead) <= self.lead_tol_s:
            # Two frames in a row put the offset at the same earlier value: the device clock
            # stepped (or the first frames were delayed). Re-anchor on them.
            self._min.clear()
            self._min.append((arrival_s, v))
            self.offset_s = v
            self._ahead = None
            self.reanchors += 1
            return arrival_s
        self._ahead = v
        self.ahead_frames += 1
        return None

    def to_host(self, ticks: int, arrival_s: float) -> float:
        """Host sensor-clock time [s] of a stamp, with no check (for stamps confirmed
        otherwise, e.g. a frame counter that continues the one before)."""
        d = self.device_s(ticks, arrival_s)
        v = arrival_s - d
        return d + (v if self.offset_s is None else min(self.offset_s, v))

    def observe(self, ticks: int, arrival_s: float) -> None:
        """Add an accepted frame to the window of the minimum."""
        v = arrival_s - self.device_s(ticks, arrival_s)
        m = self._min
        while m and m[-1][1] >= v:
            m.pop()
        m.append((arrival_s, v))
        while m[0][0] < arrival_s - self.window_s:
            m.popleft()
        least = m[0][1]
        if self.offset_s is None or least <= self.offset_s:
            self.offset_s = least
        else:  # the least-delayed frame left the window: rise no faster than clocks drift
            self.offset_s = min(least, self.offset_s
                                + self.max_drift * max(arrival_s - self._t_last, 0.0))
        self._t_last = arrival_s

    def reset(self) -> None:
        """Forget the estimate (a new stream whose clock may not continue the old one)."""
        self.offset_s = None
        self._min.clear()
        self._ahead = None
