"""The walking robot under faults (issue 13's goal): RMS tilt of a classical walk on the
emulated robot with ``--rate`` of the replies of every device hit by valid-checksum line noise
and dropped, against the same walk fault-free, both in lockstep. The simulator advances per
tick and the faults are seeded, but a dropped reply's timeout runs on the wall clock, so a
faulted run can take one of a few paths (3 s walks: 0.211 or 0.251 m, 30 or 32 held ticks).

    PYTHONPATH=. python studies/fault_walk.py [--seconds 8] [--rate 0.05]

Prints, per run, the simulator's true RMS and max roll/pitch over the control phase, the ticks
held because a reading was invalid, and the ratio to the fault-free run.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np
from _report import add_out, tee

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.policies.robot import load_rollout_policy
from hexapod_gym.real.config import load_config
from hexapod_gym.real.hil import HilRig
from hexapod_gym.robot import geometry
from hexapod_gym.robot.rotations import roll_pitch_from_quaternion
from hexapod_gym.rollout.run import run_rollout


def walk(seconds: float, rate: float, seed: int = 0, reads: str | bool = "auto") -> dict:
    cfg = load_config()
    cfg = replace(cfg, safety=replace(cfg.safety, sit_down_s=0.1),
                  bus=replace(cfg.bus, redundant_reads=reads))
    sc = replace(SimConfig(), initial_body_height_gait_m=geometry.WALKING_BODY_HEIGHT_M)
    tilt: list[tuple[float, float]] = []
    with HilRig(cfg, sim_config=sc, seed=seed) as rig:
        for k, emu in enumerate([rig.bus_emu, rig.imu_emu, *rig.daq_emus]):
            emu.faults.noise_rate = rate
            emu.faults.drop_rate = rate
            emu.faults.seed = 100 + k

        def on_tick(res):
            if res.control_ticks > 0:
                tilt.append(roll_pitch_from_quaternion(rig.sim.true_base_pose()[1]))

        x0 = rig.sim.true_base_pose()[0][0]
        be = rig.make_backend()
        try:
            res = run_rollout(be, load_rollout_policy("classical", "walking"), seconds=seconds,
                              command=(0.08, 0.0, 0.0), on_tick=on_tick)
        finally:
            be.close()
        walked = float(rig.sim.true_base_pose()[0][0] - x0)
    t = np.degrees(np.asarray(tilt)).reshape(-1, 2)
    if len(t) == 0:
        t = np.full((1, 2), np.nan)  # stopped before the control phase: see "stop"
    return {"rate": rate, "ticks": len(t), "held": res.held_ticks, "stop": res.stop_reason,
            "masked": res.masked_ticks, "degraded": res.degraded_ticks, "walked_m": walked,
            "rms_roll": math.sqrt(np.mean(t[:, 0] ** 2)), "rms_pitch": math.sqrt(np.mean(t[:, 1] ** 2)),
            "max_roll": float(np.abs(t[:, 0]).max()), "max_pitch": float(np.abs(t[:, 1]).max())}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0)
    ap.add_argument("--rate", type=float, default=0.05)
    ap.add_argument("--reads", default="auto", choices=["auto", "alternate", "true", "false"],
                    help="bus.redundant_reads of both runs (auto reads twice in lockstep; "
                         "alternate is what auto picks at 100 Hz on a USB2AX)")
    add_out(ap, "fault_walk")
    args = ap.parse_args(argv)
    with tee(args.out):
        return _study(args)


def _study(args) -> int:
    reads = {"true": True, "false": False}.get(args.reads, args.reads)
    base = walk(args.seconds, 0.0, reads=reads)
    hit = walk(args.seconds, args.rate, reads=reads)
    for r in (base, hit):
        print(f"faults {100 * r['rate']:4.1f} %: {r['ticks']} control ticks, {r['held']} held, "
              f"{r['masked']} with legs left out, {r['degraded']} degraded, walked "
              f"{r['walked_m']:.3f} m, "
              f"stop {r['stop']}; RMS roll/pitch {r['rms_roll']:.3f}/{r['rms_pitch']:.3f} deg, "
              f"max {r['max_roll']:.2f}/{r['max_pitch']:.2f} deg")
    print(f"redundant_reads {args.reads}: RMS roll x{hit['rms_roll'] / base['rms_roll']:.3f}, RMS pitch "
          f"x{hit['rms_pitch'] / base['rms_pitch']:.3f} of the fault-free walk "
          f"(goal: within 10 %)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
