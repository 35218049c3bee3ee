"""Smoke test of the GPU mapping (docs/gpu_path.md): blocks of the array core as Warp kernels over
(nworld, 18) float64 arrays, launched on Warp's CPU device, against the numpy code they map.

* the servo half of a physics step (SimulatedServos._drive_servos, the compiled core: ticks, slewed setpoint,
  AX-12A torque, joint torques with the gear friction / back-EMF options, energy), with a
  different actuator per robot (domain randomisation as data);
* the present-position sampling (a per-robot mask on the step counters);
* the goal latency queue as a fixed-size ring (SimulatedServos' queue);
* the DAQ's first-order filter and read-out (FootForceDAQ, the same noise draws).

Each agrees with its reference to 1e-12 relative (on the machine this was written on: bit for
bit; Warp's CPU code is clang's, numpy's is numpy's, so the test does not demand that). The
last test, if MuJoCo Warp is installed, closes the loop on the robot itself: the servo kernels
read mjw.Data's qpos/qvel and write its qfrc_applied every physics step, MuJoCo Warp steps two
worlds, and the float32 GPU-path trajectory stays within 1e-5 rad of the CPU MujocoBackend's
float64 one over 0.1 s of standing; the foot forces through the DAQ kernels agree to 0.02 N.

Skipped only when warp (warp-lang, extra ``gpu``) is not installed. The first run compiles the
kernels (~4 s here; the MuJoCo Warp test ~45 s on 2 cores); Warp caches them in
~/.cache/warp.
"""

from dataclasses import replace

import numpy as np
import pytest

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sensors import FootForceDAQ, FootForceParams
from hexapod_gym.backends.sim_common import SimulatedServos
from hexapod_gym.gpu import warp_kernels as wk
from hexapod_gym.robot import ax12, geometry

pytestmark = pytest.mark.skipif(not wk.warp_available(),
                                reason="warp (warp-lang, extra gpu) is not installed")

RTOL = 1e-12
ATOL = 1e-15
DT = 0.002
N_WORLD = 6


@pytest.fixture(scope="module", autouse=True)
def _quiet_warp():
    import warp as wp

    wp.config.quiet = True
    wk.kernels()


class _Servos(SimulatedServos):
    """SimulatedServos' engine-independent methods on a bare object (the compiled core at
    N = 1, which equals the recorded numpy implementation bit for bit, tests/core): the
    reference."""

    def __init__(self, config: SimConfig) -> None:
        self.config = config
        self._init_servo_rows()
        self._derive_servo_rates()
        self._sign = geometry.servo_side_sign()
        self._offset = geometry.servo_offsets_rad()
        self._sign_tpr = self._sign * geometry.TICKS_PER_RAD
        self._joints = np.arange(geometry.N_SERVOS, dtype=np.int64)

    def set_goal(self, goal: np.ndarray, setpoint: np.ndarray, whole_ticks: bool) -> None:
        st = self._st
        st.goal[0], st.setpoint[0], st.whole_tick_goal[0] = goal, setpoint, whole_ticks

    def servo_drive(self, q: np.ndarray, qd: np.ndarray):
        """One physics step's servo side on joint angles q, rates qd: (ticks, tau, forces)."""
        qfrc = np.zeros((1, geometry.N_SERVOS))
        self._drive_servos(q[None], qd[None], self._joints, self._joints, qfrc,
                           np.zeros((1, geometry.N_SERVOS)))
        st = self._st
        return st.ticks[0], st.tau[0], st.forces[0]


def _actuators(rng: np.random.Generator, n: int, **fixed) -> list[ax12.AX12AParams]:
    """n randomised AX-12A parameter sets (domain randomisation: one per robot)."""
    out = []
    for _ in range(n):
        kw = {"supply_voltage_v": rng.uniform(9.0, 12.0),
              "compliance_margin_ticks": float(rng.integers(0, 4)),
              "compliance_slope_ticks": float(rng.choice([16.0, 32.0, 64.0])),
              "punch": float(rng.integers(0, 64)),
              "torque_limit": float(rng.integers(600, 1024)),
              "coulomb_friction_nm": rng.uniform(0.0, 0.06),
              "viscous_friction_nm_s": rng.uniform(0.0, 0.02)}
        kw.update(fixed)
        out.append(ax12.AX12AParams(**kw))
    return out


CASES = {
    "default": ({}, {}, True),
    "fractional_goals": ({}, {}, False),
    "explicit_friction_load": ({"gear_friction": "explicit"}, {"load_friction_ratio": 0.1},
                               True),
    "implicit_back_emf": ({"back_emf": "implicit"}, {}, True),
    "slew_speed_and_lag": ({}, {"moving_speed": 150.0, "setpoint_time_constant_s": 0.02}, True),
    "slew_lag_only": ({}, {"setpoint_time_constant_s": 0.03}, False),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_servo_drive_matches_sim_common(case):
    cfg_kw, act_kw, whole_ticks = CASES[case]
    rng = np.random.default_rng(sum(map(ord, case)))
    acts = _actuators(rng, N_WORLD, **act_kw)
    refs = [_Servos(replace(SimConfig(**cfg_kw), actuator=a)) for a in acts]
    sign, off = geometry.servo_side_sign(), geometry.servo_offsets_rad()
    q = rng.normal(0.0, 0.5, (N_WORLD, 18))
    centre = np.rint(geometry.CENTER_TICK + (q - off) * sign * geometry.TICKS_PER_RAD)
    goal = centre + rng.integers(-80, 81, (N_WORLD, 18))
    if not whole_ticks:
        goal = goal + rng.uniform(-0.5, 0.5, goal.shape)
    setpoint = goal + rng.uniform(-30.0, 30.0, goal.shape)  # a setpoint still slewing
    rows = wk.servo_param_rows(acts, DT)
    energy = np.zeros(N_WORLD)
    for step in range(3):  # three physics steps: the setpoint and the energy carry over
        qd = rng.normal(0.0, 2.0, (N_WORLD, 18))
        q = q + DT * qd
        got = wk.servo_drive(q, qd, goal, setpoint, rows, dt_s=DT, energy_j=energy,
                             explicit_friction=cfg_kw.get("gear_friction") == "explicit",
                             implicit_back_emf=cfg_kw.get("back_emf") == "implicit",
                             friction_speed_rad_s=SimConfig().explicit_friction_speed_rad_s)
        for w, ref in enumerate(refs):
            if step == 0:
                ref.set_goal(goal[w], setpoint[w], whole_ticks)
            ticks, tau, forces = (a.copy() for a in ref.servo_drive(q[w], qd[w]))
            np.testing.assert_array_equal(got["ticks"][w], ticks)
            np.testing.assert_allclose(got["tau_ticks"][w], tau, rtol=RTOL, atol=ATOL)
            np.testing.assert_allclose(got["forces"][w], forces, rtol=RTOL, atol=ATOL)
            np.testing.assert_allclose(got["setpoint"][w], ref._setpoint, rtol=RTOL, atol=ATOL)
            np.testing.assert_allclose(got["energy_j"][w], ref.mechanical_energy_j(), rtol=RTOL,
                                       atol=ATOL)
        setpoint, energy = got["setpoint"], got["energy_j"]


def test_servo_drive_matches_the_torque_law_bit_for_bit_here():
    """The compliance-law torque alone (ax12.servo_torque_nm on the potentiometer ticks): the
    same IEEE operations in the same order. Equal to 1e-12 relative in any case; the bit
    equality seen when this was written is reported, not required."""
    rng = np.random.default_rng(7)
    act = ax12.AX12AParams()
    q = rng.normal(0.0, 0.5, (N_WORLD, 18))
    qd = rng.normal(0.0, 3.0, (N_WORLD, 18))
    sign, off = geometry.servo_side_sign(), geometry.servo_offsets_rad()
    ticks = np.rint(geometry.CENTER_TICK + (q - off) * (sign * geometry.TICKS_PER_RAD))
    goal = ticks + rng.integers(-60, 61, ticks.shape)
    got = wk.servo_drive(q, qd, goal, goal.copy(), wk.servo_param_rows(act, DT, N_WORLD),
                         dt_s=DT)
    ref = ax12.servo_torque_nm(goal, ticks, sign * qd, act)
    np.testing.assert_allclose(got["tau_ticks"], ref, rtol=RTOL, atol=ATOL)
    print("bit-identical:", np.array_equal(got["tau_ticks"], ref))


def test_present_sample_masks_by_each_robots_step_count():
    rng = np.random.default_rng(3)
    ticks = rng.uniform(-20.0, 1050.0, (N_WORLD, 18)).round()
    present = rng.integers(0, 1024, (N_WORLD, 18))
    steps = np.array([5, 10, 15, 0, 7, 20])  # per robot: counters differ after resets
    got = wk.present_sample(ticks, steps, 5, present)
    ref = np.where((steps % 5 == 0)[:, None], np.clip(ticks, 0, 1023).astype(np.int64), present)
    np.testing.assert_array_equal(got, ref)


@pytest.mark.parametrize("latency", [0, 1, 3])
def test_goal_latency_ring_matches_the_deque(latency):
    rng = np.random.default_rng(latency)
    init = np.full(18, 512.0)
    refs = [_Servos(SimConfig(command_latency_steps=latency)) for _ in range(N_WORLD)]
    for r in refs:
        r._st.goal[0] = init
    ring = wk.GoalLatencyRing(N_WORLD, latency, init)
    for _ in range(12):
        goal = rng.integers(300, 700, (N_WORLD, 18)).astype(float)
        written = rng.random(N_WORLD) < 0.8  # a robot may skip a write
        for w, r in enumerate(refs):
            if written[w]:
                r._write_goal_ticks(goal[w].astype(np.int64))
            r._activate_due_goals()
        active = ring.tick(goal, written)
        np.testing.assert_array_equal(active, np.array([r._goal for r in refs]))


def test_daq_filter_and_read_match_foot_force_daq():
    params = FootForceParams(noise_std_n=0.02, bias_std_n=0.05, range_n=40.0)
    daqs, twins = [], []
    for w in range(N_WORLD):
        daq = FootForceDAQ(params, DT)
        daq.reset(np.random.default_rng(100 + w), initial_n=np.full((6, 3), 0.1 * w))
        daqs.append(daq)
        twin = np.random.default_rng(100 + w)  # the same stream: bias first, then the noise
        twins.append((twin, twin.normal(0.0, params.bias_std_n, (6, 3)).reshape(18)))
    alpha = wk.daq_alpha(params.cutoff_hz, DT)
    filtered = np.array([d.filtered_n.reshape(18) for d in daqs])
    rng = np.random.default_rng(9)
    for _ in range(20):
        raw = rng.normal(0.0, 30.0, (N_WORLD, 6, 3))  # beyond the range at times: the clip
        noise = np.array([t.normal(0.0, params.noise_std_n, (6, 3)).reshape(18)
                          for t, _ in twins])
        for w, d in enumerate(daqs):
            d.sample(raw[w])
        filtered = wk.daq_sample(filtered, raw.reshape(N_WORLD, 18), alpha, noise)
        np.testing.assert_allclose(filtered, [d.filtered_n.reshape(18) for d in daqs],
                                   rtol=RTOL, atol=ATOL)
    bias = np.array([b for _, b in twins])
    np.testing.assert_allclose(wk.daq_read(filtered, bias, params.range_n),
                               [d.read().reshape(18) for d in daqs], rtol=RTOL, atol=ATOL)


def test_mujoco_warp_steps_the_robot_with_the_servo_kernels():
    """The loop of docs/gpu_path.md on the CPU device: per physics step gather -> servo_drive ->
    scatter -> mjw.step -> foot sensor frames -> DAQ, two worlds, against MujocoBackend."""
    mjw = pytest.importorskip("mujoco_warp", reason="mujoco-warp is not installed")
    import warp as wp

    from hexapod_gym.backends.mujoco_backend import MujocoBackend

    cfg = SimConfig().noiseless()
    b = MujocoBackend(cfg, seed=0)
    m, k, dev, nw = b.model, wk.kernels(), "cpu", 2
    with pytest.warns(UserWarning, match="MJ_MINMU"):  # the ground's own friction is 0 (product)
        mw = mjw.put_model(m)
    dw = mjw.put_data(m, b.data, nworld=nw, nconmax=32, njmax=128)

    def f8(a):
        return wp.array(np.ascontiguousarray(a, float), dtype=wp.float64, device=dev)

    def i4(a):
        return wp.array(np.ascontiguousarray(a, np.int32), dtype=wp.int32, device=dev)

    sign, off = geometry.servo_side_sign(), geometry.servo_offsets_rad()
    consts = [f8(sign), f8(off), f8(sign * geometry.TICKS_PER_RAD),
              f8(wk.servo_param_rows(cfg.actuator, b._dt, nw))]
    qadr, dofadr = i4(b._qadr), i4(b._dofs)
    sensor_adr = i4(b._foot_sensor.start + 3 * np.arange(6))  # the six foot contact sensors
    site_id = i4(b._foot_sites)
    goal = f8(np.tile(b._goal, (nw, 1)))
    setpoint = f8(np.tile(b._goal, (nw, 1)))
    q, qd, ticks, tau, forces, power, raw = (
        wp.zeros((nw, 18), dtype=wp.float64, device=dev) for _ in range(7))
    filtered = f8(np.tile(b._daq.filtered_n.reshape(18), (nw, 1)))
    alpha = f8(np.full(nw, wk.daq_alpha(cfg.foot_force.cutoff_hz, b._dt)))
    for _ in range(50):
        wp.launch(k.gather_joints, dim=(nw, 18), inputs=[dw.qpos, dw.qvel, qadr, dofadr, q, qd],
                  device=dev)
        wp.launch(k.servo_drive, dim=(nw, 18),
                  inputs=[q, qd, goal, setpoint, *consts, 0, 0, cfg.explicit_friction_speed_rad_s],
                  outputs=[ticks, tau, forces, power], device=dev)
        wp.launch(k.scatter_forces, dim=(nw, 18), inputs=[forces, dofadr, dw.qfrc_applied],
                  device=dev)
        mjw.step(mw, dw)
        wp.launch(k.foot_forces_sensor_frame, dim=(nw, 6),
                  inputs=[dw.sensordata, dw.site_xquat, sensor_adr, site_id, raw], device=dev)
        wp.launch(k.daq_sample, dim=(nw, 18), inputs=[raw, raw, 0, alpha, filtered], device=dev)
        b._physics_step()
    qpos = dw.qpos.numpy()
    np.testing.assert_array_equal(qpos[0], qpos[1])  # the worlds are independent and alike
    assert np.abs(qpos[0] - b.data.qpos).max() < 1e-5  # float32 physics vs float64 MuJoCo
    np.testing.assert_allclose(raw.numpy()[0], np.ravel(b._foot_forces_sensor_frame()),
                               atol=0.02)
    np.testing.assert_allclose(filtered.numpy()[0], b._daq.filtered_n.reshape(18), atol=0.02)
    assert b._daq.filtered_n[:, 2].sum() > 15.0  # the feet carry the robot: not a trivial zero
