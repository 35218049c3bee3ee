"""The foot force sensing chain of N simulated robots in one compiled kernel.

:func:`daq_sample` is one 1 kHz-class sample (one physics step) of the six OptoForce sensors of
every robot in ``rows``: the contact force on each foot, rotated from the world into the foot's
sensor frame (``R^T f`` with R the sensor site's world-from-sensor rotation), plus the DAQ's
white noise drawn beforehand, through the DAQ's first-order low-pass ``filtered += alpha (x -
filtered)`` (:class:`hexapod_gym.backends.sensors.FootForceDAQ`, §4.3.2.3: the 15 Hz filter).
The operations are those of ``FootForceDAQ.sample`` and ``MujocoBackend``'s sensor-frame
rotation, element by element in the same order (numpy's ``einsum("kji,kj->ki")`` sums the
three products in index order), so the same floats (``tests/core``).
"""

from __future__ import annotations

from numba import njit


@njit(cache=True)
def daq_sample(rows, sims, substep, site_xmat, foot_sites, sensordata, sensor_start, noise, noise_on,
               alpha, raw_out, filtered):
    """Feed one sample of the robots ``rows`` (int64 (R,), into the state arrays), whose engine
    rows are ``sims`` (into site_xmat and sensordata); ``substep``: this sample's index into
    the pre-drawn noise.

    site_xmat: (N, nsite, 9) world-from-site rotations (row-major); foot_sites: (6,) int64
    site ids. sensordata: (N, nsensordata); sensor_start: index of the six consecutive foot
    contact sensors (3 values each: the net force the foot exerts, world frame), so the force
    on the foot is minus it. noise: (N, S, 6, 3) [N] the noise of the period's S samples, added where noise_on[r].
    alpha: (N,) filter gain ``1 - exp(-2 pi f_c dt)``. raw_out (N, 6, 3): the rotated force
    with the noise; filtered (N, 6, 3): the DAQ state, updated in place.
    """
    for k in range(rows.shape[0]):
        r = rows[k]
        m = sims[k]
        for leg in range(6):
            site = foot_sites[leg]
            base = sensor_start + 3 * leg
            s0 = sensordata[m, base]
            s1 = sensordata[m, base + 1]
            s2 = sensordata[m, base + 2]
            for i in range(3):
                acc = 0.0  # einsum's output starts at +0.0 (the sign of a zero force)
                acc += site_xmat[m, site, i] * s0
                acc += site_xmat[m, site, 3 + i] * s1
                acc += site_xmat[m, site, 6 + i] * s2
                x = -acc
                if noise_on[r]:
                    x = x + noise[r, substep, leg, i]
                raw_out[r, leg, i] = x
                tmp = x - filtered[r, leg, i]
                tmp *= alpha[r]
                filtered[r, leg, i] += tmp
