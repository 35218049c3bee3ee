"""Does the standing controller hold still on hexapod_ros' own loop? Plant hypotheses side by side.

On the real robot the standing force controllers ran inside hexapod_ros' main loop, blocked
while the servo driver interpolated one tick per write (§6.1.4.2,
:mod:`hexapod_gym.control.hexapod_ros_loop`), and stood still at "considerably faster than
50 Hz". In the simulator the same loop with the AX-12A model's defaults falls into a limit
cycle: the tripod see-saw mode's stiffness (:mod:`hexapod_gym.tools.servo_sensitivity`) gives
the force loop a gain K_P k well above 1 (the figures: docs/results.md, "Reproducing the
dissertation"), and once an
iteration's moves exceed a tick the loop slows, the DAQ filter settles within the longer
iteration and the loop gain rises further. This tool runs that loop for each plant hypothesis:

* ``default``: the AX-12A model as it ships;
* ``slope128``: four times softer servos (compliance slope 128);
* ``latency20ms``: a 20 ms command latency (SimConfig.command_latency_steps);
* ``friction0.3``: gear friction growing with the motor torque (AX12AParams.load_friction_ratio;
  0.3 is an illustrative value - the BAM models found such friction in Dynamixel MX servos,
  nobody has published one for the AX-12A);
* ``lag20ms`` / ``lag50ms``: a first-order servo response to new goals
  (AX12AParams.setpoint_time_constant_s; values within the 17-50 ms command-to-motion latency
  platform.md reports).

Two runs per hypothesis: ``still`` starts at the measured pose (h_d = the estimated height,
f_s = the measured force sum, noiseless: no initial error at all); ``step`` is the default
robot with noise taking a +1 cm height step at 2 s.

    python -m hexapod_gym.tools.standing_loop [--seconds 6] [--only default lag20ms]
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.config import ForceLoopCalibration, SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control import PostureController
from hexapod_gym.control.hexapod_ros_loop import run_hexapod_ros_loop
from hexapod_gym.control.params import params_for, replace_nested
from hexapod_gym.control.posture import PostureEstimator
from hexapod_gym.episode.experiments import HEXAPOD_ROS_WRITE_PERIOD_S, calibrated_params
from hexapod_gym.robot.ax12 import AX12AParams

#: Plant hypotheses: name -> (AX12AParams changes, SimConfig changes).
HYPOTHESES: dict[str, tuple[dict[str, Any], dict[str, Any]]] = {
    "default": ({}, {}),
    "slope128": ({"compliance_slope_ticks": 128.0}, {}),
    "latency20ms": ({}, {"command_latency_steps": 10}),
    "friction0.3": ({"load_friction_ratio": 0.3}, {}),
    "lag20ms": ({"setpoint_time_constant_s": 0.02}, {}),
    "lag50ms": ({"setpoint_time_constant_s": 0.05}, {}),
}
#: Height step of the ``step`` run [m] and when it comes [s].
STEP_M, STEP_AT_S = 0.01, 2.0


def hypothesis_config(name: str, noiseless: bool) -> SimConfig:
    """The SimConfig of hypothesis ``name`` at the hexapod_ros write period."""
    if name not in HYPOTHESES:
        raise ValueError(f"unknown hypothesis {name!r}; choose from {', '.join(HYPOTHESES)}")
    actuator_kw, sim_kw = HYPOTHESES[name]
    cfg = SimConfig(control_period_s=HEXAPOD_ROS_WRITE_PERIOD_S,
                    actuator=AX12AParams(**actuator_kw), **sim_kw)
    return cfg.noiseless() if noiseless else cfg


def run(name: str, kind: str = "still", seconds: float = 6.0, seed: int = 0,
        kp_scale: float = 1.0, calibrated: bool = False) -> dict[str, float]:
    """Compensated standing on flat ground on the hexapod_ros loop under hypothesis ``name``.

    kind: "still" (noiseless, setpoints = the measured pose) or "step" (noise, +1 cm height
    step at 2 s). Returns, over the second half: ``max_tilt_deg`` (largest |roll| or |pitch|),
    ``max_delta_z_mm`` (largest leg adjustment), the main-loop period median and maximum [ms],
    and ``height_error_mm`` (mean estimate - h_d). ``kp_scale`` multiplies the standing K_P
    (Table 6.2) - a diagnostic of the loop gain K_P k, not a retuning. The gains are Table
    6.2's own (the question: the dissertation's loop on our servos), or with ``calibrated`` the
    simulator's force-loop calibration (``SimConfig.force_loop``) as every simulated run has it.
    """
    if not (np.isfinite(kp_scale) and kp_scale > 0):
        raise ValueError(f"kp_scale must be finite and > 0, got {kp_scale}")
    if kind not in ("still", "step"):
        raise ValueError(f"kind must be 'still' or 'step', got {kind!r}")
    if not (np.isfinite(seconds) and seconds > STEP_AT_S):
        raise ValueError(f"seconds must be finite and > {STEP_AT_S}, got {seconds}")
    cfg = hypothesis_config(name, noiseless=kind == "still")
    if not calibrated:
        cfg = dataclasses.replace(cfg, force_loop=ForceLoopCalibration())
    backend = SimBackend(cfg, seed=seed)
    base = params_for(calibrated_params("standing", cfg))
    params = replace_nested(base, servo__interpolation_ticks_per_s=None,
                            leg__k_p=base.leg.k_p * kp_scale)
    if kind == "still":
        est = PostureEstimator(params.posture).update(
            backend.read_present_ticks(), backend.read_imu().quaternion_wxyz,
            backend.read_foot_forces_n())
        params = replace_nested(params, setpoints__height_m=est.height_m,
                                vmc__static_force_n=float(est.foot_force_z_n.sum()))
    nominal = params.setpoints.height_m
    ctrl = PostureController(params, "compensated", backend.control_period_s)
    rows: list[tuple[float, float, float, float, float]] = []

    def before(c: PostureController) -> None:
        if kind == "step":
            c.set_setpoints(height_m=nominal + (STEP_M if c.time_s >= STEP_AT_S else 0.0))

    def on(c: PostureController, d: Any) -> None:
        rows.append((c.time_s, d.posture.roll_rad, d.posture.pitch_rad,
                     float(np.abs(d.delta_z_m).max()), d.posture.height_m - d.setpoints.height_m))

    try:
        periods = np.array(run_hexapod_ros_loop(ctrl, backend, seconds, before_iteration=before,
                                                on_iteration=on))
    finally:
        backend.close()
    a = np.array(rows)
    late = a[:, 0] >= seconds / 2
    return {
        "max_tilt_deg": float(np.degrees(np.abs(a[late, 1:3]).max())),
        "max_delta_z_mm": float(1e3 * a[late, 3].max()),
        "period_median_ms": float(1e3 * np.median(periods[late])),
        "period_max_ms": float(1e3 * periods[late].max()),
        "height_error_mm": float(1e3 * a[late, 4].mean()),
    }


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--only", nargs="+", default=list(HYPOTHESES), metavar="NAME",
                    help=f"hypotheses to run (default all: {', '.join(HYPOTHESES)})")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kp-scale", type=float, default=1.0,
                    help="multiply the standing K_P (diagnostic of the loop gain; default 1)")
    args = ap.parse_args(argv)
    if not (np.isfinite(args.kp_scale) and args.kp_scale > 0):
        ap.error(f"--kp-scale must be finite and > 0, got {args.kp_scale}")
    for name in args.only:
        if name not in HYPOTHESES:
            ap.error(f"unknown hypothesis {name!r}; choose from {', '.join(HYPOTHESES)}")
    print(f"hexapod_ros loop, compensated standing, flat ground, {args.seconds:g} s, "
          f"K_P x {args.kp_scale:g}; second half:")
    rows = []
    for name in args.only:
        for kind in ("still", "step"):
            m = run(name, kind, args.seconds, args.seed, args.kp_scale)
            rows.append([name, kind, f"{m['max_tilt_deg']:.2f}", f"{m['max_delta_z_mm']:.1f}",
                         f"{m['period_median_ms']:.0f} / {m['period_max_ms']:.0f}",
                         f"{m['height_error_mm']:+.2f}"])
    print(markdown_table(["hypothesis", "run", "max tilt [deg]", "max |Δz| [mm]",
                          "loop period median / max [ms]", "height error [mm]"], rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
