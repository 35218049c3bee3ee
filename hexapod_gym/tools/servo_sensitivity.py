"""How the AX-12A compliance slope changes the classical standing controller (plant sensitivity).

Stands the robot on flat ground with the standing posture controller for ``--seconds`` and
reports, over the second half, the raw (unfiltered, world-frame) foot-force spread, the share
of samples in which a foot carries < 0.5 N (chatter lifting it), the body height and tilt - for
each compliance slope given.

    python -m hexapod_gym.tools.servo_sensitivity [--slopes 32 64 128] [--seconds 4]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from hexapod_gym.backends.sim import SimBackend, SimConfig
from hexapod_gym.control import PostureController
from hexapod_gym.control.posture import roll_pitch_from_quaternion
from hexapod_gym.robot.ax12 import AX12AParams


def stand(slope_ticks: float, seconds: float, seed: int = 0) -> dict[str, float]:
    """Metrics of ``seconds`` of compensated standing with every servo at ``slope_ticks``."""
    cfg = dataclasses.replace(SimConfig(), actuator=AX12AParams(compliance_slope_ticks=slope_ticks))
    backend = SimBackend(cfg, seed=seed)
    ctrl = PostureController("standing", "compensated", cfg.control_period_s)
    steps = round(seconds / cfg.control_period_s)
    forces, heights, tilts = [], [], []
    try:
        for i in range(steps):
            goal = ctrl.step(backend.read_present_ticks(), backend.read_imu(),
                             backend.read_foot_forces_n())
            backend.write_goal_ticks(goal)
            backend.step()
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


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--slopes", type=float, nargs="+", default=[32.0, 64.0, 128.0])
    ap.add_argument("--seconds", type=float, default=4.0)
    args = ap.parse_args(argv)
    print("| compliance slope [ticks] | raw foot force std [N] | foot samples < 0.5 N [%] | "
          "height [mm] | max tilt [deg] |")
    print("|---|---|---|---|---|")
    for slope in args.slopes:
        m = stand(slope, args.seconds)
        print(f"| {slope:g} | {m['force_std_n']:.2f} | {m['unloaded_pct']:.0f} | "
              f"{m['height_mm']:.1f} | {m['max_tilt_deg']:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
