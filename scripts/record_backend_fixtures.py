"""Record the simulated backends' servo and sensor path as test fixtures (issue 28, item 6).

Run with the implementation to be replaced (it was run at commit e0ff118, before the compiled
array core took over the servo law, the DAQ and the present-position sampling):

    PYTHONPATH=. python scripts/record_backend_fixtures.py

Writes ``tests/fixtures/core/mujoco_backend.npz``: for each case (a MuJoCo backend with a
configuration and terrain, driven by sinusoidal goals for 60 control periods), every period's
present ticks, IMU quaternion and rate, foot forces, joint angles, energy and clock, and the
``qpos`` and ``qvel`` of the whole model. ``tests/core/test_backend_fixtures.py`` replays the
cases and compares every array bit for bit.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from hexapod_gym.backends.config import SimConfig
from hexapod_gym.robot import ax12
from hexapod_gym.terrain.registry import make_terrain

OUT = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "core" / "mujoco_backend.npz"
TICKS = 60
SETTLE_S = 0.2

#: name -> (SimConfig changes, AX12AParams changes, terrain name)
CASES: dict[str, tuple[dict, dict, str]] = {
    "table_e1": ({}, {}, "table_e1_rigid"),
    "flat_noise_latency": ({"command_latency_steps": 2,
                            "imu": None, "foot_force": None}, {}, "flat"),
    "slew_load_friction": ({}, {"moving_speed": 300.0, "setpoint_time_constant_s": 0.02,
                                "load_friction_ratio": 0.1}, "flat"),
    "explicit_friction": ({"gear_friction": "explicit"}, {}, "table_e1_rigid"),
    "implicit_back_emf": ({"back_emf": "implicit"}, {}, "table_e1_rigid"),
    "balance_board": ({}, {}, "balance_board"),
    "foam": ({}, {}, "table_e1_foam"),
}


def config_for(name: str) -> tuple[SimConfig, str]:
    """The case's SimConfig (noisy sensors where the case asks) and terrain name."""
    from hexapod_gym.backends.sensors import FootForceParams, ImuParams

    cfg_changes, act_changes, terrain = CASES[name]
    cfg_changes = dict(cfg_changes)
    if "imu" in cfg_changes:
        cfg_changes["imu"] = ImuParams(orientation_noise_std_rad=0.002,
                                       rate_noise_std_rad_s=0.01)
        cfg_changes["foot_force"] = FootForceParams(noise_std_n=0.05, bias_std_n=0.1)
    cfg = replace(SimConfig(settle_s=SETTLE_S), **cfg_changes)
    return replace(cfg, actuator=replace(ax12.AX12AParams(), **act_changes)), terrain


def goals(goal0: np.ndarray, k: int) -> np.ndarray:
    """Period k's goal ticks: a 25-tick sine per servo around the initial goals."""
    phase = 2 * np.pi * k / 50.0
    return np.rint(goal0 + 25.0 * np.sin(phase + np.arange(18))).astype(np.int64)


def run_case(backend) -> dict[str, np.ndarray]:
    """Drive an already reset backend for TICKS periods; the per-period readings."""
    rows: dict[str, list] = {k: [] for k in ("present", "quat", "rate", "stamp", "forces",
                                             "q", "energy", "time", "qpos", "qvel")}
    goal0 = backend.initial_goal_ticks.astype(float)
    for k in range(TICKS):
        backend.write_goal_ticks(goals(goal0, k))
        backend.step()
        imu = backend.read_imu()
        rows["present"].append(backend.read_present_ticks())
        rows["quat"].append(imu.quaternion_wxyz)
        rows["rate"].append(imu.angular_rate_rad_s)
        rows["stamp"].append(imu.stamp_s)
        rows["forces"].append(backend.read_foot_forces_n())
        rows["q"].append(backend.true_joint_angles_rad())
        rows["energy"].append(backend.mechanical_energy_j())
        rows["time"].append(backend.time_s)
        rows["qpos"].append(np.array(backend.data.qpos))
        rows["qvel"].append(np.array(backend.data.qvel))
    return {k: np.array(v) for k, v in rows.items()}


def main() -> int:
    from hexapod_gym.backends.mujoco_backend import MujocoBackend

    out: dict[str, np.ndarray] = {}
    for name in CASES:
        cfg, terrain = config_for(name)
        with MujocoBackend(cfg, terrain=make_terrain(terrain), seed=5) as b:
            for key, arr in run_case(b).items():
                out[f"{name}/{key}"] = arr
        print(name, "recorded", file=sys.stderr)
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **out)
    print(f"wrote {OUT.relative_to(Path.cwd()) if OUT.is_relative_to(Path.cwd()) else OUT.name}"
          f" ({OUT.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
