"""Record the posture controller fixtures of issue 28 (item 6): today's BatchPostureController
(numpy blocks, one gait / VMC / distributor object per robot) driven on sensor readings
recorded from env runs, its per-tick inputs and outputs saved to ``tests/fixtures/core/``.

Readings: ``PhantomXPosture-v0`` walking the default Table E.1 scene (walking parameters,
0.082 m/s) and the ``height_step`` task (standing parameters), each with zero actions. Every
scenario drives N robots with different inputs per robot: robot 0 the recorded readings, robot
1 the same with a non-zero foot z residual (the env's ``residual_limit_m`` 0.01 m times a
random action), robot 2 the readings shifted in time with noisy forces and its own command;
robot 2 sits out every fifth tick (``rows``), robot 1 is reset once and robots 0 and 2 get a
setpoint step. The phase-gait scenarios add the general distribution, force validity masks,
gain scheduling and the VMC integral term.

The fixtures were recorded from commit e0ff118 (the numpy/Python BatchPostureController,
itself bit-equal to N scalar PostureControllers, tests/control/test_batch_controller.py), and
the script still records from that implementation (``git show e0ff118:...batch.py``, loaded
as a private module on the unchanged numpy blocks); ``--current`` records from the package's
(compiled) BatchPostureController instead. ``tests/core/test_controller_kernels.py`` replays
them through the compiled controller.

    PYTHONPATH=$PWD python scripts/record_controller_fixtures.py [--out tests/fixtures/core]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gymnasium as gym
import numpy as np

import hexapod_gym.envs  # noqa: F401 - registers PhantomXPosture-v0
from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.params import params_for, replace_nested

#: distribution_case -> code stored in the fixtures
CASES = ("standing", "tripod", "all_six", "reuse_previous", "general", "none")

#: diagnostics fields saved (name in the fixture -> getter on ControllerDiagnostics); the
#: posture's foot_force_z_n is the input forces' z (not stored)
FIELDS = {
    "height_m": lambda d: d.posture.height_m,
    "roll_rad": lambda d: d.posture.roll_rad,
    "pitch_rad": lambda d: d.posture.pitch_rad,
    "contact": lambda d: d.posture.contact,
    "n_height_feet": lambda d: d.posture.n_height_feet,
    "measured_feet_m": lambda d: d.posture.foot_positions_m,
    "vmc_updated": lambda d: d.vmc_updated,
    "vmc_output": lambda d: d.vmc_output,
    "vmc_error": lambda d: d.vmc_error,
    "case": lambda d: CASES.index(d.distribution_case),
    "distribution_legs": lambda d: d.distribution_legs,
    "force_setpoints_n": lambda d: d.force_setpoints_n,
    "gait_swing": lambda d: d.gait_swing,
    "leg_swing": lambda d: d.leg_swing,
    "gait_phase": lambda d: d.gait_phase,
    "gait_active": lambda d: d.gait_active,
    "gait_feet_m": lambda d: d.gait_foot_positions_m,
    "delta_z_m": lambda d: d.delta_z_m,
    "delta_p_m": lambda d: d.delta_p_m,
    "leg_saturated": lambda d: d.leg_saturated,
    "delta_z_residual_m": lambda d: d.delta_z_residual_m,
    # x, y of the IK targets are the gait's (gait_feet_m), z = z_d + delta_z + residual
    "foot_targets_z_m": lambda d: d.foot_targets_m[:, 2],
    # the clamped targets where a leg was out of reach, else zeros (= foot_targets_m there)
    "ik_targets_clamped_m": lambda d: (np.zeros((6, 3)) if d.ik_reachable.all()
                                       else d.ik_targets_m),
    "ik_reachable": lambda d: d.ik_reachable,
    "joint_angles_rad": lambda d: d.joint_angles_rad,
    "ik_goal_ticks": lambda d: d.ik_goal_ticks,
    "ticks_in_range": lambda d: d.ticks_in_range,
    "goal_ticks": lambda d: d.goal_ticks,
    "force_valid": lambda d: d.force_valid,
    "degraded": lambda d: d.degraded,
    "tick": lambda d: d.tick,
    "time_s": lambda d: d.time_s,
}
#: stored compactly (exact: small integers / booleans)
INT16 = {"ik_goal_ticks", "goal_ticks", "n_height_feet", "case", "tick"}


def record_env(task: str, steps: int, seed: int = 0) -> dict[str, np.ndarray]:
    """Sensor readings (ticks, quaternion, forces) of ``steps`` env periods with zero actions."""
    env = gym.make("PhantomXPosture-v0", task=task).unwrapped
    env.reset(seed=seed)
    ticks, quat, forces = [], [], []
    for _ in range(steps):
        t, imu, f = env.last_sensor_reading
        ticks.append(np.asarray(t).copy())
        quat.append(np.asarray(imu.quaternion_wxyz, dtype=float).copy())
        forces.append(np.asarray(f, dtype=float).copy())
        env.step(np.zeros(6, np.float32))
    cmd = env.command.as_array()
    env.close()
    ticks = np.asarray(ticks)
    assert np.array_equal(ticks, np.rint(ticks)), "present ticks are whole numbers"
    return {"ticks": ticks.astype(np.int16), "quat": np.asarray(quat),
            "forces": np.asarray(forces), "command": cmd}


def synthetic_readings(steps: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Plausible but harsher readings than a walk's (as tests/control/test_batch_controller.py):
    ticks near standing +-25, tilted IMUs, random foot forces with feet unloaded now and then
    and, every seventh tick, no foot in contact at all (the held height)."""
    from hexapod_gym.control import PostureController

    stand = PostureController("walking").standing_goal_ticks()
    ticks = np.clip(stand + rng.integers(-25, 26, (steps, 18)), 0, 1023).astype(np.int16)
    r, p = rng.normal(0, 0.05, (2, steps))
    quat = np.stack([np.cos(r / 2) * np.cos(p / 2), np.sin(r / 2) * np.cos(p / 2),
                     np.cos(r / 2) * np.sin(p / 2), -np.sin(r / 2) * np.sin(p / 2)], axis=1)
    forces = rng.normal(0, 1.0, (steps, 6, 3))
    forces[:, :, 2] = rng.uniform(-1.0, 9.0, (steps, 6))
    forces[rng.uniform(size=(steps, 6)) < 0.3, 2] = 0.0
    forces[::7, :, 2] = 0.0
    return {"ticks": ticks, "quat": quat, "forces": forces}


def scenario_inputs(rec: dict, steps: int, n: int, rng: np.random.Generator,
                    commands: list, *, force_valid: bool = False,
                    setpoint_steps: dict | None = None, base_setpoints=(0.0, 0.0, 0.0)) -> dict:
    """Per-tick inputs of n robots from one recording (see the module docstring)."""
    total = len(rec["ticks"])
    ticks = np.zeros((steps, n, 18), np.int16)
    quat = np.zeros((steps, n, 4))
    forces = np.zeros((steps, n, 6, 3))
    res = np.zeros((steps, n, 6))
    has_res = np.zeros((steps, n), bool)
    fv = np.ones((steps, n, 6), bool)
    has_fv = np.zeros((steps, n), bool)
    rows = np.ones((steps, n), bool)
    resets = np.zeros((steps, n), bool)
    setpoints = np.tile(np.asarray(base_setpoints, float), (steps, n, 1))
    for k in range(n):
        shift = 0 if k < 2 else 37 * k
        for t in range(steps):
            j = (t + shift) % total
            ticks[t, k] = rec["ticks"][j]
            quat[t, k] = rec["quat"][j]
            forces[t, k] = rec["forces"][j]
            if k >= 2:
                forces[t, k] += rng.normal(0.0, 0.3, (6, 3))
                forces[t, k, rng.uniform(size=6) < 0.05, 2] = 0.0
    for t in range(steps):
        if n > 1 and t % 4 != 0:  # robot 1: residual on three ticks in four
            res[t, 1] = 0.01 * rng.uniform(-1.0, 1.0, 6)
            has_res[t, 1] = True
        if n > 2 and t % 5 == 4:
            rows[t, 2] = False
        if force_valid:
            for k in range(n):
                if (t + 3 * k) % 9 >= 5:
                    fv[t, k] = rng.uniform(size=6) > 0.25
                    has_fv[t, k] = True
    if n > 1:
        resets[steps // 2, 1] = True
    for (t0, k), sp in (setpoint_steps or {}).items():
        if k < n:
            setpoints[t0:, k] = sp
    cmds = np.tile(np.asarray(commands[:n], float)[None], (steps, 1, 1))
    return {"ticks": ticks, "quat": quat, "forces": forces, "commands": cmds,
            "residual": res, "has_residual": has_res, "force_valid": fv,
            "has_force_valid": has_fv, "rows": rows, "resets": resets, "setpoints": setpoints}


REFERENCE_COMMIT = "e0ff118"


def reference_class():
    """BatchPostureController of commit e0ff118, as a private module."""
    import importlib.util
    import subprocess
    import tempfile

    root = Path(__file__).resolve().parents[1]
    src = subprocess.run(["git", "show", f"{REFERENCE_COMMIT}:hexapod_gym/control/batch.py"],
                         cwd=root, check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "batch_reference.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("_batch_reference", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod.BatchPostureController


def run_batch(cls, params, mode: str, inp: dict, period: float = 0.01) -> dict[str, np.ndarray]:
    """Drive a BatchPostureController class ``cls`` on ``inp``; the outputs (T, N, ...) of the
    stepped rows (zeros where a robot sat out)."""
    steps, n = inp["rows"].shape
    batch = cls(params, mode, period, n)
    out: dict[str, list] = {name: [] for name in FIELDS}
    for t in range(steps):
        for k in range(n):
            if inp["resets"][t, k]:
                batch.robot(k).reset()
            sp = inp["setpoints"][t, k]
            cur = batch.robot(k).setpoints
            if tuple(sp) != (cur.height_m, cur.roll_rad, cur.pitch_rad):
                batch.robot(k).set_setpoints(*sp)
        rows = [k for k in range(n) if inp["rows"][t, k]]
        imus = [ImuReading(inp["quat"][t, k], np.zeros(3), t * period) for k in rows]
        res = [inp["residual"][t, k] if inp["has_residual"][t, k] else None for k in rows]
        fv = [inp["force_valid"][t, k] if inp["has_force_valid"][t, k] else None
              for k in rows]
        goals = batch.step(inp["ticks"][t, rows].astype(float), imus, inp["forces"][t, rows],
                           [inp["commands"][t, k] for k in rows], delta_z_residual_m=res,
                           rows=rows, force_valid=fv)
        for j, k in enumerate(rows):
            np.testing.assert_array_equal(goals[j], batch.robot(k).diagnostics.goal_ticks)
        for name, get in FIELDS.items():
            vals = []
            for k in range(n):
                d = batch.robot(k).diagnostics
                v = np.asarray(get(d)) if inp["rows"][t, k] else None
                vals.append(v)
            proto = next(v for v in vals if v is not None)
            out[name].append(np.stack([np.zeros_like(proto) if v is None else v for v in vals]))
    arrays = {}
    for name, v in out.items():
        a = np.asarray(v)
        arrays[name] = a.astype(np.int16) if name in INT16 else a
    return arrays


def scenarios(walk: dict, stand: dict, rng: np.random.Generator) -> dict[str, tuple]:
    """name -> (parameter set name, replace_nested overrides, mode, inputs)."""
    walking, standing = params_for("walking"), params_for("standing")  # the setpoints
    wcmd = [walk["command"], walk["command"], (0.05, 0.01, 0.1)]
    scmd = [(0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.03, 0.0, 0.0)]
    ws, ss = walking.setpoints, standing.setpoints
    wsp = (ws.height_m, ws.roll_rad, ws.pitch_rad)
    ssp = (ss.height_m, ss.roll_rad, ss.pitch_rad)
    w_steps = {(200, 0): (ws.height_m + 0.01, 0.0, 0.0), (120, 2): (ws.height_m, 0.03, -0.02)}
    s_steps = {(100, 0): (0.14, 0.0, 0.0), (60, 2): (0.123, 0.05, 0.03)}
    out = {
        "walk_compensated": ("walking", {}, "compensated",
                             scenario_inputs(walk, 300, 3, rng, wcmd, setpoint_steps=w_steps,
                                             base_setpoints=wsp)),
        "walk_uncompensated": ("walking", {}, "uncompensated",
                               scenario_inputs(walk, 100, 3, rng, wcmd, base_setpoints=wsp)),
        "stand_compensated": ("standing", {}, "compensated",
                              scenario_inputs(stand, 160, 3, rng, scmd, setpoint_steps=s_steps,
                                              base_setpoints=ssp)),
        "stand_uncompensated": ("standing", {}, "uncompensated",
                                scenario_inputs(stand, 60, 3, rng, scmd, base_setpoints=ssp)),
    }
    gaits = {
        "ripple_dissertation": {"gait__gait": "ripple"},
        "wave_general_valid": {"gait__gait": "wave", "distribution__method": "general"},
        "tetrapod_general_sched": {"gait__gait": "tetrapod", "distribution__method": "general",
                                   "leg__k_p_swing": 1e-3, "leg__k_i_swing": 3e-2,
                                   "vmc__integral_gains": (100.0, 10.0, 10.0)},
        "tripod_valid": {},
    }
    for name, kw in gaits.items():
        out[name] = ("walking", kw, "compensated",
                     scenario_inputs(walk, 80, 3, rng, wcmd, base_setpoints=wsp,
                                     force_valid=name.endswith("valid"),
                                     setpoint_steps={(60, 0): (ws.height_m, 0.04, 0.0)}))
    syn = synthetic_readings(90, rng)
    for name, kw in {"synthetic_tripod": {},
                     "synthetic_wave_general": {"gait__gait": "wave",
                                                "distribution__method": "general"}}.items():
        inp = scenario_inputs(syn, 90, 3, rng, wcmd, base_setpoints=wsp,
                              force_valid=name.endswith("general"))
        # robot 0: a short burst of command, then none: the gait starts, finishes its swing
        # and stops (about tick 80)
        inp["commands"][3:, 0] = 0.0
        inp["residual"][:, 2] = rng.uniform(-0.09, 0.09, (90, 6))  # out of reach at times
        inp["has_residual"][:, 2] = True
        out[name] = ("walking", kw, "compensated", inp)
    standing_general = {"distribution__method": "general", "distribution__setpoint_min_n": -5.0,
                        "distribution__setpoint_max_n": 12.0}
    out["stand_general_limits_valid"] = (
        "standing", standing_general, "compensated",
        scenario_inputs(stand, 100, 3, rng, scmd, base_setpoints=ssp, force_valid=True,
                        setpoint_steps=s_steps))
    return out


def fixture_params(base: str, overrides: dict):
    """The PostureParams of a fixture: ``replace_nested(params_for(base), **overrides)`` (the
    overrides are stored in the fixture as JSON)."""
    return replace_nested(params_for(base), **overrides)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="tests/fixtures/core")
    ap.add_argument("--current", action="store_true",
                    help="record from the package's BatchPostureController, not e0ff118's")
    args = ap.parse_args()
    if args.current:
        from hexapod_gym.control.posture_controller import BatchPostureController as cls
    else:
        cls = reference_class()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    walk = record_env("walk_table_e1", 300)
    stand = record_env("height_step", 200)
    rng = np.random.default_rng(28)
    for name, (base, kw, mode, inp) in scenarios(walk, stand, rng).items():
        res = run_batch(cls, fixture_params(base, kw), mode, inp)
        path = out / f"controller_{name}.npz"
        np.savez_compressed(path, params_base=np.array(base),
                            params_overrides=np.array(json.dumps(kw)), mode=np.array(mode),
                            **{f"in_{k}": v for k, v in inp.items()},
                            **{f"out_{k}": v for k, v in res.items()})
        print(f"{path}: {path.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
