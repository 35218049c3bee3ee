"""The IMU kernel and the period's noise draws (hexapod_gym.core.imu) give the floats of
ImuModel.measure and of the generator's per-step normal draws, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.backends.sensors import ImuModel, ImuParams
from hexapod_gym.core.imu import imu_sample, noise_counts, scatter_noise


def _kernel_measure(quat, rate, orient_std, rate_std, orient_bias, rate_bias, o_noise, r_noise):
    """One imu_sample of one robot (free joint at 0 of a 7 + 6 state)."""
    qpos = np.zeros((1, 7))
    qpos[0, 3:7] = quat
    qvel = np.zeros((1, 6))
    qvel[0, 3:6] = rate
    out_q, out_w, stamp, count = np.zeros((1, 4)), np.zeros((1, 3)), np.zeros(1), np.zeros(
        1, dtype=np.int64)
    one = np.zeros(1, dtype=np.int64)
    imu_sample(one, one, 0, qpos, qvel, 0, 0, np.array([10]), np.array([5]), np.array([0.002]),
               np.array([orient_std]), np.array([rate_std]), orient_bias[None],
               rate_bias[None], o_noise.reshape(1, 1, 3), r_noise.reshape(1, 1, 3), out_q,
               out_w, stamp, count)
    assert count[0] == 1
    assert stamp[0] == 10 * 0.002
    return out_q[0], out_w[0]


@pytest.mark.parametrize("params", [
    ImuParams(),
    ImuParams(orientation_noise_std_rad=0.002, rate_noise_std_rad_s=0.01),
    ImuParams(orientation_bias_std_rad=0.01, rate_bias_std_rad_s=0.02),
    ImuParams(orientation_noise_std_rad=0.0, rate_noise_std_rad_s=0.0),
    ImuParams(orientation_noise_std_rad=1e-14, rate_noise_std_rad_s=0.0),  # the tiny branch
])
def test_imu_kernel_equals_imu_model(params):
    rng = np.random.default_rng(2)
    for trial in range(300):
        seed = int(rng.integers(1 << 31))
        model = ImuModel(params)
        model.reset(np.random.default_rng(seed))
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        rate = rng.normal(0, 2.0, 3)
        # the model's draws, taken again from the same stream for the kernel
        probe = np.random.default_rng(seed)
        ImuModel(params).reset(probe)
        o_noise = (probe.normal(0.0, params.orientation_noise_std_rad, 3)
                   if params.orientation_noise_std_rad else np.zeros(3))
        r_noise = (probe.normal(0.0, params.rate_noise_std_rad_s, 3)
                   if params.rate_noise_std_rad_s else np.zeros(3))
        want_q, want_w = model.measure(quat.copy(), rate.copy())
        got_q, got_w = _kernel_measure(quat, rate, params.orientation_noise_std_rad,
                                       params.rate_noise_std_rad_s, model._orientation_bias,
                                       model._rate_bias, o_noise, r_noise)
        np.testing.assert_array_equal(got_q, want_q)
        np.testing.assert_array_equal(got_w, want_w)


@pytest.mark.parametrize(("substeps", "imu_every", "start"), [(5, 5, 0), (5, 5, 2), (5, 2, 1),
                                                             (3, 7, 4), (1, 1, 0)])
@pytest.mark.parametrize("stds", [(0.05, 0.002, 0.01), (0.0, 0.002, 0.01), (0.05, 0.0, 0.01),
                                  (0.05, 0.002, 0.0), (0.0, 0.0, 0.0)])
def test_one_draw_per_period_is_the_per_step_stream(substeps, imu_every, start, stds):
    """The DAQ's (6, 3) per step, then at an IMU step the orientation's 3 and the rate's 3, as
    the backend draws them one by one, from one standard_normal draw scaled slot by slot."""
    daq_std, o_std, r_std = stds
    rows = np.array([1], dtype=np.int64)
    n = 2
    step_count = np.array([0, start], dtype=np.int64)
    every = np.array([1, imu_every], dtype=np.int64)
    daq = np.array([0.0, daq_std])
    o = np.array([0.0, o_std])
    w = np.array([0.0, r_std])
    counts = np.zeros(n, dtype=np.int64)
    noise_counts(rows, step_count, substeps, every, daq, o, w, counts)
    z = np.zeros((n, 24 * substeps))
    np.random.default_rng(7).standard_normal(out=z[1, :counts[1]])
    got_daq, got_o, got_w = (np.zeros((n, substeps, 6, 3)), np.zeros((n, substeps, 3)),
                             np.zeros((n, substeps, 3)))
    scatter_noise(rows, step_count, substeps, every, daq, o, w, z, got_daq, got_o, got_w)
    ref = np.random.default_rng(7)
    want_daq, want_o, want_w = np.zeros_like(got_daq), np.zeros_like(got_o), np.zeros_like(got_w)
    used = 0
    for i in range(substeps):
        if daq_std:
            want_daq[1, i] = ref.normal(0.0, daq_std, (6, 3))
            used += 18
        if (start + i + 1) % imu_every == 0:
            if o_std:
                want_o[1, i] = ref.normal(0.0, o_std, 3)
                used += 3
            if r_std:
                want_w[1, i] = ref.normal(0.0, r_std, 3)
                used += 3
    assert counts[1] == used
    for got, want in ((got_daq, want_daq), (got_o, want_o), (got_w, want_w)):
        np.testing.assert_array_equal(got, want)
    # the stream continues where the per-step draws left it
    after = np.random.default_rng(7)
    after.standard_normal(used)
    assert after.standard_normal() == ref.standard_normal()
