"""Why the standing height controller misses low setpoints: the foot-sensor force sum.

The height law has no integral term (eq 6.14-6.15): in steady state the six force setpoints
sum to F_VMC = K_z (h_d - h) + f_s, and the leg force controllers (PI, eq 6.37) drive the
*measured* sensor-z forces onto them. So the steady-state height error is

    h - h_d = (f_s - sum_i f_z,i) / K_z                              (from eq 6.14)

and every newton the sensors miss of the weight costs 1/K_z = 0.67 mm (standing, K_z = 1500 N/m).
The sensors miss force in two ways (§6.3.1.1 names the first): a sensor axis that is not
vertical reads f_vertical cos(tilt), and the horizontal (leg-against-leg) forces that foot
friction locks in project onto a tilted axis - with either sign: where they add, the sensors
read more than the weight ("lost to horizontal forces" is then negative; the measured budget:
docs/results.md, "Reproducing the dissertation"). With friction and the 100 Hz loop's tripod chatter the time means do not sit
on the static law above; the frictionless reference does. This tool holds the compensated standing robot at
one height setpoint and splits the measured sum into those parts, for each servo-loop period,
foot friction and compliance slope asked for:

    python -m hexapod_gym.scenarios.force_budget [--height-m 0.078] [--periods 0.01 0.004 0.002]
        [--frictions 1.0 0.0] [--slopes 32] [--pre-s 3] [--hold-s 5]

Friction is the foot's coefficient (PyBullet multiplies it with the ground's 0.8); 0 is a
frictionless reference with no locked-in horizontal force. Columns are means over the last
second of the hold.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from typing import Any

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control import PostureController
from hexapod_gym.control.params import params_for
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.experiments import calibrated_params
from hexapod_gym.robot.ax12 import AX12AParams

#: Force below which a foot counts as unloaded (the contact threshold of §7.2.1) [N].
UNLOADED_N = 0.5


def hold_height(
    height_m: float = 0.078,
    control_period_s: float = 0.01,
    foot_friction: float = 1.0,
    compliance_slope_ticks: float = 32.0,
    pre_s: float = 3.0,
    hold_s: float = 5.0,
    window_s: float = 1.0,
    seed: int = 0,
) -> dict[str, float]:
    """Stand ``pre_s`` at the nominal height, step h_d to ``height_m``, hold ``hold_s``.

    Returns means over the last ``window_s`` [s]: ``error_mm`` (true height of {B} above the
    floor - h_d; the scenarios' ground truth measures to the tibia tips instead),
    ``est_error_mm`` (the controller's estimate - h_d), ``predicted_error_mm`` ((f_s - sensor
    sum) / K_z, eq 6.14), ``sensor_sum_n`` (sum of sensor-z readings the controller used),
    ``vertical_sum_n`` (true vertical load on the feet), ``tilt_loss_n`` (vertical load the
    tilted axes miss), ``horizontal_loss_n`` (what the horizontal forces take off the axes),
    ``horizontal_per_foot_n`` (mean magnitude), ``tilt_max_deg`` (largest sensor-axis tilt),
    ``unloaded_pct`` (foot samples < 0.5 N: force-loop chatter) and ``force_std_n``.
    Raises ValueError for a non-finite or non-positive argument.
    """
    for name, v in (("height_m", height_m), ("control_period_s", control_period_s),
                    ("compliance_slope_ticks", compliance_slope_ticks), ("pre_s", pre_s),
                    ("hold_s", hold_s), ("window_s", window_s)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be finite and > 0, got {v}")
    if not (math.isfinite(foot_friction) and foot_friction >= 0):
        raise ValueError(f"foot_friction must be finite and >= 0, got {foot_friction}")
    if window_s > hold_s:
        raise ValueError(f"window_s ({window_s}) longer than hold_s ({hold_s})")
    cfg = dataclasses.replace(
        SimConfig(control_period_s=control_period_s, foot_friction=foot_friction),
        actuator=AX12AParams(compliance_slope_ticks=compliance_slope_ticks))
    params = calibrated_params(params_for("standing"), cfg)
    nominal = params.setpoints.height_m
    backend = SimBackend(cfg, seed=seed)
    ctrl = PostureController(params, "compensated", backend.control_period_s)
    dt = backend.control_period_s
    n_pre, n_hold = round(pre_s / dt), round(hold_s / dt)
    n_window = max(1, round(window_s / dt))
    rows: list[list[float]] = []
    world_z: list[np.ndarray] = []
    try:
        episode = Episode(backend, ctrl)
        episode.begin()
        for i in range(n_pre + n_hold):
            ctrl.set_setpoints(height_m=nominal if i < n_pre else height_m)
            episode.step()
            if i >= n_pre + n_hold - n_window:
                diag = ctrl.diagnostics
                assert diag is not None
                pos, _ = backend.true_base_pose()
                f_world = backend.true_foot_forces_world_n()
                axes = backend.true_sensor_axes_world()
                along = np.einsum("ij,ij->i", f_world, axes)
                vertical_part = f_world[:, 2] * axes[:, 2]
                rows.append([
                    pos[2] - backend.terrain.height_at(pos[0], pos[1]) - height_m,
                    diag.posture.height_m - height_m,
                    float(np.sum(diag.posture.foot_force_z_n)),
                    float(f_world[:, 2].sum()),
                    float(np.sum(f_world[:, 2] - vertical_part)),
                    float(np.sum(vertical_part - along)),
                    float(np.hypot(f_world[:, 0], f_world[:, 1]).mean()),
                    float(np.degrees(np.arccos(np.clip(axes[:, 2], -1.0, 1.0))).max()),
                ])
                world_z.append(f_world[:, 2])
    finally:
        backend.close()
    m = np.array(rows).mean(axis=0)
    fz = np.array(world_z)
    k_z = params.vmc.height.stiffness
    f_s = params.vmc.static_force_n
    return {
        "error_mm": 1e3 * m[0],
        "est_error_mm": 1e3 * m[1],
        "predicted_error_mm": 1e3 * (f_s - m[2]) / k_z,
        "sensor_sum_n": m[2],
        "vertical_sum_n": m[3],
        "tilt_loss_n": m[4],
        "horizontal_loss_n": m[5],
        "horizontal_per_foot_n": m[6],
        "tilt_max_deg": m[7],
        "unloaded_pct": 100.0 * float(np.mean(fz < UNLOADED_N)),
        "force_std_n": float(fz.std(axis=0).mean()),
    }


HEADER = ("loop period [ms]", "foot friction", "slope [ticks]", "height above floor - h_d [mm]",
          "estimate - h_d [mm]", "(f_s - sensor sum)/K_z [mm]", "sensor sum [N]",
          "vertical load [N]", "lost to tilt [N]", "lost to horizontal forces [N]",
          "horizontal force per foot [N]", "max axis tilt [deg]", "foot samples < 0.5 N [%]",
          "raw force std [N]")


def table_row(period_s: float, friction: float, slope: float, m: dict[str, Any]) -> list[str]:
    """One row of the :data:`HEADER` table (formatted cells)."""
    return [f"{1e3 * period_s:g}", f"{friction:g}", f"{slope:g}", f"{m['error_mm']:+.2f}",
            f"{m['est_error_mm']:+.2f}", f"{m['predicted_error_mm']:+.2f}",
            f"{m['sensor_sum_n']:.2f}", f"{m['vertical_sum_n']:.2f}", f"{m['tilt_loss_n']:.2f}",
            f"{m['horizontal_loss_n']:.2f}", f"{m['horizontal_per_foot_n']:.2f}",
            f"{m['tilt_max_deg']:.1f}", f"{m['unloaded_pct']:.0f}", f"{m['force_std_n']:.2f}"]


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--height-m", type=float, default=0.078,
                    help="height setpoint held [m] (default 0.078, the lowest of §6.2.1)")
    ap.add_argument("--periods", type=float, nargs="+", default=[0.01, 0.004, 0.002],
                    help="servo-loop periods [s] (multiples of the 2 ms physics step)")
    ap.add_argument("--frictions", type=float, nargs="+", default=[1.0, 0.0],
                    help="foot friction coefficients (x the ground's 0.8)")
    ap.add_argument("--slopes", type=float, nargs="+", default=[32.0],
                    help="AX-12A compliance slopes [ticks]")
    ap.add_argument("--pre-s", type=float, default=3.0)
    ap.add_argument("--hold-s", type=float, default=5.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(f"h_d = {args.height_m * 1e3:.0f} mm after {args.pre_s:g} s at 123 mm, held "
          f"{args.hold_s:g} s; means over the last 1 s")
    rows = []
    for slope in args.slopes:
        for friction in args.frictions:
            for period in args.periods:
                print(f"running period {1e3 * period:g} ms, friction {friction:g}, slope "
                      f"{slope:g} ...", file=sys.stderr, flush=True)
                try:
                    m = hold_height(args.height_m, period, friction, slope, args.pre_s,
                                    args.hold_s, seed=args.seed)
                except ValueError as e:
                    ap.error(str(e))
                rows.append(table_row(period, friction, slope, m))
    print(markdown_table(HEADER, rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
