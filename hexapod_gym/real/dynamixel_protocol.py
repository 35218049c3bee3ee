"""Dynamixel protocol 1.0 packets and the USB2AX SYNC_READ, as pure byte functions.

Sources (``shared/reference/protocols.md``): ROBOTIS e-manual, protocol 1.0 and the AX-12A
control table; Xevel's USB2AX firmware documentation (SYNC_READ 0x84, the adapter's own ID 0xFD).

* Instruction packet: ``FF FF ID LEN INST P1..PN CHK``, ``LEN = N + 2``,
  ``CHK = ~(ID + LEN + INST + sum(P)) & 0xFF``.
* Status packet: ``FF FF ID LEN ERR P1..PN CHK``.
* SYNC_WRITE (0x83, ID 0xFE): ``addr, L, [id, d1..dL] per servo``; no reply.
* USB2AX SYNC_READ (0x84, ID 0xFD): request ``addr, L, id1..idN``; the reply is one status
  packet from ID 0xFD whose parameters are L bytes per servo, in request order. A servo that does
  not answer (or answers with a bad checksum) contributes L bytes of 0xFF; servo error bits are
  not passed on. Firmware v05 limit: ``L * N <= 229``.

Words are little-endian. Nothing here touches a serial port.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

HEADER = b"\xff\xff"
BROADCAST_ID = 0xFE
USB2AX_ID = 0xFD

# --- instructions (protocol 1.0) ---
INST_PING = 0x01
INST_READ = 0x02
INST_WRITE = 0x03
INST_REG_WRITE = 0x04
INST_ACTION = 0x05
INST_RESET = 0x06
INST_SYNC_WRITE = 0x83
#: USB2AX extension (not a ROBOTIS instruction).
INST_SYNC_READ = 0x84

#: USB2AX firmware v05: at most this many data bytes in one SYNC_READ reply (L * N).
USB2AX_SYNC_READ_MAX_BYTES = 229

# --- AX-12A control table (address, size in bytes), ROBOTIS e-manual ---
ADDR_MODEL_NUMBER = 0  # 2 bytes, 12 for the AX-12A
ADDR_ID = 3
ADDR_BAUD_RATE = 4  # 2 Mbps / (value + 1); 1 = 1 Mbps
ADDR_RETURN_DELAY = 5  # units of 2 us, factory 250
ADDR_CW_ANGLE_LIMIT = 6  # 2 bytes
ADDR_CCW_ANGLE_LIMIT = 8  # 2 bytes
ADDR_TEMPERATURE_LIMIT = 11
ADDR_MAX_TORQUE = 14  # 2 bytes (EEPROM)
ADDR_STATUS_RETURN_LEVEL = 16
ADDR_TORQUE_ENABLE = 24
ADDR_LED = 25
ADDR_CW_COMPLIANCE_MARGIN = 26
ADDR_CCW_COMPLIANCE_MARGIN = 27
ADDR_CW_COMPLIANCE_SLOPE = 28
ADDR_CCW_COMPLIANCE_SLOPE = 29
ADDR_GOAL_POSITION = 30  # 2 bytes
ADDR_MOVING_SPEED = 32  # 2 bytes, 0 = maximum
ADDR_TORQUE_LIMIT = 34  # 2 bytes (RAM), 0..1023
ADDR_PRESENT_POSITION = 36  # 2 bytes
ADDR_PRESENT_SPEED = 38  # 2 bytes
ADDR_PRESENT_LOAD = 40  # 2 bytes: bit 10 direction, 0..1023 x 0.1 %
ADDR_PRESENT_VOLTAGE = 42  # x 0.1 V
ADDR_PRESENT_TEMPERATURE = 43  # deg C
ADDR_MOVING = 46
ADDR_PUNCH = 48  # 2 bytes

AX12A_MODEL_NUMBER = 12
CONTROL_TABLE_SIZE = 50

#: Status packet error bits (protocol 1.0).
ERROR_BITS: dict[int, str] = {
    0: "input voltage",
    1: "angle limit",
    2: "overheating",
    3: "range",
    4: "checksum",
    5: "overload",
    6: "instruction",
}


class ProtocolError(ValueError):
    """A byte sequence that is not a valid Dynamixel protocol 1.0 packet."""


def checksum(body: bytes | Sequence[int]) -> int:
    """Protocol 1.0 checksum of ``ID LEN INST/ERR params``: ``~sum & 0xFF``."""
    return (~sum(body)) & 0xFF


def instruction_packet(servo_id: int, instruction: int, params: bytes | Sequence[int] = b"") -> bytes:
    """``FF FF ID LEN INST P.. CHK`` for one instruction.

    >>> instruction_packet(1, INST_PING).hex(" ").upper()
    'FF FF 01 02 01 FB'
    """
    p = bytes(params)
    _check_byte(servo_id, "servo_id")
    if len(p) + 2 > 0xFF:
        raise ProtocolError(f"too many parameters ({len(p)}) for one packet")
    body = bytes([servo_id, len(p) + 2, instruction]) + p
    return HEADER + body + bytes([checksum(body)])


def status_packet(servo_id: int, error: int = 0, params: bytes | Sequence[int] = b"") -> bytes:
    """``FF FF ID LEN ERR P.. CHK``: what a servo (or the USB2AX) answers.

    >>> status_packet(1).hex(" ").upper()
    'FF FF 01 02 00 FC'
    """
    return instruction_packet(servo_id, error, params)


@dataclass(frozen=True)
class Packet:
    """A parsed packet: id, instruction (or error byte of a status packet) and parameters."""

    servo_id: int
    code: int
    params: bytes

    @property
    def error(self) -> int:
        """The error byte, for a status packet."""
        return self.code


def parse_packet(data: bytes) -> Packet:
    """Parse exactly one packet (instruction or status); raises ProtocolError naming the problem."""
    if len(data) < 6:
        raise ProtocolError(f"packet too short ({len(data)} bytes): {data.hex(' ')}")
    if data[:2] != HEADER:
        raise ProtocolError(f"packet does not start with FF FF: {data.hex(' ')}")
    length = data[3]
    if len(data) != length + 4:
        raise ProtocolError(f"LEN byte says {length + 4} bytes, got {len(data)}")
    body = data[2:-1]
    if checksum(body) != data[-1]:
        raise ProtocolError(
            f"bad checksum {data[-1]:02X} (expected {checksum(body):02X}): {data.hex(' ')}"
        )
    return Packet(data[2], data[4], bytes(data[5:-1]))


def split_packets(buffer: bytearray) -> list[bytes]:
    """Take every complete packet off the front of ``buffer`` (in place); keep a partial tail.

    Bytes before a header are dropped (resynchronisation). Checksums are not checked here.
    """
    out: list[bytes] = []
    while True:
        start = buffer.find(HEADER)
        if start < 0:
            # Keep one trailing 0xFF: it may be the first header byte.
            keep = 1 if buffer[-1:] == b"\xff" else 0
            del buffer[: len(buffer) - keep]
            return out
        # FF FF FF ...: the header is the last two FFs before a non-FF id.
        while start + 2 < len(buffer) and buffer[start + 2] == 0xFF:
            start += 1
        if start:
            del buffer[:start]
        if len(buffer) < 4:
            return out
        n = buffer[3] + 4
        if len(buffer) < n:
            return out
        out.append(bytes(buffer[:n]))
        del buffer[:n]


def error_names(error: int) -> list[str]:
    """Names of the error bits set in a status packet's ERR byte."""
    return [name for bit, name in ERROR_BITS.items() if error & (1 << bit)]


# ---------------------------------------------------------------------- instructions
def ping_packet(servo_id: int) -> bytes:
    return instruction_packet(servo_id, INST_PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    return instruction_packet(servo_id, INST_READ, [address, length])


def write_packet(servo_id: int, address: int, data: bytes | Sequence[int]) -> bytes:
    return instruction_packet(servo_id, INST_WRITE, bytes([address]) + bytes(data))


def sync_write_packet(address: int, length: int, data: Mapping[int, bytes | Sequence[int]]) -> bytes:
    """SYNC_WRITE (0x83) to ID 0xFE: ``addr, L, [id, d1..dL]...``.

    >>> sync_write_packet(0x1E, 4, {0: [0x10, 0, 0x50, 1], 1: [0x20, 2, 0x60, 3]}).hex(" ").upper()
    'FF FF FE 0E 83 1E 04 00 10 00 50 01 01 20 02 60 03 67'
    """
    params = bytearray([address, length])
    for servo_id, d in data.items():
        d = bytes(d)
        if len(d) != length:
            raise ProtocolError(f"servo {servo_id}: {len(d)} data bytes, expected {length}")
        _check_byte(servo_id, "servo_id")
        params.append(servo_id)
        params += d
    return instruction_packet(BROADCAST_ID, INST_SYNC_WRITE, params)


def sync_read_packet(address: int, length: int, ids: Sequence[int]) -> bytes:
    """USB2AX SYNC_READ (0x84) request to ID 0xFD: ``addr, L, id1..idN``."""
    if length * len(ids) > USB2AX_SYNC_READ_MAX_BYTES:
        raise ProtocolError(
            f"SYNC_READ of {len(ids)} servos x {length} bytes exceeds the USB2AX limit of "
            f"{USB2AX_SYNC_READ_MAX_BYTES} bytes"
        )
    return instruction_packet(USB2AX_ID, INST_SYNC_READ, bytes([address, length]) + bytes(ids))


def words_le(values: Iterable[int]) -> list[bytes]:
    """Little-endian 2-byte words of non-negative integers < 65536."""
    out = []
    for v in values:
        v = int(v)
        if not 0 <= v <= 0xFFFF:
            raise ProtocolError(f"word out of range: {v}")
        out.append(bytes([v & 0xFF, v >> 8]))
    return out


def decode_sync_read(params: bytes, n_servos: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    """Values and validity of a USB2AX SYNC_READ reply's parameters.

    Returns (values int64 (n,), valid bool (n,)). A slot of all 0xFF bytes (a servo that did not
    answer or answered with a bad checksum) is invalid and its value 0 - never a number passed
    on as valid. ``length`` is 1, or >= 2 for a little-endian word (the first two bytes of
    each slot; a longer slot is a tagged read of the following registers).
    """
    if len(params) != n_servos * length:
        raise ProtocolError(
            f"SYNC_READ reply has {len(params)} data bytes, expected {n_servos} x {length}"
        )
    if length < 1:
        raise ProtocolError(f"SYNC_READ decode needs >= 1 byte per servo, got {length}")
    raw = np.frombuffer(params, dtype=np.uint8).reshape(n_servos, length)
    valid = ~np.all(raw == 0xFF, axis=1)
    if length >= 2:
        values = raw[:, 0].astype(np.int64) | (raw[:, 1].astype(np.int64) << 8)
    else:
        values = raw[:, 0].astype(np.int64)
    return np.where(valid, values, 0), valid


def decode_load(raw: int) -> float:
    """Present load (register 40) as a signed fraction of the maximum torque, -1..1.

    Bit 10 is the direction (1 = clockwise, reported negative here), bits 0-9 the magnitude in
    0.1 % units (ROBOTIS e-manual).
    """
    magnitude = (raw & 0x3FF) / 1023.0
    return -magnitude if raw & 0x400 else magnitude


def _check_byte(v: int, name: str) -> None:
    if not 0 <= int(v) <= 0xFF:
        raise ProtocolError(f"{name} must be a byte 0..255, got {v}")
