"""The hexapod_ros main loop with blocking interpolation (§6.1.4.2), on a kinematic fake."""

from __future__ import annotations

import numpy as np
import pytest
from test_posture_controller import KinematicBackend

from hexapod_gym.control import GaitCommand, PostureController, replace_nested
from hexapod_gym.control.hexapod_ros_loop import MASTER_LOOP_RATE_HZ, run_hexapod_ros_loop
from hexapod_gym.control.params import params_for
from hexapod_gym.episode.core import run_controller

WRITE_S = 0.002  # one goal write per backend step (500 writes/s)


def _params(mode: str = "walking"):
    return replace_nested(params_for(mode), servo__interpolation_ticks_per_s=None)


def _controller(mode: str = "walking", control: str = "uncompensated") -> PostureController:
    return PostureController(_params(mode), control, WRITE_S)


def test_standing_still_runs_at_the_master_loop_rate():
    ctrl = _controller("standing")
    backend = KinematicBackend(ctrl.standing_goal_ticks(), dt=WRITE_S)
    periods = run_hexapod_ros_loop(ctrl, backend, 0.2)
    assert len(periods) == 100
    np.testing.assert_allclose(periods, 1.0 / MASTER_LOOP_RATE_HZ)
    assert ctrl.time_s == pytest.approx(0.2)


def test_walking_blocks_the_loop_one_tick_per_write():
    ctrl = _controller("walking")
    start = ctrl.standing_goal_ticks()
    backend = KinematicBackend(start, dt=WRITE_S)
    seen_dt: list[float] = []
    periods = run_hexapod_ros_loop(
        ctrl, backend, 3.0, command=lambda t: GaitCommand(0.082, 0.0, 0.0),
        on_iteration=lambda c, d: seen_dt.append(d.time_s))
    writes = np.array(backend.written)
    steps = np.abs(np.diff(np.vstack([start, writes]), axis=0))
    assert steps.max() == 1  # transmitServoPositions: one tick per write
    p = np.array(periods)
    # the loop slows down while the legs move (§6.1.4.2: 15-20 ms, sometimes more, walking)
    assert np.median(p[len(p) // 3:]) > 0.004 and p.max() > 0.015
    assert np.all(p >= 1.0 / MASTER_LOOP_RATE_HZ - 1e-9)
    # the controller's clock follows the loop's real time, Δt_k by Δt_k
    np.testing.assert_allclose(np.diff(seen_dt), p[:-1], atol=1e-9)
    assert ctrl.time_s == pytest.approx(sum(p[:-1]) + WRITE_S)


def test_gait_advances_one_iteration_per_pass():
    """gait.cpp advances once per main-loop pass: after n passes the gait has gone n
    iterations, whatever the passes took."""
    ctrl = _controller("walking")
    backend = KinematicBackend(ctrl.standing_goal_ticks(), dt=WRITE_S)
    phases: list[float] = []
    run_hexapod_ros_loop(ctrl, backend, 2.0, command=GaitCommand(0.082, 0.0, 0.0),
                         on_iteration=lambda c, d: phases.append(d.gait_phase))
    ref = PostureController(_params("walking"), "uncompensated",
                            _params("walking").gait.iteration_period_s)
    ref_backend = KinematicBackend(ref.standing_goal_ticks(), dt=ref.control_period_s)
    ref_phases = [d.gait_phase for d in run_controller(ref, ref_backend, len(phases) * ref.control_period_s,
                                                command=GaitCommand(0.082, 0.0, 0.0))]
    np.testing.assert_allclose(phases, ref_phases[: len(phases)], atol=1e-9)


def test_loop_refuses_a_controller_that_interpolates_itself():
    ctrl = PostureController(params_for("standing"), "compensated", WRITE_S)
    assert ctrl.params.servo.interpolation_ticks_per_s is not None
    backend = KinematicBackend(ctrl.standing_goal_ticks(), dt=WRITE_S)
    with pytest.raises(ValueError, match="interpolation"):
        run_hexapod_ros_loop(ctrl, backend, 0.1)


def test_loop_refuses_a_backend_period_that_is_no_write_period():
    ctrl = _controller("standing")
    backend = KinematicBackend(ctrl.standing_goal_ticks(), dt=0.01)
    with pytest.raises(ValueError, match="write period"):
        run_hexapod_ros_loop(ctrl, backend, 0.1)
    with pytest.raises(ValueError, match="initial_written_ticks"):
        run_hexapod_ros_loop(ctrl, KinematicBackend(ctrl.standing_goal_ticks(), dt=WRITE_S),
                             0.1, initial_written_ticks=np.zeros(17))


def test_controller_dt_validation_and_fixed_period_clock():
    ctrl = _controller("standing", "compensated")
    backend = KinematicBackend(ctrl.standing_goal_ticks(), dt=WRITE_S)
    args = (backend.read_present_ticks(), backend.read_imu(), backend.read_foot_forces_n())
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt_s"):
            ctrl.step(*args, dt_s=bad)
        with pytest.raises(ValueError, match="gait_dt_s"):
            ctrl.step(*args, gait_dt_s=bad)
    ctrl.reset()
    ctrl.step(*args)
    ctrl.step(*args, dt_s=0.03)
    ctrl.step(*args)
    assert ctrl.time_s == pytest.approx(2 * WRITE_S + 0.03)
    ctrl.reset()
    assert ctrl.time_s == 0.0


def test_posture_layer_keeps_20_hz_through_blocked_iterations():
    """posture_control is its own 20 Hz node: while a long interpolation blocks the main loop,
    the VMC still updates every 0.05 s (PostureController.update_posture_layer)."""
    ctrl = PostureController(_params("standing"), "compensated", WRITE_S)
    start = ctrl.standing_goal_ticks()
    backend = KinematicBackend(start, dt=WRITE_S)
    ran_at: list[float] = []
    layer = ctrl.update_posture_layer

    def spy(*args):
        ran = layer(*args)
        if ran:
            ran_at.append(args[-1])
        return ran

    ctrl.update_posture_layer = spy  # type: ignore[method-assign]
    # the servos start 100 ticks off their goals: the first iteration blocks for 0.2 s
    periods = run_hexapod_ros_loop(ctrl, backend, 0.5, initial_written_ticks=start - 100)
    assert periods[0] == pytest.approx(0.2)
    assert ran_at[:4] == pytest.approx([0.05, 0.10, 0.15, 0.20])
    # and it does nothing in uncompensated mode or before it is due
    unc = _controller("walking", "uncompensated")
    b = KinematicBackend(unc.standing_goal_ticks(), dt=WRITE_S)
    assert not unc.update_posture_layer(b.read_present_ticks(), b.read_imu(),
                                        b.read_foot_forces_n(), 1.0)
    fresh = _controller("standing", "compensated")
    assert fresh.vmc_due(0.0) and not fresh.update_posture_layer(
        b.read_present_ticks(), b.read_imu(), b.read_foot_forces_n(), -0.01)
