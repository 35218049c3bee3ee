"""Warp kernels of the servo half and the foot force DAQ over ``(nworld, 18)`` arrays (float64).

The smoke test of the GPU mapping in ``docs/gpu_path.md``: the engine-independent servo side of
one physics step (:func:`hexapod_gym.core.servo.servo_drive`, the compiled CPU kernel: the
potentiometer ticks, the slewed setpoint, the AX-12A compliance-law torque of
:mod:`hexapod_gym.robot.ax12`, the joint torques with the implicit back-EMF and explicit gear
friction options, the mechanical power), the present-position sampling, the goal latency queue
as a fixed-size ring buffer, the OptoForce DAQ's first-order filter and read-out
(:class:`hexapod_gym.backends.sensors.FootForceDAQ`), and the glue to MuJoCo Warp's
``mjw.Data`` (gather q, qd from ``qpos``/``qvel``; scatter the torques into ``qfrc_applied``;
the foot contact sensors rotated into the sensor frames). Each kernel is one thread per robot
and servo (``dim=(nworld, 18)``) or per robot (``dim=nworld``) and branch-free in the sense of
``docs/gpu_path.md``: what differs between robots (parameters, step counters, whether a slot
of the latency ring holds a goal) is data, not control flow on the host.

Warp is imported on first use (:func:`kernels`), never at import time. Per-robot parameters
are one row of floats per world (:func:`servo_param_rows`), so domain randomisation of the
actuator is a different row, not a different kernel. The host wrappers (:func:`servo_drive`,
:func:`daq_sample`, ...) take and return numpy arrays, for tests and for the CPU device; on a
GPU the kernels are launched on device-resident arrays instead (``kernels().servo_drive``).

The operations are those of the numpy reference in the same order on the same operands, so on
the CPU device the results agree with it to the last bit or to a rounding (the fixed-order sum
of the power is not numpy's dot); ``tests/perf/test_gpu_mapping.py`` holds them to 1e-12
relative.
"""

# No `from __future__ import annotations`: Warp evaluates the kernels' annotations (the array
# types are local to kernels()).
import functools
import importlib.util
from collections.abc import Sequence
from types import SimpleNamespace

import numpy as np

from hexapod_gym.robot import ax12, geometry

#: Columns of a per-world servo parameter row (:func:`servo_param_rows`).
SERVO_PARAM_COLUMNS = (
    "margin", "punch", "ramp", "inv_slope", "stall", "damping", "coulomb", "load_ratio",
    "has_tc", "slew_coef", "has_speed", "slew_step",
)
N_SERVO_PARAMS = len(SERVO_PARAM_COLUMNS)
#: The Warp module all kernels are compiled into (one compile, one cache entry).
_MODULE = "hexapod_gym_gpu_warp_kernels"


def warp_available() -> bool:
    """Whether the ``warp`` package (``warp-lang``, extra ``gpu``) is importable."""
    return importlib.util.find_spec("warp") is not None


def servo_param_rows(params: ax12.AX12AParams | Sequence[ax12.AX12AParams], dt_s: float,
                     n_world: int | None = None) -> np.ndarray:
    """(nworld, N_SERVO_PARAMS) float64: one row per robot of the constants the physics step's
    torque law uses (:class:`~hexapod_gym.robot.ax12.ServoTorque`'s hoisted values and
    :func:`~hexapod_gym.robot.ax12.slew_setpoint`'s), for one :class:`AX12AParams` (repeated
    ``n_world`` times) or a sequence of them (one per robot: domain randomisation).

    The slew coefficient ``-expm1(-dt / tau)`` and step ``moving_speed x TICKS_PER_RAD x dt`` are
    computed here in numpy, exactly as slew_setpoint computes them (Warp has no expm1)."""
    plist = [params] * (n_world or 1) if isinstance(params, ax12.AX12AParams) else list(params)
    if any(p.backlash_ticks > 0 for p in plist):
        raise NotImplementedError("the Warp servo kernel has no gear backlash "
                                  "(AX12AParams.backlash_ticks > 0): hexapod_gym.core.servo has")
    rows = np.empty((len(plist), N_SERVO_PARAMS))
    for i, p in enumerate(plist):
        tc = p.setpoint_time_constant_s
        rows[i] = (
            float(p.compliance_margin_ticks), float(p.punch_duty), float(p.ramp_duty),
            float(p.inverse_slope), float(p.stall_torque_nm), float(p.speed_damping),
            float(p.coulomb_friction_nm), float(p.load_friction_ratio),
            1.0 if tc > 0 else 0.0,
            float(-np.expm1(-dt_s / tc)) if tc > 0 else 0.0,
            1.0 if p.moving_speed != 0 else 0.0,
            float(p.moving_speed_rad_s * ax12.TICKS_PER_RAD * dt_s) if p.moving_speed else 0.0,
        )
    return rows



@functools.lru_cache(maxsize=1)
def kernels() -> SimpleNamespace:
    """The Warp kernels (built and cached on the first call; imports warp)."""
    import warp as wp

    f8 = wp.float64
    a1 = wp.array(dtype=f8)
    a2 = wp.array2d(dtype=f8)
    a3 = wp.array3d(dtype=f8)
    i1 = wp.array(dtype=wp.int32)
    i2 = wp.array2d(dtype=wp.int32)
    center = float(geometry.CENTER_TICK)
    max_tick = float(geometry.MAX_TICK)
    n_servos = geometry.N_SERVOS

    @wp.kernel(enable_backward=False, module=_MODULE)
    def servo_drive(q: a2, qd: a2, goal: a2, setpoint: a2, sign: a1, offset: a1, sign_tpr: a1,
                    params: a2, explicit_friction: int, implicit_back_emf: int,
                    friction_speed: f8,
                    ticks_out: a2, tau_out: a2, forces_out: a2, power_out: a2):
        """hexapod_gym.core.servo.servo_drive for robot w, servo j; ``setpoint`` is updated in place
        (it holds the goal when the servo does not slew)."""
        w, j = wp.tid()
        # potentiometer ticks: rint((q - offset) * sign * TICKS_PER_RAD + CENTER_TICK)
        t = q[w, j] - offset[j]
        t = t * sign_tpr[j]
        t = t + f8(center)
        t = wp.rint(t)
        # slew_setpoint: first-order response and/or moving-speed limit, else the goal
        g = goal[w, j]
        s = setpoint[w, j]
        target = g
        if params[w, 8] != f8(0.0):
            target = s + (g - s) * params[w, 9]
        sp = target
        if params[w, 10] != f8(0.0):
            step = params[w, 11]
            sp = s + wp.clamp(target - s, -step, step)
        setpoint[w, j] = sp
        speed = sign[j] * qd[w, j]
        # ServoTorque: the compliance duty, then tau_stall * duty - damping * omega
        e = sp - t
        beyond = wp.abs(e) - params[w, 0]
        duty = beyond * params[w, 3]
        duty = wp.min(duty, f8(1.0))
        duty = duty * params[w, 2]
        duty = duty + params[w, 1]
        duty = wp.copysign(duty, e)
        duty = wp.where(beyond > f8(0.0), duty, f8(0.0))
        tau = duty * params[w, 4]
        tmp = speed * params[w, 5]
        tau = tau - tmp
        power_out[w, j] = wp.abs(tau) * wp.abs(speed)
        force = sign[j] * tau
        if implicit_back_emf != 0:
            force = force + params[w, 5] * qd[w, j]
        if explicit_friction != 0:
            f_c = params[w, 6]
            if params[w, 7] > f8(0.0):
                f_c = f_c + params[w, 7] * wp.abs(tau)
            force = force - f_c * wp.clamp(qd[w, j] / friction_speed, f8(-1.0), f8(1.0))
        ticks_out[w, j] = t
        tau_out[w, j] = tau
        forces_out[w, j] = force

    @wp.kernel(enable_backward=False, module=_MODULE)
    def energy_accumulate(power: a2, dt: f8, energy: a1):
        """energy[w] += dt * sum_j power[w, j]: a reduction over the robot's servos in a fixed
        order (one thread per robot, no atomics: deterministic)."""
        w = wp.tid()
        acc = f8(0.0)
        for j in range(n_servos):
            acc = acc + power[w, j]
        energy[w] = energy[w] + dt * acc

    @wp.kernel(enable_backward=False, module=_MODULE)
    def present_sample(ticks: a2, step_count: i1, every: int, present: i2):
        """After a physics step (step_count already incremented): the present positions of the
        robots whose count is a multiple of ``every`` become clip(ticks, 0, 1023); the others
        hold theirs (a mask, not a host branch: the robots' counters differ after resets)."""
        w, j = wp.tid()
        if step_count[w] % every == 0:
            present[w, j] = wp.int32(wp.clamp(ticks[w, j], f8(0.0), f8(max_tick)))

    @wp.kernel(enable_backward=False, module=_MODULE)
    def goal_latency(goal_in: a2, written: i1, ring: a3, ring_valid: i2, latency: int,
                     control_step: i1, active_goal: a2):
        """SimulatedServos' goal latency for robot w at one control tick, as a ring of
        ``latency`` slots: read the goal written ``latency`` ticks ago (if one was), then store
        this tick's goal (if ``written[w]``) in the same slot; latency 0 activates it at once.
        One thread per robot (the slot's valid flag is shared by its 18 servos)."""
        w = wp.tid()
        if latency == 0:
            if written[w] != 0:
                for j in range(n_servos):
                    active_goal[w, j] = goal_in[w, j]
        else:
            slot = control_step[w] % latency
            if ring_valid[w, slot] != 0:
                for j in range(n_servos):
                    active_goal[w, j] = ring[w, slot, j]
            if written[w] != 0:
                for j in range(n_servos):
                    ring[w, slot, j] = goal_in[w, j]
                ring_valid[w, slot] = 1
            else:
                ring_valid[w, slot] = 0
        control_step[w] = control_step[w] + 1

    @wp.kernel(enable_backward=False, module=_MODULE)
    def daq_sample(raw: a2, noise: a2, use_noise: int, alpha: a1, filtered: a2):
        """FootForceDAQ.sample: filtered += alpha (raw + noise - filtered), per robot and axis
        (the (6, 3) forces flattened to 18)."""
        w, k = wp.tid()
        x = raw[w, k]
        if use_noise != 0:
            x = x + noise[w, k]
        tmp = x - filtered[w, k]
        tmp = tmp * alpha[w]
        filtered[w, k] = filtered[w, k] + tmp

    @wp.kernel(enable_backward=False, module=_MODULE)
    def daq_read(filtered: a2, bias: a2, range_n: a1, out: a2):
        """FootForceDAQ.read: clip(filtered + bias, -range, range)."""
        w, k = wp.tid()
        r = range_n[w]
        out[w, k] = wp.min(wp.max(filtered[w, k] + bias[w, k], -r), r)

    @wp.kernel(enable_backward=False, module=_MODULE)
    def gather_joints(qpos: wp.array2d(dtype=wp.float32), qvel: wp.array2d(dtype=wp.float32),
                      qadr: i1, dofadr: i1, q: a2, qd: a2):
        """q, qd (nworld, 18) float64 from MuJoCo Warp's qpos (nworld, nq), qvel (nworld, nv)."""
        w, j = wp.tid()
        q[w, j] = f8(qpos[w, qadr[j]])
        qd[w, j] = f8(qvel[w, dofadr[j]])

    @wp.kernel(enable_backward=False, module=_MODULE)
    def scatter_forces(forces: a2, dofadr: i1, qfrc_applied: wp.array2d(dtype=wp.float32)):
        """The joint torques into MuJoCo Warp's qfrc_applied (nworld, nv) at the servo dofs."""
        w, j = wp.tid()
        qfrc_applied[w, dofadr[j]] = wp.float32(forces[w, j])

    @wp.kernel(enable_backward=False, module=_MODULE)
    def foot_forces_sensor_frame(sensordata: wp.array2d(dtype=wp.float32),
                                 site_xquat: wp.array2d(dtype=wp.quatf), sensor_adr: i1,
                                 site_id: i1, out: a2):
        """MujocoBackend._foot_forces_sensor_frame for robot w, leg l: minus the foot contact
        sensor's net force (world frame) rotated into the foot's sensor frame, R^T (-s), with R
        the site's world-from-sensor rotation (MuJoCo's wxyz quaternion in a wp.quat)."""
        w, leg = wp.tid()
        a = sensor_adr[leg]
        sx = f8(sensordata[w, a])
        sy = f8(sensordata[w, a + 1])
        sz = f8(sensordata[w, a + 2])
        qf = site_xquat[w, site_id[leg]]
        qw = f8(qf[0])
        qx = f8(qf[1])
        qy = f8(qf[2])
        qz = f8(qf[3])
        # rows of R (world from sensor), as mju_quat2Mat
        r00 = qw * qw + qx * qx - qy * qy - qz * qz
        r01 = f8(2.0) * (qx * qy - qw * qz)
        r02 = f8(2.0) * (qx * qz + qw * qy)
        r10 = f8(2.0) * (qx * qy + qw * qz)
        r11 = qw * qw - qx * qx + qy * qy - qz * qz
        r12 = f8(2.0) * (qy * qz - qw * qx)
        r20 = f8(2.0) * (qx * qz - qw * qy)
        r21 = f8(2.0) * (qy * qz + qw * qx)
        r22 = qw * qw - qx * qx - qy * qy + qz * qz
        out[w, 3 * leg + 0] = -(r00 * sx + r10 * sy + r20 * sz)
        out[w, 3 * leg + 1] = -(r01 * sx + r11 * sy + r21 * sz)
        out[w, 3 * leg + 2] = -(r02 * sx + r12 * sy + r22 * sz)

    return SimpleNamespace(
        wp=wp, servo_drive=servo_drive, energy_accumulate=energy_accumulate,
        present_sample=present_sample, goal_latency=goal_latency, daq_sample=daq_sample,
        daq_read=daq_read, gather_joints=gather_joints, scatter_forces=scatter_forces,
        foot_forces_sensor_frame=foot_forces_sensor_frame,
    )


# ------------------------------------------------------------------ host wrappers (numpy io)
def _f8(wp, x, device):
    return wp.array(np.ascontiguousarray(x, dtype=np.float64), dtype=wp.float64, device=device)


def _i4(wp, x, device):
    return wp.array(np.ascontiguousarray(x, dtype=np.int32), dtype=wp.int32, device=device)


def servo_drive(q: np.ndarray, qd: np.ndarray, goal: np.ndarray, setpoint: np.ndarray,
                param_rows: np.ndarray, *, dt_s: float, energy_j: np.ndarray | None = None,
                explicit_friction: bool = False, implicit_back_emf: bool = False,
                friction_speed_rad_s: float = 0.15, device: str = "cpu") -> dict[str, np.ndarray]:
    """One physics step's servo side for N robots: q, qd, goal, setpoint (N, 18) float64,
    ``param_rows`` from :func:`servo_param_rows`. Returns numpy ``ticks``, ``tau_ticks``,
    ``forces``, ``setpoint`` (the new one) and ``energy_j`` (N,) (``energy_j`` + dt x power)."""
    k = kernels()
    wp = k.wp
    n = int(np.shape(q)[0])
    sign = geometry.servo_side_sign().astype(float)
    offset = geometry.servo_offsets_rad().astype(float)
    sign_tpr = sign * geometry.TICKS_PER_RAD
    arrs = [_f8(wp, a, device) for a in (q, qd, goal, setpoint)]
    consts = [_f8(wp, a, device) for a in (sign, offset, sign_tpr, param_rows)]
    outs = [wp.zeros((n, geometry.N_SERVOS), dtype=wp.float64, device=device) for _ in range(4)]
    wp.launch(k.servo_drive, dim=(n, geometry.N_SERVOS),
              inputs=[*arrs, *consts, int(explicit_friction), int(implicit_back_emf),
                      float(friction_speed_rad_s)],
              outputs=outs, device=device)
    energy = _f8(wp, np.zeros(n) if energy_j is None else energy_j, device)
    wp.launch(k.energy_accumulate, dim=n, inputs=[outs[3], float(dt_s), energy], device=device)
    ticks, tau, forces, _ = (o.numpy() for o in outs)
    return {"ticks": ticks, "tau_ticks": tau, "forces": forces, "setpoint": arrs[3].numpy(),
            "energy_j": energy.numpy()}


class GoalLatencyRing:
    """The goal latency queue of N robots as a fixed-size ring on a Warp device: ``latency``
    slots of (N, 18) goals and a valid flag per slot (``docs/gpu_path.md``). :meth:`tick` is
    one control tick: this tick's goals (rows with ``written``) go in, the goals written
    ``latency`` ticks ago come out as the active ones."""

    def __init__(self, n_world: int, latency: int, initial_goal: np.ndarray,
                 device: str = "cpu") -> None:
        k = kernels()
        wp = self._wp = k.wp
        self._k = k
        self.n_world, self.latency, self.device = int(n_world), int(latency), device
        slots = max(self.latency, 1)
        self.ring = wp.zeros((n_world, slots, geometry.N_SERVOS), dtype=wp.float64, device=device)
        self.ring_valid = wp.zeros((n_world, slots), dtype=wp.int32, device=device)
        self.control_step = wp.zeros(n_world, dtype=wp.int32, device=device)
        init = np.broadcast_to(np.asarray(initial_goal, float), (n_world, geometry.N_SERVOS))
        self.active = _f8(wp, init, device)

    def tick(self, goal: np.ndarray, written: np.ndarray | None = None) -> np.ndarray:
        """(N, 18) goals written this tick (rows where ``written``, default all) -> the (N, 18)
        active goals after the tick's activation."""
        wp = self._wp
        wr = np.ones(self.n_world, np.int32) if written is None else np.asarray(written, np.int32)
        wp.launch(self._k.goal_latency, dim=self.n_world,
                  inputs=[_f8(wp, goal, self.device), _i4(wp, wr, self.device), self.ring,
                          self.ring_valid, self.latency, self.control_step, self.active],
                  device=self.device)
        return self.active.numpy()


def present_sample(ticks: np.ndarray, step_count: np.ndarray, every: int, present: np.ndarray,
                   device: str = "cpu") -> np.ndarray:
    """The (N, 18) int present positions after a physics step (see the kernel)."""
    k = kernels()
    wp = k.wp
    out = _i4(k.wp, present, device)
    wp.launch(k.present_sample, dim=np.shape(ticks),
              inputs=[_f8(wp, ticks, device), _i4(wp, step_count, device), int(every), out],
              device=device)
    return out.numpy().astype(np.int64)


def daq_alpha(cutoff_hz: float, sample_period_s: float) -> float:
    """FootForceDAQ's filter coefficient 1 - exp(-2 pi f_c dt) (numpy, as the DAQ computes it)."""
    return float(1.0 - np.exp(-2.0 * np.pi * cutoff_hz * sample_period_s))


def daq_sample(filtered: np.ndarray, raw: np.ndarray, alpha: np.ndarray | float,
               noise: np.ndarray | None = None, device: str = "cpu") -> np.ndarray:
    """One DAQ sample of N robots: filtered (N, 18) [N] and raw (N, 18) (the (6, 3) forces
    flattened), optional noise (N, 18) -> the new filtered (N, 18)."""
    k = kernels()
    wp = k.wp
    n = int(np.shape(raw)[0])
    alpha = np.broadcast_to(np.asarray(alpha, float), (n,))
    out = _f8(wp, filtered, device)
    wp.launch(k.daq_sample, dim=np.shape(raw),
              inputs=[_f8(wp, raw, device), _f8(wp, raw if noise is None else noise, device),
                      int(noise is not None), _f8(wp, alpha, device), out], device=device)
    return out.numpy()


def daq_read(filtered: np.ndarray, bias: np.ndarray, range_n: np.ndarray | float,
             device: str = "cpu") -> np.ndarray:
    """The DAQ output of N robots: clip(filtered + bias, -range, range), (N, 18)."""
    k = kernels()
    wp = k.wp
    n = int(np.shape(filtered)[0])
    rng = np.broadcast_to(np.asarray(range_n, float), (n,))
    out = wp.zeros(np.shape(filtered), dtype=wp.float64, device=device)
    wp.launch(k.daq_read, dim=np.shape(filtered),
              inputs=[_f8(wp, filtered, device), _f8(wp, bias, device), _f8(wp, rng, device),
                      out], device=device)
    return out.numpy()


__all__ = [
    "N_SERVO_PARAMS", "SERVO_PARAM_COLUMNS", "GoalLatencyRing", "daq_alpha", "daq_read",
    "daq_sample", "kernels", "present_sample", "servo_drive", "servo_param_rows",
    "warp_available",
]
