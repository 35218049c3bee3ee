"""The hexapod_ros main loop with its blocking goal interpolation (§6.1.4.2), on any backend.

On the real robot the force controllers run inside hexapod_ros' ``hexapod_controller`` main
loop (at most 500 Hz, a ROS Rate). After the IK, ``ServoDriver::transmitServoPositions`` moves
every servo command one tick per write, at 550 writes/s at most, until all reach the IK goals,
*blocking* the main loop meanwhile. So the main-loop period is set by the largest goal change:
about 2 ms when the legs barely move, 15-20 ms and more while walking (§6.1.4.2), and the
controller integrates over the variable Δt_k of eq 6.48 / 7.21 (§7.2.4.3 describes what a long
Δt_k does to the walking controller). Present positions keep arriving at 100 Hz from the
asynchronous SYNC_READ callback and foot forces at 1 kHz, independent of the main loop, and the
VMC and force distribution run in their own 20 Hz node (``posture_control``), so they keep
their rate during a blocked iteration (:meth:`PostureController.update_posture_layer`).

:func:`run_hexapod_ros_loop` reproduces that timing on a backend whose control period is the
write period (one goal write per backend step: ``SimConfig(control_period_s=0.002)`` at 500 Hz
physics gives 500 writes/s, against hexapod_ros' 550). The controller's own slew-limit stand-in
for the interpolation (``ServoDriverParams.interpolation_ticks_per_s``) must be off: this loop
interpolates. No PyBullet here: the loop uses only the servo interface.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from hexapod_gym.backends.base import ServoBackend
from hexapod_gym.control.gait import GaitCommand
from hexapod_gym.control.posture_controller import ControllerDiagnostics, PostureController
from hexapod_gym.robot import geometry

#: hexapod_ros MASTER_LOOP_RATE for the PhantomX (§6.1.4.2: "limit the maximum loop execution
#: rate to 500 Hz"): the main loop's upper bound [Hz].
MASTER_LOOP_RATE_HZ = 500.0
#: hexapod_ros INTERPOLATION_LOOP_RATE (§6.1.4.2: "at a maximum rate of 550 Hz") [writes/s].
INTERPOLATION_LOOP_RATE_HZ = 550.0
#: Longest goal-write period accepted [s]: longer writes would no longer resemble hexapod_ros'
#: one-tick-per-1.8-ms interpolation.
MAX_WRITE_PERIOD_S = 0.005

CommandSource = GaitCommand | Callable[[float], GaitCommand | None] | None


def run_hexapod_ros_loop(
    controller: PostureController,
    backend: ServoBackend,
    seconds: float,
    command: CommandSource = None,
    on_iteration: Callable[[PostureController, ControllerDiagnostics], None] | None = None,
    before_iteration: Callable[[PostureController], None] | None = None,
    after_write: Callable[[PostureController], None] | None = None,
    stop: Callable[[], bool] | None = None,
    initial_written_ticks: np.ndarray | None = None,
    max_iteration_s: float = 2.5,
) -> list[float]:
    """Run ``controller`` on ``backend`` for ``seconds`` [s] with the blocking interpolation.

    command: a fixed gait command, or a function of loop time [s] returning one (None = stand).
    before_iteration(controller): called before each controller step (e.g. step-test setpoints).
    on_iteration(controller, diagnostics): called after each controller step.
    after_write(controller): called after every goal write and backend step, i.e. at the
        backend's fixed rate (for recording uniform traces); the controller's diagnostics are
        those of the step whose goals are being written.
    stop(): checked before each controller step; True ends the run early.
    initial_written_ticks: (18,) the commands the servos hold at the start; default the
        backend's ``initial_goal_ticks`` when it has them (the sim's settled pose), else the
        present positions.
    max_iteration_s: bound of one blocked iteration [s]; a goal that takes longer raises
        RuntimeError (a jammed servo, not a slow move: 1023 ticks take 2.05 s at 500 writes/s).
    Returns the main-loop periods Δt_k [s], one per controller step.
    """
    if controller.params.servo.interpolation_ticks_per_s is not None:
        raise ValueError("turn the controller's slew-limit interpolation off "
                         "(params.servo.interpolation_ticks_per_s=None): this loop interpolates")
    if not (math.isfinite(seconds) and seconds >= 0):
        raise ValueError(f"seconds must be finite and >= 0, got {seconds}")
    write_period = float(backend.control_period_s)
    if (write_period < 1.0 / INTERPOLATION_LOOP_RATE_HZ - 1e-9
            or write_period > MAX_WRITE_PERIOD_S + 1e-12):
        raise ValueError(
            f"backend control_period_s {write_period} is not a goal-write period: use one in "
            f"[{1 / INTERPOLATION_LOOP_RATE_HZ:.4f}, {MAX_WRITE_PERIOD_S}] s (e.g. 0.002 at 500 Hz "
            "physics)")
    if initial_written_ticks is None:
        initial_written_ticks = getattr(backend, "initial_goal_ticks", None)
    if initial_written_ticks is None:
        initial_written_ticks = backend.read_present_ticks()
    written = np.asarray(initial_written_ticks, dtype=np.int64).copy()
    if written.shape != (geometry.N_SERVOS,):
        raise ValueError(f"initial_written_ticks must have shape (18,), got {written.shape}")
    min_period = 1.0 / MASTER_LOOP_RATE_HZ
    # gait.cpp advances one iteration per main-loop pass, however long the pass took.
    gait_step = controller.params.gait.iteration_period_s
    t_start = backend.time_s
    t_last = t_start - min_period
    periods: list[float] = []
    while backend.time_s - t_start < seconds - 1e-9:
        if stop is not None and stop():
            break
        now = backend.time_s
        if before_iteration is not None:
            before_iteration(controller)
        cmd = command(now - t_start) if callable(command) else command
        goal = controller.step(backend.read_present_ticks(), backend.read_imu(),
                               backend.read_foot_forces_n(), cmd, dt_s=now - t_last,
                               gait_dt_s=gait_step)
        if on_iteration is not None:
            diag = controller.diagnostics
            assert diag is not None
            on_iteration(controller, diag)
        t_last = now
        # transmitServoPositions: one tick per write towards every goal, at least one write;
        # the Rate of the main loop then tops the iteration up to its 2 ms minimum.
        blocked = 0.0
        while True:
            written = written + np.clip(goal - written, -1, 1)
            backend.write_goal_ticks(written)
            backend.step()
            # The posture layer is its own 20 Hz node (posture_control): it keeps its rate
            # while the main loop is blocked here (sensors read only when it is due).
            t_now = backend.time_s - t_start
            if controller.vmc_due(t_now):
                controller.update_posture_layer(backend.read_present_ticks(), backend.read_imu(),
                                                backend.read_foot_forces_n(), t_now)
            if after_write is not None:
                after_write(controller)
            blocked += write_period
            if np.array_equal(written, goal) and blocked >= min_period - 1e-9:
                break
            if blocked > max_iteration_s:
                raise RuntimeError(
                    f"goal not reached after {blocked:.3f} s of interpolation (max "
                    f"{max_iteration_s} s): |goal - written| up to "
                    f"{int(np.abs(goal - written).max())} ticks")
        periods.append(backend.time_s - now)
    return periods
