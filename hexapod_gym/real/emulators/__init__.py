"""Emulated devices behind pseudo-terminals, speaking the real byte protocols (for tests and
hardware-in-the-loop runs): :class:`ServoBusEmulator` (AX-12A servos behind a USB2AX),
:class:`Gx3Emulator` (MicroStrain 3DM-GX3-25), :class:`OptoForceDaqEmulator` (4-channel DAQ)."""

from hexapod_gym.real.emulators.dynamixel import ServoBusEmulator, TorqueWrite
from hexapod_gym.real.emulators.imu import Gx3Emulator
from hexapod_gym.real.emulators.optoforce import OptoForceDaqEmulator
from hexapod_gym.real.emulators.pty_device import Faults, PtyDevice

__all__ = [
    "Faults",
    "Gx3Emulator",
    "OptoForceDaqEmulator",
    "PtyDevice",
    "ServoBusEmulator",
    "TorqueWrite",
]
