"""Where the compiled kernels' floats equal numpy's bit for bit: numba calls libm for sin, cos,
atan2, hypot, acos and asin; numpy does too on the project's AVX2 machines, but dispatches SIMD
(SVML / AVX-512) versions on others, which differ in the last bits. Tests that compare a kernel
with a numpy reference use :func:`assert_same` (pytest puts ``tests/`` on sys.path)."""

from __future__ import annotations

import numpy as np


def numpy_math_is_libm() -> bool:
    """True when numpy's float64 transcendental ufuncs give the floats of the kernels' math
    (numba's libm calls), on a sample of the ranges the controller uses."""
    import math

    import numba

    @numba.njit
    def libm(x, y, u, out):
        for i in range(x.size):
            out[0, i], out[1, i] = math.sin(x[i]), math.cos(x[i])
            out[2, i], out[3, i] = math.atan2(x[i], y[i]), math.hypot(x[i], y[i])
            out[4, i], out[5, i] = math.acos(u[i]), math.asin(u[i])

    rng = np.random.default_rng(0)
    x = rng.uniform(-3.2, 3.2, 4096)
    y = rng.uniform(-3.2, 3.2, 4096)
    u = x / 3.2
    out = np.empty((6, x.size))
    libm(x, y, u, out)
    ref = (np.sin(x), np.cos(x), np.arctan2(x, y), np.hypot(x, y), np.arccos(u), np.arcsin(u))
    return all(np.array_equal(a, b) for a, b in zip(ref, out, strict=True))


EXACT = numpy_math_is_libm()


def assert_same(got, want, err_msg: str = "") -> None:
    """Bit for bit; floats within 1e-12 relative where numpy's vector math is not libm's."""
    got, want = np.asarray(got), np.asarray(want)
    if EXACT or want.dtype.kind != "f":
        np.testing.assert_array_equal(got, want, err_msg=err_msg)
    else:
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15, err_msg=err_msg)
