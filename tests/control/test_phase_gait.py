"""Phase gaits (§8.3.1, issue 18): ripple, wave, tetrapod beside the unchanged tripod."""

import numpy as np
import pytest

from hexapod_gym.control.gait import PHASE_GAITS, PhaseGait, TripodGait, make_gait
from hexapod_gym.control.params import GaitParams, replace_nested, walking_params

DT = 0.01
FULL = (0.082, 0.0, 0.0)
MAX_SWING = {"ripple": 2, "wave": 1, "tetrapod": 2}


def _gp(gait, **kw):
    return replace_nested(walking_params(), gait__gait=gait, **{f"gait__{k}": v
                                                                for k, v in kw.items()}).gait


def _run(gait_obj, seconds, command=FULL, stop_after_s=None):
    out = []
    for k in range(round(seconds / DT)):
        cmd = command if stop_after_s is None or k * DT < stop_after_s else None
        out.append(gait_obj.step(DT, cmd))
    return out


def test_tripod_is_still_tripod_gait_bit_identical():
    gp = walking_params().gait
    assert gp.gait == "tripod"
    a, b = make_gait(gp), TripodGait(gp)
    assert type(a) is TripodGait
    for oa, ob in zip(_run(a, 3.0, stop_after_s=2.0), _run(b, 3.0, stop_after_s=2.0),
                      strict=True):
        np.testing.assert_array_equal(oa.foot_positions_m, ob.foot_positions_m)


@pytest.mark.parametrize("gait", list(PHASE_GAITS))
def test_duty_factor_and_phase_offsets(gait):
    g = make_gait(_gp(gait))
    assert isinstance(g, PhaseGait)
    duty, offsets, swing_s = PHASE_GAITS[gait]
    assert g.cycle_s == pytest.approx(swing_s / (1 - duty))
    outs = _run(g, 3 * g.cycle_s + 2.0)
    start = round(2.0 / DT) + 7  # after the start-up ramp, off the offsets
    n_cycle = round(g.cycle_s / DT)
    sel = outs[start:start + 2 * n_cycle]
    group = np.array([o.swing_group for o in sel])
    # each leg is in stance (phase region) the duty factor of the time
    np.testing.assert_allclose((~group).mean(axis=0), duty, atol=1.5 / n_cycle)
    # z-inferred stance (§7.2.3.1) differs only near the swing ends (lift < 1 mm)
    z_stance = ~np.array([o.swing for o in sel])
    assert np.all(z_stance.mean(axis=0) >= duty - 1e-9)
    assert np.all(z_stance.mean(axis=0) <= duty + 0.06)
    # each leg's swing starts when the cycle phase passes its offset
    psi = np.array([o.phase for o in sel])
    for leg in range(6):
        starts = np.flatnonzero(group[1:, leg] & ~group[:-1, leg]) + 1
        assert len(starts) == 2
        for s in starts:
            d = (psi[s] - offsets[leg]) % 1.0
            assert min(d, 1 - d) <= DT / g.cycle_s + 1e-9


@pytest.mark.parametrize("gait", list(PHASE_GAITS))
def test_swing_count_and_feet_down_at_start_and_stop(gait):
    g = make_gait(_gp(gait))
    before = g.step(DT, None)
    assert not before.active and not before.swing.any() and np.all(before.lift_m == 0)
    g.reset()
    outs = _run(g, 8.0, stop_after_s=5.0)
    swing = np.array([o.swing for o in outs])
    assert swing.sum(axis=1).max() == MAX_SWING[gait]
    assert (~swing).sum(axis=1).min() == 6 - MAX_SWING[gait]
    lift = np.array([o.lift_m for o in outs])
    assert np.all(lift >= 0)
    # start and stop with the feet on the ground: the lift rises from 0 and falls back to 0
    # continuously (no jump of a mid-swing leg), and the gait ends stopped with all feet down
    assert lift[0].max() < 0.003
    assert np.abs(np.diff(lift, axis=0)).max() < 0.01
    assert not outs[-1].active and np.all(lift[-1] == 0) and not swing[-1].any()
    np.testing.assert_array_equal(outs[-1].foot_positions_m[:, 2], g.nominal_foot_z_m)


@pytest.mark.parametrize("gait", ["ripple", "tetrapod"])
def test_body_speed_matches_the_tripod(gait):
    """Stance feet move at the tripod's mean stance speed at the same command (same stride)."""
    def stance_speed(g):
        outs = _run(g, 7.8)[300:780]  # whole cycles of every gait (4.8 s)
        x = np.array([o.foot_positions_m[:, 0] for o in outs])
        st = ~np.array([o.swing for o in outs])
        v = np.diff(x, axis=0) / DT
        return v[st[1:] & st[:-1]].mean()
    tripod = stance_speed(make_gait(walking_params().gait))
    assert stance_speed(make_gait(_gp(gait))) == pytest.approx(tripod, rel=0.01)


def test_stance_feet_share_one_velocity():
    """All stance feet move together (no leg pushes against another)."""
    outs = _run(make_gait(_gp("wave")), 6.0)[300:]
    x = np.array([o.foot_positions_m[:, 0] for o in outs])
    st = ~np.array([o.swing_group for o in outs])
    v = np.diff(x, axis=0) / DT
    both = st[1:] & st[:-1]
    for k in range(len(v)):
        vs = v[k][both[k]]
        assert np.ptp(vs) < 1e-3


def test_deterministic_and_parameters():
    a = _run(make_gait(_gp("ripple")), 4.0, stop_after_s=3.0)
    b = _run(make_gait(_gp("ripple")), 4.0, stop_after_s=3.0)
    for oa, ob in zip(a, b, strict=True):
        np.testing.assert_array_equal(oa.foot_positions_m, ob.foot_positions_m)
    g = make_gait(_gp("wave", duty_factor=0.75, swing_period_s=0.5,
                      phase_offsets=(0.0, 0.25, 0.5, 0.5, 0.75, 0.0)))
    assert g.duty_factor == 0.75 and g.cycle_s == pytest.approx(2.0)
    with pytest.raises(ValueError, match="gait must be one of"):
        GaitParams(body_height_m=0.072, leg_lift_m=0.075, gait="gallop")
    with pytest.raises(ValueError, match="duty_factor"):
        _gp("wave", duty_factor=0.3)
    with pytest.raises(ValueError, match="phase_offsets"):
        _gp("wave", phase_offsets=(0.0, 0.5))
    with pytest.raises(ValueError, match="PhaseGait"):
        PhaseGait(walking_params().gait)
