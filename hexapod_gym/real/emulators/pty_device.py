"""A serial device emulated behind a pseudo-terminal, in its own thread with select().

The client opens :attr:`PtyDevice.path` like any serial port (pyserial, dynamixel-sdk). Recipe
of ``shared/reference/protocols.md``: ``os.openpty()``, then ``tty.setraw`` on the slave at once
(a fresh pty echoes and translates CR); the baud rate is ignored; the emulator keeps its own
slave fd open (reads on the master raise EIO otherwise). :meth:`disconnect` closes the master,
so the client's next read or write fails as for an unplugged USB device.

Subclasses implement :meth:`on_bytes` (bytes from the client) and optionally :meth:`on_idle`
(called when select() times out or after input, for streaming devices) and
:meth:`next_deadline` (monotonic time of the next thing to stream).

Faults shared by every device (:class:`Faults`): ``no_answer`` (drop every reply),
``bad_checksum`` (corrupt the last byte of every reply), ``late_s`` (delay every reply),
``garbage`` (bytes prepended to every reply). Writes are non-blocking: when the client does not
read and the pty buffer is full, output is dropped and counted (like a USB device whose host
buffer overflows).
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import struct
import termios
import threading
import time
import tty
from dataclasses import dataclass


@dataclass
class Faults:
    """Fault injection switches; change them at any time from another thread."""

    no_answer: bool = False
    bad_checksum: bool = False
    late_s: float = 0.0
    garbage: bytes = b""


class PtyDevice:
    """Base class: a pty, a thread and a select() loop. Use as a context manager."""

    #: Name used in thread names and error messages.
    name = "device"

    def __init__(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        self._master = master
        self._slave = slave
        os.set_blocking(master, False)
        self.path = os.ttyname(slave)
        self.faults = Faults()
        self.bytes_in = 0
        self.bytes_out = 0
        self.dropped_bytes = 0
        self.connected = True
        self._io_lock = threading.RLock()  # held while handling input and while writing
        self._stop = threading.Event()
        self._wake_r, self._wake_w = os.pipe()
        self._thread = threading.Thread(target=self._run, name=f"emu-{self.name}", daemon=True)
        self._started = False

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> PtyDevice:
        if not self._started:
            self._started = True
            self._thread.start()
        return self

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the thread and close every fd; safe to call twice."""
        self._stop.set()
        self.wake()
        if self._started and self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        with self._io_lock:
            for attr in ("_master", "_slave", "_wake_r", "_wake_w"):
                fd = getattr(self, attr)
                if fd is not None:
                    try:
                        os.close(fd)
                    except OSError:
                        pass
                    setattr(self, attr, None)
        self.connected = False

    def disconnect(self) -> None:
        """Emulate unplugging: close the master end; the client's I/O fails from now on."""
        with self._io_lock:
            self.connected = False
            if self._master is not None:
                os.close(self._master)
                self._master = None
            # Closing the slave too makes the client's reads fail at once (EIO), as an
            # unplugged CDC-ACM device does, rather than block.
            if self._slave is not None:
                os.close(self._slave)
                self._slave = None
        self.wake()

    def wake(self) -> None:
        """Interrupt the select() of the device thread (e.g. after new data to stream)."""
        w = self._wake_w
        if w is not None:
            try:
                os.write(w, b"x")
            except OSError:
                pass

    # ------------------------------------------------------------------ subclass API
    def on_bytes(self, data: bytes) -> None:
        """Handle bytes received from the client (called in the device thread, lock held)."""

    def on_idle(self, now: float) -> None:
        """Stream whatever is due at ``now`` (monotonic s); called in the device thread."""

    def next_deadline(self) -> float | None:
        """Monotonic time [s] of the next streaming event, or None."""
        return None

    def send_reply(self, data: bytes) -> None:
        """Send a reply to a request, applying the reply faults."""
        f = self.faults
        if f.no_answer or not data:
            return
        if f.bad_checksum:
            data = data[:-1] + bytes([(data[-1] + 1) & 0xFF])
        if f.garbage:
            data = f.garbage + data
        if f.late_s > 0:
            time.sleep(f.late_s)
        self.write(data)

    def write(self, data: bytes) -> int:
        """Write to the client without blocking; bytes that do not fit are dropped and counted."""
        with self._io_lock:
            if self._master is None:
                return 0
            try:
                n = os.write(self._master, data)
            except BlockingIOError:
                n = 0
            except OSError as exc:
                if exc.errno in (errno.EIO, errno.EBADF):
                    return 0
                raise
            self.bytes_out += n
            self.dropped_bytes += len(data) - n
            return n

    def pending_input(self) -> int:
        """Bytes the client has written that the device thread has not read yet."""
        with self._io_lock:
            if self._master is None:
                return 0
            buf = fcntl.ioctl(self._master, termios.FIONREAD, b"\0\0\0\0")
            return struct.unpack("i", buf)[0]

    def client_queued(self) -> int:
        """Bytes sent to the client that are waiting in its input queue (not read yet)."""
        with self._io_lock:
            if self._slave is None:
                return 0
            buf = fcntl.ioctl(self._slave, termios.FIONREAD, b"\0\0\0\0")
            return struct.unpack("i", buf)[0]

    def wait_client_queued(self, n: int, timeout_s: float = 0.5) -> bool:
        """Wait until at least ``n`` bytes are readable by the client (a pty delivers written
        bytes asynchronously, through a kernel work queue); False on timeout."""
        t_end = time.monotonic() + timeout_s
        while self.client_queued() < n:
            if time.monotonic() >= t_end:
                return False
            time.sleep(0.0001)
        return True

    def wait_drained(self, timeout_s: float = 1.0, bytes_sent: int | None = None) -> bool:
        """Wait until the client's bytes have been handled; False on timeout.

        bytes_sent: the number of bytes the client has written in total (exact: waits until the
        device thread has received and handled that many). Without it: until nothing is pending
        on the master (bytes still inside the kernel's pty queue can be missed).
        """
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            with self._io_lock:
                if bytes_sent is not None:
                    if self.bytes_in >= bytes_sent:
                        return True
                elif self.pending_input() == 0:
                    return True
            time.sleep(0.0001)
        return False

    # ------------------------------------------------------------------ thread
    def _run(self) -> None:
        while not self._stop.is_set():
            deadline = self.next_deadline()
            timeout = 0.05 if deadline is None else max(0.0, min(0.05, deadline - time.monotonic()))
            fds = [self._wake_r] if self._wake_r is not None else []
            master = self._master
            if master is not None:
                fds.append(master)
            try:
                readable, _, _ = select.select(fds, [], [], timeout)
            except (OSError, ValueError):
                # An fd was closed under us (disconnect/close): loop and pick up the new state.
                time.sleep(0.001)
                continue
            if self._wake_r is not None and self._wake_r in readable:
                try:
                    os.read(self._wake_r, 4096)
                except OSError:
                    pass
            if master is not None and master in readable:
                with self._io_lock:
                    if self._master is None:
                        continue
                    try:
                        data = os.read(self._master, 4096)
                    except (BlockingIOError, InterruptedError):
                        data = b""
                    except OSError:
                        data = b""
                    if data:
                        self.bytes_in += len(data)
                        self.on_bytes(data)
            if self.connected:
                self.on_idle(time.monotonic())
