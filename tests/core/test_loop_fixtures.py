"""The compiled PostureController (the core at N = 1) on hexapod_ros' variable-period loop: the
recorded calls of ``scripts/record_loop_fixtures.py`` (the numpy PostureController of e46c90e
before it was replaced) replayed, every output equal bit for bit (floats within 1e-12 where
numpy's vector math is not libm's, :mod:`float_platform`).

Covered beyond the fixed-period fixtures: ``dt_s`` / ``gait_dt_s`` per tick, the force setpoint
residual, and ``vmc_due`` / ``update_posture_layer`` between ticks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from float_platform import assert_same
from recorder_scripts import load_recorder

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control import PostureController

FIXTURES = sorted((Path(__file__).resolve().parents[1] / "fixtures" / "core").glob(
    "loop_*.npz"))


def test_the_loop_fixtures_are_there():
    assert {p.stem for p in FIXTURES} == {
        f"loop_{name}" for name in load_recorder("record_loop_fixtures").SCENARIOS}


@pytest.mark.parametrize("path", FIXTURES, ids=[p.stem for p in FIXTURES])
def test_variable_period_loop_equals_the_recorded_numpy_controller(path):
    loop = load_recorder("record_loop_fixtures")
    fields = load_recorder("record_controller_fixtures").FIELDS
    name = path.stem.removeprefix("loop_")
    with np.load(path) as z:
        fx = {k: z[k] for k in z.files}
    inp = {k[3:]: v for k, v in fx.items() if k.startswith("in_")}
    got = loop.run(PostureController, loop.scenario_params(name), str(fx["mode"]), inp, fields)
    want = {k[4:]: v for k, v in fx.items() if k.startswith("out_")}
    assert set(got) == set(want)
    for key in sorted(want):
        assert_same(got[key], want[key], err_msg=f"{name}: {key}")
    # the cases this fixture exists for did occur
    ticks = inp["kind"] == 0
    assert (inp["has_fres"] & ticks).sum() > 50
    assert len(set(inp["dt"][ticks].tolist())) >= 5
    if fx["mode"] == "compensated":
        assert want["layer_ran"].sum() > 10
        assert (want["force_setpoint_residual_n"] != 0).any()


def test_variable_period_clock_and_bad_periods():
    ctrl = PostureController("walking")
    stand = ctrl.standing_goal_ticks().astype(float)
    imu = ImuReading(np.array([1.0, 0, 0, 0]), np.zeros(3), 0.0)
    forces = np.zeros((6, 3))
    forces[:, 2] = 4.0
    for dt in (0.03, 0.002, 0.017):
        ctrl.step(stand, imu, forces, dt_s=dt)
    # t_k = t_{k-1} + dt_k from t_0 = 0; time_s = the last step's time + one control period
    assert ctrl.diagnostics.time_s == pytest.approx(0.002 + 0.017)
    assert ctrl.time_s == pytest.approx(0.002 + 0.017 + 0.01)
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt_s must be finite and > 0"):
            ctrl.step(stand, imu, forces, dt_s=bad)
        with pytest.raises(ValueError, match="gait_dt_s must be finite and > 0"):
            ctrl.step(stand, imu, forces, gait_dt_s=bad)
    with pytest.raises(ValueError, match="force_setpoint_residual_n"):
        ctrl.step(stand, imu, forces, force_setpoint_residual_n=np.full(6, np.nan))
    assert ctrl.time_s == pytest.approx(0.002 + 0.017 + 0.01)  # refused steps moved nothing
