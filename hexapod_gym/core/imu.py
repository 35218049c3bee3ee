"""The IMU and the sensor noise of N simulated robots in compiled kernels (issue 28's array core).

:func:`imu_sample` is one 100 Hz sample of the MicroStrain 3DM-GX3-25 model of every robot in
``rows`` whose physics step count is a multiple of its ``imu_every``: the free joint's
orientation quaternion turned by the orientation error ``bias + noise`` (a rotation vector,
:class:`hexapod_gym.backends.sensors.ImuModel`: 0.05 deg white noise by default,
:class:`~hexapod_gym.backends.sensors.ImuParams`) and renormalised, and the body-frame angular
rate plus its bias and noise. The operations are those of ``ImuModel.measure``, element by
element in the same order (numpy's 3- and 4-element ``dot`` sums the products in index order
from +0.0, OpenBLAS' ``ddot`` tail loop; ``sin`` / ``cos`` are libm's in both), so the same
floats (``tests/core/test_imu_kernels.py``).

:func:`noise_counts` and :func:`scatter_noise` turn one standard-normal draw per robot and
control period into the noise of the DAQ and the IMU. A robot's generator is drawn, per
physics step, the DAQ's (6, 3) values (``normal(0, noise_std, (6, 3))``) and, at an IMU step,
then the orientation's 3 and the rate's 3 (``ImuModel.measure``); ``Generator.normal(0, s, k)``
is ``0.0 + s * z`` element by element on the generator's standard-normal stream ``z`` (numpy's
``random_normal``: ``loc + scale * random_standard_normal``), so one ``standard_normal`` of the
period's total count, scaled slot by slot, is the same numbers in the same order whatever the
slots' deviations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def noise_counts(rows, step_count, substeps, imu_every, daq_std, orient_std, rate_std, counts):
    """Standard-normal values each robot of ``rows`` draws in the next control period of
    ``substeps`` physics steps (from step ``step_count[r] + 1`` on), into ``counts`` (N,):
    18 per step with DAQ noise (``daq_std[r] != 0``), 3 + 3 per IMU step with orientation and
    rate noise. Returns the largest count."""
    most = 0
    for k in range(rows.shape[0]):
        r = rows[k]
        c = 0
        for i in range(substeps):
            if daq_std[r] != 0.0:
                c += 18
            if (step_count[r] + i + 1) % imu_every[r] == 0:
                if orient_std[r] != 0.0:
                    c += 3
                if rate_std[r] != 0.0:
                    c += 3
        counts[r] = c
        most = max(most, c)
    return most


@njit(cache=True)
def scatter_noise(rows, step_count, substeps, imu_every, daq_std, orient_std, rate_std, z,
                  daq_noise, orient_noise, rate_noise):
    """Scale robot r's standard-normal draw ``z[r]`` (in the generator's order, see
    :func:`noise_counts`) into the period's noise: ``daq_noise`` (N, S, 6, 3) [N],
    ``orient_noise`` (N, S, 3) [rad], ``rate_noise`` (N, S, 3) [rad/s], by physics step."""
    for k in range(rows.shape[0]):
        r = rows[k]
        p = 0
        for i in range(substeps):
            if daq_std[r] != 0.0:
                s = daq_std[r]
                for leg in range(6):
                    for a in range(3):
                        daq_noise[r, i, leg, a] = 0.0 + s * z[r, p]
                        p += 1
            if (step_count[r] + i + 1) % imu_every[r] == 0:
                if orient_std[r] != 0.0:
                    s = orient_std[r]
                    for a in range(3):
                        orient_noise[r, i, a] = 0.0 + s * z[r, p]
                        p += 1
                if rate_std[r] != 0.0:
                    s = rate_std[r]
                    for a in range(3):
                        rate_noise[r, i, a] = 0.0 + s * z[r, p]
                        p += 1


@njit(cache=True)
def imu_sample(rows, sims, substep, qpos, qvel, free_q, free_v, step_count, imu_every, dt,
               orient_std, rate_std, orient_bias, rate_bias, orient_noise, rate_noise,
               quat_out, rate_out, stamp_out, count):
    """The IMU samples of the robots ``rows`` (int64 (R,)) due at this physics step
    (``step_count[r] % imu_every[r] == 0``, counted after the step), from their engine rows
    ``sims`` of ``qpos`` / ``qvel`` (the free joint's quaternion at ``free_q + 3``, its
    body-frame angular velocity at ``free_v + 3``).

    orient_std, rate_std: (N,) white noise deviations [rad], [rad/s] (0: not drawn);
    orient_bias, rate_bias: (N, 3) per-reset biases; orient_noise, rate_noise: (N, S, 3) the
    period's pre-drawn noise, this step's at ``substep``. Outputs: quat_out (N, 4) wxyz,
    rate_out (N, 3) [rad/s], stamp_out (N,) [s] (``step_count * dt``), count (N,) += 1.
    """
    for k in range(rows.shape[0]):
        r = rows[k]
        if step_count[r] % imu_every[r] != 0:
            continue
        m = sims[k]
        aw = qpos[m, free_q + 3]
        ax = qpos[m, free_q + 4]
        ay = qpos[m, free_q + 5]
        az = qpos[m, free_q + 6]
        ex = orient_bias[r, 0]
        ey = orient_bias[r, 1]
        ez = orient_bias[r, 2]
        if orient_std[r] != 0.0:
            ex = ex + orient_noise[r, substep, 0]
            ey = ey + orient_noise[r, substep, 1]
            ez = ez + orient_noise[r, substep, 2]
        if ex != 0.0 or ey != 0.0 or ez != 0.0:
            dot = 0.0
            dot += ex * ex
            dot += ey * ey
            dot += ez * ez
            dot = 0.0 + dot
            angle = math.sqrt(dot)
            if angle < 1e-12:
                # small_rotation_wxyz: (1, err / 2) / sqrt(1 + err . err / 4)
                den = np.sqrt(1.0 + 0.25 * dot)
                bw = 1.0 / den
                bx = (0.5 * ex) / den
                by = (0.5 * ey) / den
                bz = (0.5 * ez) / den
            else:
                s = np.sin(angle / 2)
                bw = np.cos(angle / 2)
                bx = s * (ex / angle)
                by = s * (ey / angle)
                bz = s * (ez / angle)
            qw = aw * bw - ax * bx - ay * by - az * bz
            qx = aw * bx + ax * bw + ay * bz - az * by
            qy = aw * by - ax * bz + ay * bw + az * bx
            qz = aw * bz + ax * by - ay * bx + az * bw
            n2 = 0.0
            n2 += qw * qw
            n2 += qx * qx
            n2 += qy * qy
            n2 += qz * qz
            norm = math.sqrt(0.0 + n2)
            quat_out[r, 0] = qw / norm
            quat_out[r, 1] = qx / norm
            quat_out[r, 2] = qy / norm
            quat_out[r, 3] = qz / norm
        else:
            quat_out[r, 0] = aw
            quat_out[r, 1] = ax
            quat_out[r, 2] = ay
            quat_out[r, 3] = az
        for a in range(3):
            w = qvel[m, free_v + 3 + a] + rate_bias[r, a]
            if rate_std[r] != 0.0:
                w = w + rate_noise[r, substep, a]
            rate_out[r, a] = w
        stamp_out[r] = step_count[r] * dt[r]
        count[r] += 1
