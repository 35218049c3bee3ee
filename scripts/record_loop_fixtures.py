"""Record the variable-period loop fixtures of issue 28 (item 6): the numpy PostureController of
commit e46c90e driven as hexapod_ros' blocking main loop drives it, its per-call inputs and
outputs saved to ``tests/fixtures/core/loop_*.npz``.

The controller fixtures (``record_controller_fixtures.py``) cover the fixed-period tick. This
covers what only the single controller had before it became the compiled core at N = 1: a
loop period Δt_k that varies (``dt_s``, eq 6.48 / 7.21) with the gait advanced by its own
``gait_dt_s``, the force setpoint residual hook, and the posture layer run alone between
ticks (``vmc_due`` / ``update_posture_layer``, the 20 Hz node of §6.1.4.2), with foot z
residuals and force validity masks mixed in. Readings are synthetic
(``record_controller_fixtures.synthetic_readings``: ticks near standing, tilted IMUs, random
forces with unloaded feet). Each call of a scenario is one of

* a tick: ``step(ticks, imu, forces, command, dt_s=..., gait_dt_s=..., delta_z_residual_m=...,
  force_setpoint_residual_n=..., force_valid=...)``, recorded with every diagnostics field;
* a posture-layer call at controller time t: ``vmc_due(t)`` and, when due,
  ``update_posture_layer(ticks, imu, forces, t)``, recorded with both answers.

``tests/core/test_loop_fixtures.py`` replays them through the package's PostureController.

    PYTHONPATH=$PWD python scripts/record_loop_fixtures.py [--out tests/fixtures/core]
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.control.params import params_for, replace_nested

ROOT = Path(__file__).resolve().parents[1]
REFERENCE_COMMIT = "e46c90e"
#: scenario -> (parameter set, its changes, mode)
SCENARIOS = {
    "walk_compensated": ("walking", {"servo__interpolation_ticks_per_s": None},
                         "compensated"),
    "stand_compensated": ("standing", {"servo__interpolation_ticks_per_s": None},
                          "compensated"),
    "walk_slew_general": ("walking", {"servo__interpolation_ticks_per_s": 550.0,
                                      "distribution__method": "general"}, "compensated"),
    "walk_uncompensated": ("walking", {}, "uncompensated"),
}
CALLS = 360


def scenario_params(name: str):
    """The PostureParams of a scenario."""
    base, changes, _ = SCENARIOS[name]
    return replace_nested(params_for(base), **changes)


def _recorder():
    spec = importlib.util.spec_from_file_location(
        "_record_controller_fixtures", ROOT / "scripts" / "record_controller_fixtures.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def reference_class():
    """PostureController of commit e46c90e (numpy blocks), as a private module."""
    src = subprocess.run(
        ["git", "show", f"{REFERENCE_COMMIT}:hexapod_gym/control/posture_controller.py"],
        cwd=ROOT, check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "posture_controller_reference.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("_posture_controller_reference", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod.PostureController


def scenario_inputs(rng: np.random.Generator, rec: dict, period: float) -> dict:
    """The calls of one scenario: kind (0 tick, 1 posture layer), readings, loop period,
    gait period (0 = None: the gait advances by dt_s), residuals and validity, layer times."""
    n = CALLS
    kind = (rng.uniform(size=n) < 0.35).astype(np.int8)
    kind[:3] = 0
    j = np.arange(n) % len(rec["ticks"])
    dt = rng.choice([0.002, 0.004, 0.006, 0.01, 0.013, 0.02, 0.031], n)
    gait_dt = np.where(rng.uniform(size=n) < 0.5, 0.016, 0.0)
    has_res = rng.uniform(size=n) < 0.4
    res = np.where(has_res[:, None], 0.01 * rng.uniform(-1, 1, (n, 6)), 0.0)
    has_fres = rng.uniform(size=n) < 0.5
    fres = np.where(has_fres[:, None], rng.normal(0.0, 1.5, (n, 6)), 0.0)
    has_fv = rng.uniform(size=n) < 0.2
    fv = np.where(has_fv[:, None], rng.uniform(size=(n, 6)) > 0.25, True)
    commands = np.tile([0.08, 0.0, 0.05], (n, 1))
    commands[n // 2:] = (0.0, 0.03, 0.0)
    return {"kind": kind, "ticks": rec["ticks"][j], "quat": rec["quat"][j],
            "forces": rec["forces"][j], "dt": dt, "gait_dt": gait_dt, "residual": res,
            "has_residual": has_res, "fres": fres, "has_fres": has_fres, "force_valid": fv,
            "has_force_valid": has_fv, "commands": commands, "period": np.float64(period)}


def run(cls, params, mode: str, inp: dict, fields: dict) -> dict[str, np.ndarray]:
    """Drive a PostureController class on ``inp``; per call the outputs (zeros for the fields
    a call kind does not produce)."""
    ctrl = cls(params, mode, float(inp["period"]))
    n = len(inp["kind"])
    out: dict[str, list] = {name: [] for name in fields}
    out.update(force_setpoint_residual_n=[], layer_due=[], layer_ran=[], layer_time_s=[],
               ctrl_time_s=[])
    t_layer = 0.0
    zero = {name: None for name in fields}
    for c in range(n):
        imu = ImuReading(quaternion_wxyz=inp["quat"][c], angular_rate_rad_s=np.zeros(3),
                         stamp_s=0.0)
        ticks = inp["ticks"][c].astype(float)
        if inp["kind"][c] == 0:
            gdt = float(inp["gait_dt"][c])
            ctrl.step(ticks, imu, inp["forces"][c], inp["commands"][c],
                      dt_s=float(inp["dt"][c]), gait_dt_s=gdt if gdt > 0 else None,
                      delta_z_residual_m=inp["residual"][c] if inp["has_residual"][c] else None,
                      force_setpoint_residual_n=inp["fres"][c] if inp["has_fres"][c] else None,
                      force_valid=inp["force_valid"][c] if inp["has_force_valid"][c] else None)
            d = ctrl.diagnostics
            for name, get in fields.items():
                v = np.asarray(get(d))
                out[name].append(v)
                zero[name] = np.zeros_like(v)
            out["force_setpoint_residual_n"].append(d.force_setpoint_residual_n)
            out["layer_due"].append(False)
            out["layer_ran"].append(False)
            t_layer = ctrl.time_s
        else:
            t_layer += float(inp["dt"][c]) / 3.0
            due = ctrl.vmc_due(t_layer)
            ran = ctrl.update_posture_layer(ticks, imu, inp["forces"][c], t_layer) if due \
                else False
            for name in fields:
                out[name].append(zero[name])
            out["force_setpoint_residual_n"].append(np.zeros(6))
            out["layer_due"].append(due)
            out["layer_ran"].append(ran)
        out["layer_time_s"].append(t_layer)
        out["ctrl_time_s"].append(ctrl.time_s)
    return {k: np.asarray(v) for k, v in out.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "tests" / "fixtures" / "core")
    ap.add_argument("--current", action="store_true",
                    help="record from the package's PostureController, not e46c90e's")
    args = ap.parse_args(argv)
    rec_mod = _recorder()
    if args.current:
        from hexapod_gym.control import PostureController as cls
    else:
        cls = reference_class()
    args.out.mkdir(parents=True, exist_ok=True)
    for i, (name, (base, changes, mode)) in enumerate(SCENARIOS.items()):
        rng = np.random.default_rng(100 + i)
        params = scenario_params(name)
        rec = rec_mod.synthetic_readings(CALLS, rng)
        inp = scenario_inputs(rng, rec, 0.01)
        outputs = run(cls, params, mode, inp, rec_mod.FIELDS)
        path = args.out / f"loop_{name}.npz"
        np.savez_compressed(path, mode=mode,
                            **{f"in_{k}": v for k, v in inp.items()},
                            **{f"out_{k}": v for k, v in outputs.items()})
        ticks = int(np.sum(inp["kind"] == 0))
        print(f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
              f"{ticks} ticks, {CALLS - ticks} posture-layer calls "
              f"({int(outputs['layer_ran'].sum())} ran)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
