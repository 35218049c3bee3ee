"""The real PhantomX MK-II: drivers, backend, emulators, hardware-in-the-loop, safety limits.

Modules (one job each):

* :mod:`~hexapod_gym.real.dynamixel_protocol` - protocol 1.0 / USB2AX SYNC_READ bytes;
* :mod:`~hexapod_gym.real.bus` - the AX-12A bus over dynamixel-sdk;
* :mod:`~hexapod_gym.real.imu` - MicroStrain 3DM-GX3-25 and the §5.2.3 / Appendix D frames;
* :mod:`~hexapod_gym.real.optoforce` - OptoForce 4-channel DAQs;
* :mod:`~hexapod_gym.real.config` - the YAML robot configuration (``configs/``);
* :mod:`~hexapod_gym.real.backend` - :class:`RealBackend` and :func:`make_real_backend`;
* :mod:`~hexapod_gym.real.emulators` - the three devices behind pseudo-terminals;
* :mod:`~hexapod_gym.real.hil` - the emulators driven by the PyBullet simulator;
* :mod:`~hexapod_gym.real.safety` - goal clamping, slew limit, tilt cut-off, stand-up and
  sit-down sequences (the emulated-bus loop rate is measured by
  :mod:`hexapod_gym.perf.bus_speed`).

The rollout that runs a policy on this stack safely is an application on top of it
(:mod:`hexapod_gym.rollout`).

Importing this package imports neither pyserial nor dynamixel-sdk (the ``real`` extra); the
drivers import them when a port is opened.
"""

from __future__ import annotations

__all__ = ["RealBackend", "make_real_backend"]


def __getattr__(name: str):
    if name in __all__:
        from hexapod_gym.real import backend

        return getattr(backend, name)
    raise AttributeError(f"module 'hexapod_gym.real' has no attribute {name!r}")
