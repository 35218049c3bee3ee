"""A non-blocking serial port for the streaming sensors (IMU, force DAQs), with the failures a
pulled cable produces turned into the driver's own errors."""

from __future__ import annotations

import termios


class StreamPort:
    """pyserial port opened non-blocking; ``write``/``read_available``/``close``.

    ``what`` names the device in messages ("the IMU", "the OptoForce DAQ"); ``open_error`` is
    raised when the port cannot be opened, ``disconnected`` when a read or write fails later.
    """

    def __init__(self, port: str, baudrate: int, timeout_s: float, what: str,
                 open_error: type[Exception], disconnected: type[Exception]) -> None:
        import serial

        self.port = port
        self.what = what
        self._disconnected = disconnected
        try:
            self._ser = serial.Serial(port, baudrate, timeout=0, write_timeout=timeout_s)
        except (serial.SerialException, OSError) as exc:
            raise open_error(
                f"cannot open {what} at {port!r}: {exc} (is it plugged in, and is the user in "
                "the dialout group?)"
            ) from None
        self.closed = False

    def write(self, data: bytes) -> None:
        import serial

        try:
            self._ser.write(data)
        except (serial.SerialException, OSError, termios.error) as exc:
            raise self._disconnected(f"{self.what} at {self.port}: write failed ({exc})") from None

    def read_available(self) -> bytes:
        """Whatever bytes have arrived (possibly none)."""
        import serial

        try:
            n = self._ser.in_waiting
            return self._ser.read(n) if n else b""
        except (serial.SerialException, OSError, TypeError, termios.error) as exc:
            raise self._disconnected(f"{self.what} at {self.port}: read failed ({exc})") from None

    def close(self, farewell: bytes = b"") -> None:
        """Send ``farewell`` (best effort: the device may be gone) and close; safe twice."""
        if self.closed:
            return
        self.closed = True
        try:
            if farewell:
                self._ser.write(farewell)
        except Exception:  # noqa: BLE001, S110 - the device may already be gone
            pass
        try:
            self._ser.close()
        except Exception:  # noqa: BLE001, S110
            pass
