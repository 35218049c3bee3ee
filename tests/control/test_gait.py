"""hexapod_ros tripod gait: direction, timing, tripod alternation, start/stop, phase inference."""

import itertools

import numpy as np
import pytest

from hexapod_gym.control.gait import GaitCommand, TripodGait, stance_from_z
from hexapod_gym.control.params import standing_gait, walking_gait
from hexapod_gym.robot import geometry

DT = 0.01
FULL = 0.082  # MAX_METERS_PER_SEC


def run(gait, seconds, command):
    return [gait.step(DT, command) for _ in range(round(seconds / DT))]


def test_zero_command_is_standing():
    gait = TripodGait(standing_gait())
    outs = run(gait, 1.0, None)
    nominal = geometry.initial_foot_positions_body(0.042)
    for o in outs:
        np.testing.assert_array_equal(o.foot_positions_m, nominal)
        assert not o.swing.any() and not o.active


@pytest.mark.parametrize("vx", [FULL, -FULL])
def test_stance_feet_move_opposite_to_command(vx):
    gait = TripodGait(walking_gait())
    outs = run(gait, 4.0, (vx, 0.0, 0.0))
    # Take a half cycle in the steady state (after the command filter settled).
    swaps = [i for i in range(1, len(outs)) if outs[i].half_cycles != outs[i - 1].half_cycles]
    a, b = swaps[-3], swaps[-2]
    seg = outs[a + 2 : b - 2]
    stance_legs = ~seg[0].swing
    assert stance_legs.sum() == 3
    dx = seg[-1].foot_positions_m[:, 0] - seg[0].foot_positions_m[:, 0]
    # forward command: stance feet move backwards in {B}; swing feet forwards
    assert np.all(np.sign(dx[stance_legs]) == -np.sign(vx))
    assert np.all(np.sign(dx[~stance_legs]) == np.sign(vx))
    # stroke ~ 2 * delta * N / pi = 2 * 0.082 * 0.033 * 50 / pi = 0.086 m per half cycle
    full_stroke = 2 * FULL * 0.033 * 50 / np.pi
    assert np.abs(dx[stance_legs]).min() > 0.8 * full_stroke
    assert np.abs(dx[stance_legs]).max() < full_stroke + 1e-9
    # stance feet keep z at nominal, y unchanged for a pure x command
    zs = np.array([o.foot_positions_m[stance_legs, 2] for o in seg])
    assert np.allclose(zs, gait.nominal_foot_z_m)


def test_lateral_and_yaw_commands_follow_body_frame():
    gait = TripodGait(walking_gait())
    outs = run(gait, 3.0, (0.0, FULL, 0.0))
    swaps = [i for i in range(1, len(outs)) if outs[i].half_cycles != outs[i - 1].half_cycles]
    seg = outs[swaps[-2] + 2 : swaps[-1] - 2]
    st = ~seg[0].swing
    dy = seg[-1].foot_positions_m[:, 1] - seg[0].foot_positions_m[:, 1]
    assert np.all(dy[st] < 0)  # command left -> stance feet move right in {B}

    gait = TripodGait(walking_gait())
    outs = run(gait, 3.0, (0.0, 0.0, 0.5))
    swaps = [i for i in range(1, len(outs)) if outs[i].half_cycles != outs[i - 1].half_cycles]
    seg = outs[swaps[-2] + 2 : swaps[-1] - 2]
    st = ~seg[0].swing
    ang0 = np.arctan2(seg[0].foot_positions_m[:, 1], seg[0].foot_positions_m[:, 0])
    ang1 = np.arctan2(seg[-1].foot_positions_m[:, 1], seg[-1].foot_positions_m[:, 0])
    dang = np.angle(np.exp(1j * (ang1 - ang0)))
    assert np.all(dang[st] < 0)  # CCW body yaw -> stance feet rotate CW in {B}


def test_half_cycle_duration_and_tripods_alternate():
    gait = TripodGait(walking_gait())
    outs = run(gait, 6.0, GaitCommand(vx_m_s=FULL))
    swap_idx = [i for i in range(1, len(outs)) if outs[i].half_cycles != outs[i - 1].half_cycles]
    durations = np.diff(np.array(swap_idx) * DT)
    assert len(durations) >= 5
    np.testing.assert_allclose(durations, 0.8, atol=DT + 1e-9)  # §7.4.2: ~0.8 s per phase
    tripod_a = np.zeros(6, bool)
    tripod_a[list(geometry.TRIPOD_A)] = True
    assert np.array_equal(outs[5].swing_group, tripod_a)  # RR, RF, LM swing first
    groups = [outs[i + 3].swing_group for i in swap_idx]
    for g0, g1 in itertools.pairwise(groups):
        assert np.array_equal(g0, ~g1)
    # mid-swing: exactly the swing group is lifted, by LEG_LIFT_HEIGHT at phase 1/2
    mid = next(o for o in outs[100:] if abs(o.phase - 0.5) < 0.007)
    assert np.array_equal(mid.swing, mid.swing_group)
    assert mid.lift_m[mid.swing] == pytest.approx(0.075, abs=1e-4)


def test_iteration_period_sets_timing():
    from dataclasses import replace

    p = replace(walking_gait(), iteration_period_s=0.01)  # 0.5 s half cycle
    gait = TripodGait(p)
    outs = run(gait, 3.0, (FULL, 0, 0))
    swap_idx = [i for i in range(1, len(outs)) if outs[i].half_cycles != outs[i - 1].half_cycles]
    np.testing.assert_allclose(np.diff(swap_idx) * DT, 0.5, atol=DT + 1e-9)


def test_stop_puts_all_feet_down():
    gait = TripodGait(walking_gait())
    run(gait, 2.3, (FULL, 0, 0))
    outs = run(gait, 3.0, (0, 0, 0))
    last = outs[-1]
    assert not last.active and not last.swing.any()
    np.testing.assert_allclose(last.foot_positions_m[:, 2], gait.nominal_foot_z_m)
    np.testing.assert_allclose(
        last.foot_positions_m[:, :2], geometry.initial_foot_positions_body(0.072)[:, :2],
        atol=1.5e-3
    )
    # no foot drops: lift decreases continuously at the end (no jump > one step's worth)
    lifts = np.array([o.lift_m for o in outs])
    assert np.abs(np.diff(lifts, axis=0)).max() < 0.075 * np.pi / 50 * (DT / 0.016) + 1e-9


def test_phase_inferred_from_z_only():
    z_nom = -0.153
    z = np.array([z_nom, z_nom + 0.0009, z_nom + 0.0011, z_nom + 0.05, z_nom - 0.01, z_nom])
    np.testing.assert_array_equal(stance_from_z(z, z_nom), [1, 1, 0, 0, 1, 1])


def test_command_validation():
    gait = TripodGait(walking_gait())
    with pytest.raises(ValueError, match="shape"):
        gait.step(DT, np.zeros(2))
    with pytest.raises(ValueError, match="NaN"):
        gait.step(DT, [np.nan, 0, 0])
    with pytest.raises(ValueError, match="dt_s"):
        gait.step(0.0, None)
