"""Gear backlash in the servo kernel (``AX12AParams.backlash_ticks``, issue 29's candidate term):
the law's torque reaches the output only while the motor presses a flank of the play."""

from __future__ import annotations

import numpy as np
import pytest

from hexapod_gym.core.servo import ServoRows
from hexapod_gym.robot import ax12, geometry

DT = 0.001
ROWS = np.zeros(1, dtype=np.int64)
JOINTS = np.arange(18, dtype=np.int64)
OFFSET = np.zeros(18)
SIGN = np.ones(18)
SIGN_TPR = SIGN * geometry.TICKS_PER_RAD


def _servos(backlash: float) -> ServoRows:
    st = ServoRows(1)
    act = ax12.AX12AParams(backlash_ticks=backlash, punch=0.0)
    st.set_robot(0, act, DT, implicit_back_emf=False, explicit_friction=True,
                 friction_speed_rad_s=0.05, pp_every=1, daq_alpha=1.0)
    return st


def _step(st: ServoRows, q_rad: float, qd_rad_s: float, goal_ticks: float) -> np.ndarray:
    """One kernel step with every joint at q, qd and goal; the law's torques (tick direction)."""
    qpos, qvel = np.full((1, 18), q_rad), np.full((1, 18), qd_rad_s)
    st.goal[0] = goal_ticks
    st.setpoint[0] = goal_ticks
    st.whole_tick_goal[0] = False
    st.drive(ROWS, ROWS, qpos, qvel, JOINTS, JOINTS, OFFSET, SIGN, SIGN_TPR,
             np.zeros((1, 18)), np.zeros((1, 18)))
    return st.tau[0].copy()


def test_zero_backlash_leaves_the_gap_alone_and_the_torque_is_the_laws():
    st = _servos(0.0)
    tau = _step(st, 0.0, 0.0, geometry.CENTER_TICK + 20.0)
    law = ax12.ServoTorque(ax12.AX12AParams(punch=0.0), 18)
    np.testing.assert_allclose(tau, law(np.full(18, 20.0), np.zeros(18), np.zeros(18)))
    assert (st.gap == 0.0).all() and tau[0] > 0


def test_a_torque_reversal_crosses_the_play_before_the_output_is_driven():
    b = 4.0
    st = _servos(b)
    st.gap[0] = b / 2  # pressing the + flank
    err = 20.0
    tau_plus = _step(st, 0.0, 0.0, geometry.CENTER_TICK + err)
    assert tau_plus[0] > 0 and st.gap[0, 0] == b / 2  # engaged, stays at the flank
    # the goal reverses: the motor leaves the flank at its unloaded speed times the duty
    act = ax12.AX12AParams(backlash_ticks=b, punch=0.0)
    duty = ax12.ServoTorque(act, 1)(np.array([-err]), np.zeros(1), np.zeros(1))[0] / act.stall_torque_nm
    speed_tps = duty * act.no_load_speed_rad_s * ax12.TICKS_PER_RAD
    n_cross = int(np.ceil(b / abs(speed_tps) / DT))
    for k in range(n_cross - 1):
        tau = _step(st, 0.0, 0.0, geometry.CENTER_TICK - err)
        assert (tau == 0.0).all(), f"step {k}: torque inside the play"
        np.testing.assert_allclose(st.gap[0, 0], b / 2 + (k + 1) * speed_tps * DT)
    tau = _step(st, 0.0, 0.0, geometry.CENTER_TICK - err)
    assert st.gap[0, 0] == -b / 2 and tau[0] == pytest.approx(duty * act.stall_torque_nm)


def test_an_undriven_output_moves_through_the_play_and_then_drags_the_motor():
    b = 2.0
    st = _servos(b)
    qd = 0.5  # rad/s in tick direction; goal at the present tick: no drive (the margin)
    v_out = qd * geometry.TICKS_PER_RAD
    n_free = int(np.floor((b / 2) / (v_out * DT)))
    for _ in range(n_free):
        tau = _step(st, 0.0, qd, geometry.CENTER_TICK)
        assert (tau == 0.0).all()
    tau = _step(st, 0.0, qd, geometry.CENTER_TICK)
    # at the - flank: the motor is turned by the output and brakes it (the speed term)
    act = ax12.AX12AParams(backlash_ticks=b, punch=0.0)
    assert st.gap[0, 0] == -b / 2 and tau[0] == pytest.approx(-qd * act.speed_damping)


def test_backlash_is_checked_and_needs_the_explicit_speed_term():
    with pytest.raises(ValueError, match="backlash_ticks"):
        ax12.AX12AParams(backlash_ticks=-1.0)
    with pytest.raises(ValueError, match="backlash_ticks"):
        ax12.AX12AParams(backlash_ticks=25.0)
    st = ServoRows(1)
    with pytest.raises(ValueError, match="back_emf='explicit'"):
        st.set_robot(0, ax12.AX12AParams(backlash_ticks=2.0), DT, implicit_back_emf=True,
                     explicit_friction=False, friction_speed_rad_s=0.05, pp_every=1,
                     daq_alpha=1.0)


@pytest.mark.parametrize("backend", ["sim", "mujoco"])
def test_a_robot_with_backlash_stands_and_differs_from_one_without(backend):
    """Both engines take the term through SimConfig.actuator: the standing robot is held (the
    play is 1 tick, 0.3 deg) and its attitude differs from the rigid gear train's."""
    import dataclasses

    import gymnasium as gym

    import hexapod_gym
    from hexapod_gym.backends.config import SimConfig

    qs = []
    for b in (0.0, 1.0):
        cfg = SimConfig()
        cfg = dataclasses.replace(cfg, actuator=dataclasses.replace(cfg.actuator,
                                                                    backlash_ticks=b))
        env = gym.make(hexapod_gym.ENV_ID, task="stand", backend=backend, sim_config=cfg)
        env.reset(seed=0)
        for _ in range(20):
            env.step(np.zeros(env.action_space.shape))
        w, x, y, z = env.unwrapped.last_sensor_reading[1].quaternion_wxyz
        qs.append(np.array([w, x, y, z]))
        tilt = np.degrees(np.arccos(np.clip(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0)))
        assert tilt < 2.0, f"{backend}, backlash {b}: body tilted {tilt:.2f} deg"
        env.close()
    assert not np.array_equal(qs[0], qs[1])
