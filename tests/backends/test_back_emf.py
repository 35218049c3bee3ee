"""SimConfig.back_emf (issue 28): the AX-12A's speed term as MuJoCo's implicit joint damping.

The option's errors; under "implicit" the servo joints' dof_damping is speed_damping, the torque
written leaves exactly -speed_damping qd out (to float rounding) while the energy count keeps
it, a standing robot agrees with the explicit one, and switching back restores the default
bit for bit. Skips the MuJoCo cases where the optional package is not installed.
"""

import dataclasses
import json
import os

import numpy as np
import pytest

from hexapod_gym.backends.config import BACK_EMF_MODES, SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.tools import converge
from hexapod_gym.tools.scripted import shuffle_goal_ticks

if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")


def _mujoco_backend():
    pytest.importorskip("mujoco", reason="the optional MuJoCo engine is not installed")
    from hexapod_gym.backends.mujoco_backend import MujocoBackend
    return MujocoBackend


def _shuffle(b, n):
    out = []
    for _ in range(n):
        b.write_goal_ticks(shuffle_goal_ticks(b.time_s))
        b.step()
        out.append(np.concatenate([b.true_base_pose()[0], b.read_foot_forces_n().ravel(),
                                   [b.mechanical_energy_j()]]))
    return np.array(out)


def test_back_emf_modes_are_validated():
    assert SimConfig().back_emf == "explicit"
    assert BACK_EMF_MODES == ("explicit", "implicit")
    with pytest.raises(ValueError, match="back_emf must be one of"):
        SimConfig(back_emf="Implicit")


def test_pybullet_refuses_implicit_back_emf_and_keeps_its_config():
    with pytest.raises(ValueError, match="PyBullet.*no implicitly integrated joint damping"):
        SimBackend(SimConfig(back_emf="implicit"))
    b = SimBackend(SimConfig(settle_s=0.02), seed=0)
    try:
        with pytest.raises(ValueError, match="back_emf='implicit'"):
            b.reconfigure(SimConfig(back_emf="implicit"))
        assert b.config.back_emf == "explicit"
    finally:
        b.close()


def test_mujoco_euler_integrates_joint_damping_implicitly():
    """What "implicit" relies on (MuJoCo Computation > Integrators: Euler is semi-implicit with
    implicit joint damping): one 10 ms step of a 0.004 kg m^2 hinge with 2 N m s/rad takes
    its speed to 1 / (1 + h b / I) = 1/6, where an explicit step would give 1 - h b / I = -4."""
    mujoco = pytest.importorskip("mujoco", reason="the optional MuJoCo engine is not installed")
    m = mujoco.MjModel.from_xml_string(
        '<mujoco><option timestep="0.01" gravity="0 0 0" integrator="Euler"/><worldbody>'
        '<body><joint type="hinge" axis="0 0 1" damping="2"/>'
        '<geom type="sphere" size="0.1" mass="1"/></body></worldbody></mujoco>')
    d = mujoco.MjData(m)
    d.qvel[0] = 1.0
    mujoco.mj_step(m, d)
    assert d.qvel[0] == pytest.approx(1.0 / 6.0, rel=1e-12)


def test_implicit_damping_is_on_the_servo_joints_and_out_of_the_torque():
    MujocoBackend = _mujoco_backend()
    cfg = SimConfig(back_emf="implicit").noiseless()
    b = MujocoBackend(cfg, seed=0)
    d = cfg.actuator.speed_damping
    assert d == pytest.approx(0.2428, abs=1e-4)  # 1.3875 N m / 5.715 rad/s at 11.1 V
    import mujoco
    # Euler with eulerdamp on (RK4 would integrate the damping explicitly)
    assert b.model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert not b.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    damping = np.array(b.model.dof_damping)
    np.testing.assert_array_equal(damping[b._dofs], d)
    others = np.setdiff1d(np.arange(b.model.nv), b._dofs)
    np.testing.assert_array_equal(damping[others], 0.0)
    _shuffle(b, 30)  # moving joints
    _, qd = b._read_joint_states()
    assert np.max(np.abs(qd)) > 0.05
    st, r = b._st, b._r

    def drive(implicit: bool):
        """One servo-kernel evaluation on the present state, without stepping: (forces,
        motor torque, energy increment)."""
        st.implicit_back_emf[r] = implicit
        e0 = float(st.energy_j[r])
        qfrc = np.zeros((1, b.model.nv))
        st.drive(b._rows, b._own_sim, b._e_qpos, b._e_qvel, b._qadr, b._dofs, b._offset,
                 b._sign, b._sign_tpr, qfrc, np.zeros((1, b.model.nv)))
        np.testing.assert_array_equal(qfrc[0, b._dofs], st.forces[r])
        return st.forces[r].copy(), st.tau[r].copy(), float(st.energy_j[r]) - e0

    implicit, tau_i, de_i = drive(True)
    explicit, tau_e, de_e = drive(False)
    st.implicit_back_emf[r] = True
    # the applied torque lacks exactly the joint's damping term -d qd
    np.testing.assert_allclose(implicit - explicit, d * qd, rtol=0, atol=1e-13)
    # the motor torque (tick direction) and the energy still include it
    np.testing.assert_array_equal(tau_i, tau_e)
    assert de_i == de_e > 0
    # the step writes that torque, and MuJoCo adds -d qd (start-of-step speed) as damping
    _, qd = b._read_joint_states()
    b._physics_step()
    np.testing.assert_array_equal(b.data.qfrc_applied[b._dofs], b._forces_buf)
    np.testing.assert_allclose(b.data.qfrc_damper[b._dofs], -d * qd, rtol=1e-12, atol=1e-15)
    # the reported motor torque includes the back-EMF, as the explicit mode's does
    tau_step = st.tau[r]  # the step's motor torque, tick direction, with -d omega
    np.testing.assert_allclose(b.true_motor_torques_nm(), b._sign * tau_step,
                               rtol=0, atol=1e-13)
    b.close()


def test_standing_implicit_agrees_with_explicit_at_2_ms():
    MujocoBackend = _mujoco_backend()
    poses = {}
    for mode in BACK_EMF_MODES:
        b = MujocoBackend(SimConfig(back_emf=mode).noiseless(), seed=0)
        heights, tilts = [], []
        for _ in range(100):  # 1 s
            b.write_goal_ticks(b.initial_goal_ticks)
            b.step()
            pos, roll, pitch, _ = b.true_body_state()
            heights.append(pos[2])
            tilts.append((roll, pitch))
        poses[mode] = np.array(heights), np.degrees(np.array(tilts))
        b.close()
    (h_e, t_e), (h_i, t_i) = poses["explicit"], poses["implicit"]
    assert np.max(np.abs(h_i - h_e)) < 1e-4  # 0.1 mm (measured 0.05 mm)
    assert np.max(np.abs(t_i - t_e)) < 0.02  # deg
    # both sink alike (26 um/s in either mode: the soft gear-friction constraint's creep)
    assert abs(np.ptp(h_i[50:]) - np.ptp(h_e[50:])) < 1e-6


def test_default_is_untouched_and_switching_back_restores_it():
    MujocoBackend = _mujoco_backend()
    base = SimConfig()
    b = MujocoBackend(dataclasses.replace(base, back_emf="implicit"), seed=1)
    _shuffle(b, 10)
    b.reconfigure(base)
    b.reset(seed=2)
    np.testing.assert_array_equal(b.model.dof_damping, 0.0)
    fresh = MujocoBackend(base, seed=2)
    np.testing.assert_array_equal(_shuffle(b, 40), _shuffle(fresh, 40))
    b.close()
    fresh.close()


def test_converge_refuses_a_step_that_does_not_divide_the_control_period(capsys):
    with pytest.raises(SystemExit) as exc:
        converge.main(["--steps-ms", "4", "--engine", "mujoco"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "2.5 physics steps" in err and "5 ms and 3.333 ms" in err
    with pytest.raises(SystemExit):
        converge.main(["--back-emf", "implicit"])  # PyBullet
    assert "needs --engine mujoco" in capsys.readouterr().err
    assert converge.physics_rate_error(200.0) is None
    assert converge._snap_rate(1e3 / 3.333) == 300.0


def test_converge_runs_both_modes_against_the_explicit_reference(tmp_path, capsys):
    _mujoco_backend()
    out = tmp_path / "c.json"
    assert converge.main(["--engine", "mujoco", "--steps-ms", "5", "2", "--seconds", "0.2",
                          "--back-emf", "implicit", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["physics_hz"], r["back_emf"]) for r in rows] == [(200.0, "implicit"),
                                                               (500.0, "implicit")]
    assert all(not r["diverged"] and not r["fell"] for r in rows)
    assert rows[1]["height_mm"] < 0.5  # 2 ms implicit against 2 ms explicit
    assert "reference: 500 Hz with explicit back-EMF" in capsys.readouterr().out
