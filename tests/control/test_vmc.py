"""VMC (eq 6.14-6.29): PD on error, filtered derivative on the measurement, f_s feedforward."""

import numpy as np
import pytest

from hexapod_gym.control.params import Setpoints, standing_params, walking_params
from hexapod_gym.control.vmc import VirtualModelController, derivative_coefficient


@pytest.mark.parametrize("params", [standing_params(), walking_params()])
def test_static_output_and_proportional_part(params):
    v = params.vmc
    vmc = VirtualModelController(v)
    sp = Setpoints(0.13, 0.02, -0.01)
    out = vmc.update(sp, 0.12, 0.0, 0.0)  # first sample: D = 0
    assert out.force_n == pytest.approx(v.height.stiffness * 0.01 + 20.9)
    assert out.roll_moment_nm == pytest.approx(v.roll.stiffness * 0.02)
    assert out.pitch_moment_nm == pytest.approx(-v.pitch.stiffness * 0.01)
    np.testing.assert_allclose(out.derivative, 0.0)
    # at the setpoint with a still measurement, only the static force remains
    vmc.reset()
    for _ in range(5):
        out = vmc.update(sp, 0.13, 0.02, -0.01)
    np.testing.assert_allclose(out.as_array(), [20.9, 0, 0], atol=1e-12)


@pytest.mark.parametrize("params", [standing_params(), walking_params()])
def test_derivative_step_response_matches_eq_6_28(params):
    v = params.vmc
    dt = v.period_s
    vmc = VirtualModelController(v)
    sp = Setpoints(0.123)
    dy = np.array([0.002, 0.01, -0.004])  # step of the measurement at k = 1
    y0 = np.array([0.123, 0.0, 0.0])
    vmc.update(sp, *y0)
    ds = []
    for _ in range(6):
        ds.append(vmc.update(sp, *(y0 + dy)).derivative)
    ds = np.array(ds)
    for j, ax in enumerate((v.height, v.roll, v.pitch)):
        a = derivative_coefficient(ax, dt)
        assert a == pytest.approx(
            (ax.damping / ax.stiffness) / (ax.damping / ax.stiffness + ax.filter_n * dt)
        )
        d1 = -a * ax.stiffness * ax.filter_n * dy[j]
        expected = d1 * a ** np.arange(6)
        np.testing.assert_allclose(ds[:, j], expected, rtol=1e-12)
        # the continuous-time meaning: D_1 = -C dy / (dt + T_d/N_f)
        assert d1 == pytest.approx(-ax.damping * dy[j] / (dt + ax.derivative_time_s / ax.filter_n))


def test_no_derivative_kick_on_setpoint_step():
    vmc = VirtualModelController(standing_params().vmc)
    vmc.update(Setpoints(0.123), 0.123, 0, 0)
    out = vmc.update(Setpoints(0.133, 0.05, 0.05), 0.123, 0, 0)
    np.testing.assert_allclose(out.derivative, 0.0)  # setpoint step: no D contribution
    assert out.force_n == pytest.approx(1500 * 0.01 + 20.9)


def test_damping_opposes_motion():
    vmc = VirtualModelController(walking_params().vmc)
    vmc.update(Setpoints(0.153), 0.153, 0, 0)
    out = vmc.update(Setpoints(0.153), 0.156, 0.01, 0.01)  # moving up, rolling, pitching
    assert np.all(out.derivative < 0)


def test_nan_posture_raises():
    vmc = VirtualModelController(walking_params().vmc)
    with pytest.raises(ValueError, match="NaN"):
        vmc.update(Setpoints(0.153), float("nan"), 0, 0)
