"""BatchPostureController: each row is the single PostureController, bit for bit."""

import dataclasses

import numpy as np
import pytest

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control import PostureController
from hexapod_gym.control.posture_controller import BatchPostureController
from hexapod_gym.robot import geometry


def _readings(rng, n, stand_ticks, t):
    """Plausible sensor readings of n robots: ticks near standing, tilted IMUs, foot forces
    with some feet unloaded (contacts come and go, the height falls back)."""
    ticks = np.clip(stand_ticks + rng.integers(-25, 26, (n, 18)), 0, 1023)
    imus = []
    for _ in range(n):
        r, p = rng.normal(0, 0.05, 2)
        q = np.array([np.cos(r / 2) * np.cos(p / 2), np.sin(r / 2) * np.cos(p / 2),
                      np.cos(r / 2) * np.sin(p / 2), -np.sin(r / 2) * np.sin(p / 2)])
        imus.append(ImuReading(q, rng.normal(0, 0.1, 3), t))
    forces = rng.normal(0, 1.0, (n, 6, 3))
    forces[:, :, 2] = rng.uniform(-1.0, 9.0, (n, 6))
    forces[rng.uniform(size=(n, 6)) < 0.3, 2] = 0.0
    if n > 1:
        forces[1, :, 2] = 0.0  # robot 1: no foot in contact
    return ticks, imus, forces


def _diag_equal(a, b):
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(x):
            _diag_equal(x, y)
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert x == y, (f.name, x, y)


@pytest.mark.parametrize("params", ["standing", "walking"])
@pytest.mark.parametrize("mode", ["compensated", "uncompensated"])
def test_rows_equal_scalar_controllers(params, mode):
    n, steps = 4, 40
    rng = np.random.default_rng(0)
    batch = BatchPostureController(params, mode, 0.01, n)
    scalars = [PostureController(params, mode, 0.01) for _ in range(n)]
    stand = scalars[0].standing_goal_ticks()
    commands = [None, (0.05, 0.0, 0.0), (0.082, 0.0, 0.1), (0.0, 0.03, 0.0)]
    for t in range(steps):
        ticks, imus, forces = _readings(rng, n, stand, t * 0.01)
        res = [None if (k + t) % 3 == 0 else rng.uniform(-0.01, 0.01, 6) for k in range(n)]
        # robot 3 sits out every fourth period: the other rows go on without it
        rows = [0, 1, 2] if t % 4 == 3 else [0, 1, 2, 3]
        if t == 20:
            batch.robot(2).set_setpoints(height_m=0.09, roll_rad=0.05)
            scalars[2].set_setpoints(height_m=0.09, roll_rad=0.05)
        if t == 30:  # reset robot 0 alone
            batch.robot(0).reset()
            scalars[0].reset()
        goals = batch.step(ticks[rows], [imus[k] for k in rows], forces[rows],
                           [commands[k] for k in rows],
                           delta_z_residual_m=[res[k] for k in rows], rows=rows)
        for j, k in enumerate(rows):
            goal = scalars[k].step(ticks[k], imus[k], forces[k], commands[k],
                                   delta_z_residual_m=res[k])
            np.testing.assert_array_equal(goals[j], goal)
            _diag_equal(batch.robot(k).diagnostics, scalars[k].diagnostics)
            assert batch.robot(k).time_s == scalars[k].time_s
            assert batch.robot(k).setpoints == scalars[k].setpoints
    assert batch.robot(3).diagnostics.tick == scalars[3].diagnostics.tick < steps - 1


def test_one_robot_view_steps_alone_like_posture_controller():
    rng = np.random.default_rng(1)
    batch = BatchPostureController("walking", "compensated", 0.01, 2)
    ref = PostureController("walking", "compensated", 0.01)
    view = batch.robot(1)
    assert view.control_period_s == 0.01 and view.mode == "compensated"
    np.testing.assert_array_equal(view.nominal_foot_positions_m, ref.nominal_foot_positions_m)
    stand = ref.standing_goal_ticks()
    for t in range(15):
        ticks, imus, forces = _readings(rng, 1, stand, t * 0.01)
        dz = rng.uniform(-0.01, 0.01, 6)
        np.testing.assert_array_equal(
            view.step(ticks[0], imus[0], forces[0], (0.08, 0, 0), delta_z_residual_m=dz),
            ref.step(ticks[0], imus[0], forces[0], (0.08, 0, 0), delta_z_residual_m=dz))
    _diag_equal(view.diagnostics, ref.diagnostics)
    assert batch.robot(0).diagnostics is None  # robot 0 never stepped
    # a variable-period tick with a force setpoint residual, as the single controller's
    f_res = rng.normal(0.0, 1.0, 6)
    for dt in (0.02, 0.004):
        np.testing.assert_array_equal(
            view.step(ticks[0], imus[0], forces[0], dt_s=dt, gait_dt_s=0.016,
                      force_setpoint_residual_n=f_res),
            ref.step(ticks[0], imus[0], forces[0], dt_s=dt, gait_dt_s=0.016,
                     force_setpoint_residual_n=f_res))
        _diag_equal(view.diagnostics, ref.diagnostics)
    assert view.time_s == ref.time_s != 17 * 0.01
    with pytest.raises(ValueError, match="dt_s"):
        view.step(ticks[0], imus[0], forces[0], dt_s=0.0)
    assert batch.robot(0).diagnostics is None  # still: robot 0 never stepped


def test_bad_inputs_name_the_robot():
    batch = BatchPostureController("standing", "compensated", 0.01, 3)
    stand = PostureController("standing").standing_goal_ticks()
    ticks = np.tile(stand, (3, 1)).astype(float)
    imus = [ImuReading(np.array([1.0, 0, 0, 0]), np.zeros(3), 0.0)] * 3
    forces = np.full((3, 6, 3), 3.0)
    forces[2, 4, 1] = np.nan
    with pytest.raises(ValueError, match="robot 2: foot_forces_n contains NaN"):
        batch.step(ticks, imus, forces)
    forces[2, 4, 1] = 0.0
    ticks[1, 0] = 2000
    with pytest.raises(ValueError, match="robot 1: present_ticks outside"):
        batch.step(ticks, imus, forces)
    with pytest.raises(ValueError, match=r"present_ticks must have shape \(3, 18\)"):
        batch.step(ticks[:, :17], imus, forces)
    with pytest.raises(ValueError, match="distinct"):
        batch.step(ticks[:2], imus[:2], forces[:2], rows=[0, 0])
    with pytest.raises(IndexError, match="robot index 5"):
        batch.robot(5)
    with pytest.raises(ValueError, match="n_robots"):
        BatchPostureController("standing", n_robots=0)
    assert all(d is None for d in (batch.robot(i).diagnostics for i in range(3)))
    assert geometry.N_LEGS == 6


def test_diagnostics_snapshot_builds_every_field_pickles_and_stays_put():
    """The controller's diagnostics are built field by field on access from a snapshot of the
    kernel's rows: every dataclass field is there with its type, the snapshot does not move
    with the next step, it pickles (scenario results cross processes) and replace() works."""
    import dataclasses
    import pickle

    from hexapod_gym.control.posture import PostureEstimate
    from hexapod_gym.control.posture_controller import ControllerDiagnostics

    rng = np.random.default_rng(4)
    ctrl = PostureController("walking")
    stand = ctrl.standing_goal_ticks()
    ticks, imus, forces = _readings(rng, 1, stand, 0.0)
    ctrl.step(ticks[0], imus[0], forces[0], (0.08, 0, 0))
    d = ctrl.diagnostics
    assert isinstance(d, ControllerDiagnostics) and isinstance(d.posture, PostureEstimate)
    values = {f.name: getattr(d, f.name) for f in dataclasses.fields(ControllerDiagnostics)}
    assert values["force_valid"].shape == (6,) and values["force_valid"].all()
    assert type(values["degraded"]) is bool and type(values["tick"]) is int
    assert values["distribution_case"] in ("tripod", "all_six", "reuse_previous", "general")
    goal = d.goal_ticks.copy()
    for t in range(1, 4):
        ticks, imus, forces = _readings(rng, 1, stand, t * 0.01)
        ctrl.step(ticks[0], imus[0], forces[0], (0.08, 0, 0))
    assert d.tick == 0 and np.array_equal(d.goal_ticks, goal)  # a snapshot of step 0
    assert ctrl.diagnostics.tick == 3
    back = pickle.loads(pickle.dumps(d))
    for name, v in values.items():
        if name == "posture":
            assert back.posture.height_m == v.height_m
        else:
            np.testing.assert_array_equal(getattr(back, name), v)
    assert dataclasses.replace(d, tick=7).tick == 7
    with pytest.raises(AttributeError):
        d.no_such_field  # noqa: B018
