"""How the AX-12A compliance slope changes the classical standing controller (plant sensitivity).

Stands the robot on flat ground with the standing posture controller for ``--seconds`` and
reports, over the second half, the raw (unfiltered, world-frame) foot-force spread, the share
of samples in which a foot carries < 0.5 N (chatter lifting it), the body height and tilt - for
each compliance slope given. It also measures, without the controller, the stiffness of the
tripod see-saw mode (one tripod's feet commanded down, the other's up): the plant gain k of the
standing force loop, whose per-iteration loop gain is K_P k (Table 6.2: K_P = 5e-3 m/N) times
the DAQ filter's per-iteration gain. The loop oscillates at its own rate once that product
passes ~1, which is what the 100 Hz loop's chatter and the hexapod_ros loop's limit cycle are.

    python -m hexapod_gym.tools.servo_sensitivity [--slopes 32 64 128] [--seconds 4]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from hexapod_gym._tables import markdown_table
from hexapod_gym.backends.config import ForceLoopCalibration, SimConfig
from hexapod_gym.backends.sim import SimBackend
from hexapod_gym.control import PostureController
from hexapod_gym.control.params import params_for
from hexapod_gym.control.posture import roll_pitch_from_quaternion
from hexapod_gym.episode.core import Episode
from hexapod_gym.episode.experiments import calibrated_params
from hexapod_gym.robot import geometry
from hexapod_gym.robot.ax12 import AX12AParams
from hexapod_gym.robot.kinematics import goal_ticks_for_feet


def stand(compliance_slope_ticks: float, seconds: float, seed: int = 0,
          calibrated: bool = False) -> dict[str, float]:
    """Metrics of ``seconds`` of compensated standing with every servo at
    ``compliance_slope_ticks``: with Table 6.2's own gains (the question of this study: the
    dissertation's loop on our servos), or with ``calibrated`` the simulator's force-loop
    calibration (``SimConfig.force_loop``) as every simulated run has it."""
    cfg = dataclasses.replace(SimConfig(), actuator=AX12AParams(compliance_slope_ticks=compliance_slope_ticks))
    if not calibrated:
        cfg = dataclasses.replace(cfg, force_loop=ForceLoopCalibration())
    backend = SimBackend(cfg, seed=seed)
    ctrl = PostureController(calibrated_params("standing", cfg), "compensated",
                             cfg.control_period_s)
    steps = round(seconds / cfg.control_period_s)
    forces, heights, tilts = [], [], []
    try:
        episode = Episode(backend, ctrl)
        episode.begin()
        for i in range(steps):
            episode.step()
            if i >= steps // 2:
                pos, quat = backend.true_base_pose()
                forces.append(backend.true_foot_forces_world_n()[:, 2])
                heights.append(pos[2])
                tilts.append(np.degrees(roll_pitch_from_quaternion(quat)))
    finally:
        backend.close()
    f = np.array(forces)
    return {
        "force_std_n": float(f.std(axis=0).mean()),
        "unloaded_pct": float(100 * np.mean(f < 0.5)),
        "height_mm": float(1e3 * np.mean(heights)),
        "max_tilt_deg": float(np.abs(np.array(tilts)).max()),
    }


def tripod_stiffness_n_per_m(compliance_slope_ticks: float, delta_z_m: float = 0.002,
                             hold_s: float = 1.5, seed: int = 0) -> float:
    """Stiffness of the tripod see-saw mode [N/m] at compliance slope ``compliance_slope_ticks``.

    Noiseless standing pose; the feet of tripod A (RR, RF, LM) are commanded ``delta_z_m``
    down and those of tripod B up, then the opposite; the mean change of the vertical foot
    forces over the last third of each ``hold_s`` hold, per metre commanded.
    """
    if not (0 < delta_z_m <= 0.01):
        raise ValueError(f"delta_z_m must be in (0, 0.01] m, got {delta_z_m}")
    cfg = dataclasses.replace(SimConfig().noiseless(),
                              actuator=AX12AParams(compliance_slope_ticks=compliance_slope_ticks))
    backend = SimBackend(cfg, seed=seed)
    sign = np.where(np.isin(np.arange(geometry.N_LEGS), geometry.TRIPOD_A), 1.0, -1.0)
    steps = round(hold_s / cfg.control_period_s)
    mean_fz = []
    try:
        for direction in (1.0, -1.0):
            feet = geometry.initial_foot_positions_body()
            feet[:, 2] -= direction * delta_z_m * sign
            goal = goal_ticks_for_feet(feet)
            fz = []
            for i in range(steps):
                backend.write_goal_ticks(goal)
                backend.step()
                if i >= 2 * steps // 3:
                    fz.append(backend.true_foot_forces_world_n()[:, 2])
            mean_fz.append(np.mean(fz, axis=0))
    finally:
        backend.close()
    delta_f = (mean_fz[0] - mean_fz[1]) / 2.0
    return float(np.mean(np.abs(delta_f)) / delta_z_m)


def main(argv: list[str] | None = None) -> int:
    from hexapod_gym._log import show_progress

    show_progress()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slopes", type=float, nargs="+", default=[32.0, 64.0, 128.0])
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args(argv)
    k_p = params_for("standing").leg.k_p
    rows = []
    for slope in args.slopes:
        m = stand(slope, args.seconds)
        k = tripod_stiffness_n_per_m(slope)
        rows.append([f"{slope:g}", f"{m['force_std_n']:.2f}", f"{m['unloaded_pct']:.0f}",
                     f"{m['height_mm']:.1f}", f"{m['max_tilt_deg']:.2f}", f"{k:.0f}",
                     f"{k_p * k:.1f}"])
    print(markdown_table(["compliance slope [ticks]", "raw foot force std [N]",
                          "foot samples < 0.5 N [%]", "height [mm]", "max tilt [deg]",
                          "tripod-mode stiffness k [N/m]", "K_P k [-]"], rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
