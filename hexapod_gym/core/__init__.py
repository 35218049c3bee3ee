"""The compiled array core: the hot path of N simulated robots as numba kernels.

Every kernel is a function of explicit (N, ...) state arrays, passed in and written out in
place: plain loops over robots and servos, no Python objects, no per-robot Python, so that the
same code could become a GPU kernel (``docs/gpu_path.md``). A single robot is N = 1. Kernels
are compiled on first use and cached on disk (``cache=True``; numba falls back to a per-user
cache directory when the package's own folder is read-only). Parameters come in as scalars or
arrays, never as the dataclasses of the layers above, so this package imports only numpy,
numba and :mod:`hexapod_gym.robot`.
"""
