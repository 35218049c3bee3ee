"""The compiled posture controller (hexapod_gym.core kernels behind BatchPostureController)
against the fixtures recorded from the numpy implementation it replaced (commit e0ff118,
``scripts/record_controller_fixtures.py``) and against the scalar PostureController.

Exactness: every output is compared bit for bit (assert_array_equal), floats included - the
kernels do the reference's operations in its order, and numba's libm and LAPACK/BLAS calls
give numpy's floats. That holds where numpy's float64 sin/cos/arctan2/hypot/arccos/arcsin are
libm's (they are on the project's AVX2 machines, where the fixtures were recorded; checked by
``float_platform.numpy_math_is_libm``, against numba's math). On a CPU where numpy dispatches SIMD (SVML, AVX512) versions, which
differ from libm in the last bits, the float outputs are compared within 1e-12 relative
(atol 1e-15) instead; integers and booleans - goal ticks, IK ticks, contacts, phases, cases -
are compared exactly everywhere.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from float_platform import EXACT
from float_platform import assert_same as _assert_same

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control import PostureController
from hexapod_gym.control.force_distribution import ForceDistributor
from hexapod_gym.control.params import params_for, replace_nested
from hexapod_gym.control.posture_controller import BatchPostureController
from hexapod_gym.core.distribution import CASES, distribute
from hexapod_gym.robot import geometry

FIXTURES = sorted((Path(__file__).resolve().parents[1] / "fixtures" / "core").glob(
    "controller_*.npz"))
PERIOD = 0.01


def _load(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as z:
        return {k: z[k] for k in z.files}


def _replay(fx: dict[str, np.ndarray]):
    """Drive a BatchPostureController on a fixture's inputs; yields (t, robot, diagnostics,
    goals row) for every stepped robot."""
    params = replace_nested(params_for(str(fx["params_base"])),
                            **json.loads(str(fx["params_overrides"])))
    steps, n = fx["in_rows"].shape
    batch = BatchPostureController(params, str(fx["mode"]), PERIOD, n)
    for t in range(steps):
        for k in range(n):
            if fx["in_resets"][t, k]:
                batch.robot(k).reset()
            sp = fx["in_setpoints"][t, k]
            cur = batch.robot(k).setpoints
            if tuple(sp) != (cur.height_m, cur.roll_rad, cur.pitch_rad):
                batch.robot(k).set_setpoints(*sp)
        rows = [k for k in range(n) if fx["in_rows"][t, k]]
        imus = [ImuReading(fx["in_quat"][t, k], np.zeros(3), t * PERIOD) for k in rows]
        res = [fx["in_residual"][t, k] if fx["in_has_residual"][t, k] else None for k in rows]
        fv = [fx["in_force_valid"][t, k] if fx["in_has_force_valid"][t, k] else None
              for k in rows]
        goals = batch.step(fx["in_ticks"][t, rows].astype(float), imus,
                           fx["in_forces"][t, rows], [fx["in_commands"][t, k] for k in rows],
                           delta_z_residual_m=res, rows=rows, force_valid=fv)
        for j, k in enumerate(rows):
            yield t, k, batch.robot(k).diagnostics, goals[j]


def _fields(d) -> dict[str, np.ndarray]:
    """The diagnostics as the fixtures store them (record_controller_fixtures.FIELDS)."""
    p = d.posture
    return {
        "height_m": p.height_m, "roll_rad": p.roll_rad, "pitch_rad": p.pitch_rad,
        "contact": p.contact, "n_height_feet": p.n_height_feet,
        "measured_feet_m": p.foot_positions_m, "vmc_updated": d.vmc_updated,
        "vmc_output": d.vmc_output, "vmc_error": d.vmc_error,
        "case": CASES.index(d.distribution_case), "distribution_legs": d.distribution_legs,
        "force_setpoints_n": d.force_setpoints_n, "gait_swing": d.gait_swing,
        "leg_swing": d.leg_swing, "gait_phase": d.gait_phase, "gait_active": d.gait_active,
        "gait_feet_m": d.gait_foot_positions_m, "delta_z_m": d.delta_z_m,
        "delta_p_m": d.delta_p_m, "leg_saturated": d.leg_saturated,
        "delta_z_residual_m": d.delta_z_residual_m,
        "foot_targets_z_m": d.foot_targets_m[:, 2],
        "ik_targets_clamped_m": (np.zeros((6, 3)) if d.ik_reachable.all()
                                 else d.ik_targets_m),
        "ik_reachable": d.ik_reachable, "joint_angles_rad": d.joint_angles_rad,
        "ik_goal_ticks": d.ik_goal_ticks, "ticks_in_range": d.ticks_in_range,
        "goal_ticks": d.goal_ticks, "force_valid": d.force_valid, "degraded": d.degraded,
        "tick": d.tick, "time_s": d.time_s,
    }


def test_numpy_math_is_libm_on_this_machine():
    """Informative: where this fails the float comparisons fall back to 1e-12 relative."""
    if not EXACT:
        pytest.skip("numpy's float64 vector math is not libm's here (SIMD): 1e-12 relative")


def test_fixtures_are_there_and_small():
    assert len(FIXTURES) >= 9
    assert sum(p.stat().st_size for p in FIXTURES) < 2_000_000


@pytest.mark.parametrize("path", FIXTURES, ids=[p.stem for p in FIXTURES])
def test_kernels_equal_the_recorded_implementation(path):
    fx = _load(path)
    n_checked = 0
    for t, k, d, goals in _replay(fx):
        np.testing.assert_array_equal(goals, fx["out_goal_ticks"][t, k], err_msg=f"t={t} k={k}")
        got = _fields(d)
        for name, value in got.items():
            _assert_same(value, fx[f"out_{name}"][t, k], err_msg=f"{name} t={t} robot {k}")
        # the targets' x, y are the gait's, the clamped ones the targets where in reach
        np.testing.assert_array_equal(d.foot_targets_m[:, :2], d.gait_foot_positions_m[:, :2])
        if d.ik_reachable.all():
            np.testing.assert_array_equal(d.ik_targets_m, d.foot_targets_m)
        np.testing.assert_array_equal(d.posture.foot_force_z_n, fx["in_forces"][t, k, :, 2])
        n_checked += 1
    assert n_checked == int(fx["in_rows"].sum())


def _readings(rng, n, stand, t):
    ticks = np.clip(stand + rng.integers(-25, 26, (n, 18)), 0, 1023)
    imus = []
    for _ in range(n):
        r, p = rng.normal(0, 0.05, 2)
        q = np.array([np.cos(r / 2) * np.cos(p / 2), np.sin(r / 2) * np.cos(p / 2),
                      np.cos(r / 2) * np.sin(p / 2), -np.sin(r / 2) * np.sin(p / 2)])
        imus.append(ImuReading(q, np.zeros(3), t))
    forces = rng.normal(0, 1.0, (n, 6, 3))
    forces[:, :, 2] = rng.uniform(-1.0, 9.0, (n, 6))
    forces[rng.uniform(size=(n, 6)) < 0.3, 2] = 0.0
    return ticks, imus, forces


@pytest.mark.parametrize("gait", ["tripod", "ripple", "wave", "tetrapod"])
@pytest.mark.parametrize("method", ["dissertation", "general"])
def test_n_robots_equal_n_scalar_controllers(gait, method):
    """N = 5 robots with different commands, residuals and force validity against five
    PostureControllers, goals and every diagnostics field bit for bit."""
    params = replace_nested(params_for("walking"), gait__gait=gait,
                            distribution__method=method)
    n = 5
    rng = np.random.default_rng(hash((gait, method)) % 2**32)
    batch = BatchPostureController(params, "compensated", PERIOD, n)
    scalars = [PostureController(params, "compensated", PERIOD) for _ in range(n)]
    stand = scalars[0].standing_goal_ticks()
    cmds = np.array([[0.082, 0, 0], [0.05, 0.02, 0], [0, 0, 0.3], [0.0, 0.0, 0.0],
                     [0.03, -0.03, -0.1]])
    for t in range(60):
        ticks, imus, forces = _readings(rng, n, stand, t * PERIOD)
        res = rng.uniform(-0.01, 0.01, (n, 6))
        fv = [None if (t + k) % 4 else rng.uniform(size=6) > 0.3 for k in range(n)]
        goals = batch.step(ticks, imus, forces, cmds, delta_z_residual_m=res, force_valid=fv)
        for k in range(n):
            goal = scalars[k].step(ticks[k], imus[k], forces[k], cmds[k],
                                   delta_z_residual_m=res[k], force_valid=fv[k])
            np.testing.assert_array_equal(goals[k], goal)
            a, b = batch.robot(k).diagnostics, scalars[k].diagnostics
            for name, value in _fields(b).items():
                _assert_same(_fields(a)[name], value, err_msg=f"{name} t={t} robot {k}")


@pytest.mark.parametrize("mode", ["standing", "walking"])
@pytest.mark.parametrize("method", ["dissertation", "general"])
def test_distribution_kernel_equals_force_distributor(mode, method):
    """Every stance set (including fewer than three legs: the previous set again), force
    validity masks, random wrenches and measured feet, the previous-legs state carried."""
    params = replace_nested(params_for("walking"), distribution__method=method)
    ref = ForceDistributor(params.distribution, mode)
    prev = np.ones(6, dtype=bool)
    rng = np.random.default_rng(3)
    nominal = geometry.initial_foot_positions_body(geometry.WALKING_BODY_HEIGHT_M)[:, :2]
    middle = np.zeros(6, dtype=bool)
    middle[list(geometry.MIDDLE_LEGS)] = True
    d = params.distribution
    seen = set()
    for i in range(400):
        w = np.array([rng.uniform(0, 40), rng.normal(0, 1.5), rng.normal(0, 1.5)])
        xy = nominal + rng.normal(0, 0.01, (6, 2))
        stance = rng.uniform(size=6) > rng.uniform(0.1, 0.9)
        if i % 5 == 0:  # the tripods
            stance = np.isin(np.arange(6), geometry.TRIPOD_A if i % 2 else geometry.TRIPOD_B)
        valid = np.ones(6, dtype=bool) if i % 3 else rng.uniform(size=6) > 0.3
        legs, f = np.zeros(6, dtype=bool), np.zeros(6)
        args = (w, np.ascontiguousarray(xy), stance, valid, not valid.all(), mode == "walking",
                method == "general", prev, middle, d.setpoint_min_n, d.setpoint_max_n,
                d.force_priority, d.lever_ref_m, legs, f)
        try:
            r = ref.distribute(w, xy, stance, None if valid.all() else valid)
        except ValueError as exc:
            # a general support of two legs (readings invalid) reused by the dissertation
            # rule's n < 3 case: the reference's eq 7.2 refuses it, and so does the kernel
            assert "exactly 3 legs" in str(exc)
            with pytest.raises(ValueError, match="exactly 3 legs"):
                distribute(*args)
            seen.add("refused")
            ref.reset()
            prev[:] = True
            continue
        case = distribute(*args)
        assert CASES[case] == r.case
        seen.add(r.case)
        np.testing.assert_array_equal(legs, r.legs)
        np.testing.assert_array_equal(f, r.unlimited_n)  # numpy's and numba's LAPACK / BLAS
        np.testing.assert_array_equal(prev, ref.previous_legs)
    if mode == "walking":
        assert "reuse_previous" in seen


def test_bad_inputs_raise_clear_errors():
    batch = BatchPostureController("walking", "compensated", PERIOD, 2)
    stand = PostureController("walking").standing_goal_ticks()
    ticks = np.tile(stand, (2, 1)).astype(float)
    imus = [ImuReading(np.array([1.0, 0, 0, 0]), np.zeros(3), 0.0)] * 2
    forces = np.full((2, 6, 3), 3.0)
    batch.step(ticks, imus, forces)
    with pytest.raises(ValueError, match="robot 1: present_ticks contains NaN"):
        bad = ticks.copy()
        bad[1, 3] = np.nan
        batch.step(bad, imus, forces)
    with pytest.raises(ValueError, match=r"foot_forces_n must have shape \(2, 6, 3\)"):
        batch.step(ticks, imus, forces[:, :5])
    with pytest.raises(ValueError, match="robot 0: imu.quaternion_wxyz has zero norm"):
        batch.step(ticks, [ImuReading(np.zeros(4), np.zeros(3), 0.0)] * 2, forces)
    with pytest.raises(ValueError, match="robot 1: imu.quaternion_wxyz contains NaN"):
        batch.step(ticks, [imus[0], ImuReading(np.full(4, np.nan), np.zeros(3), 0.0)], forces)
    with pytest.raises(ValueError, match=r"robot 1: command must be a GaitCommand or shape"):
        batch.step(ticks, imus, forces, [None, (1.0, 2.0)])
    with pytest.raises(ValueError, match="robot 0: command contains NaN"):
        batch.step(ticks, imus, forces, np.array([[np.nan, 0, 0], [0, 0, 0]]))
    with pytest.raises(ValueError, match="robot 1: delta_z_residual_m contains NaN"):
        batch.step(ticks, imus, forces, delta_z_residual_m=[None, np.full(6, np.nan)])
    with pytest.raises(ValueError, match=r"robot 0: delta_z_residual_m must have shape \(6,\)"):
        batch.step(ticks, imus, forces, delta_z_residual_m=np.zeros((2, 5)))
    with pytest.raises(ValueError, match=r"robot 1: force_valid must have shape \(6,\)"):
        batch.step(ticks, imus, forces, force_valid=[None, np.ones(5, dtype=bool)])
    with pytest.raises(ValueError, match="robot 0: force_valid must be booleans"):
        batch.step(ticks, imus, forces, force_valid=[np.full(6, 2), None])
    with pytest.raises(ValueError, match="commands: one per robot"):
        batch.step(ticks, imus, forces, [None])
    # a failed step moves no state: the next good step is tick 1 of both robots
    batch.step(ticks, imus, forces)
    assert [batch.robot(k).diagnostics.tick for k in range(2)] == [1, 1]


def test_diagnostics_are_snapshots_of_each_step():
    """The diagnostics are built on access from the kernel's rows, as copies: an object
    taken at one step does not change with the next; a reset robot has none."""
    batch = BatchPostureController("walking", "compensated", PERIOD, 2)
    stand = PostureController("walking").standing_goal_ticks()
    rng = np.random.default_rng(2)
    ticks, imus, forces = _readings(rng, 2, stand, 0.0)
    batch.step(ticks, imus, forces, [(0.082, 0, 0)] * 2)
    d0 = batch.robot(0).diagnostics
    assert d0 is batch.robot(0).diagnostics  # cached until the robot steps again
    goal0, feet0 = d0.goal_ticks.copy(), d0.gait_foot_positions_m.copy()
    for t in range(1, 30):
        ticks, imus, forces = _readings(rng, 2, stand, t * PERIOD)
        batch.step(ticks, imus, forces, [(0.082, 0, 0)] * 2)
    d1 = batch.robot(0).diagnostics
    assert (d0.tick, d1.tick) == (0, 29)
    np.testing.assert_array_equal(d0.goal_ticks, goal0)
    np.testing.assert_array_equal(d0.gait_foot_positions_m, feet0)
    assert not np.array_equal(d1.gait_foot_positions_m, feet0)
    batch.reset([0])
    assert batch.robot(0).diagnostics is None and batch.robot(1).diagnostics.tick == 29
    assert batch.robot(0).time_s == 0.0 and batch.robot(1).time_s == 30 * PERIOD


def test_a_step_of_no_robots_moves_nothing():
    batch = BatchPostureController("standing", "compensated", PERIOD, 2)
    out = batch.step(np.zeros((0, 18)), [], np.zeros((0, 6, 3)), [], rows=[])
    assert out.shape == (0, 18) and out.dtype == np.int64
    assert batch.robot(0).diagnostics is None and batch.robot(0).time_s == 0.0
    with pytest.raises(ValueError, match=r"present_ticks must have shape \(0, 18\)"):
        batch.step(np.zeros((1, 18)), [], np.zeros((0, 6, 3)), rows=[])
