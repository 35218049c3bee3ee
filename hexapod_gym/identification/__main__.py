"""Identify the standing force loop's plant: ``hexapod-gym identify`` (= ``python -m hexapod_gym.identification``).

    python -m hexapod_gym.identification                       # the simulated factory AX-12A
    python -m hexapod_gym.identification --compliance-slope-ticks 128 --response 0.05  # hypothesis
    python -m hexapod_gym.identification --backend real --config robot.yaml --record id.npz
    python -m hexapod_gym.identification --from-record id.npz  # re-analyse a saved record

Runs the tripod see-saw of :mod:`hexapod_gym.identification.protocol` (about 8 s, posture control
off, feet stay loaded) and prints the measured plant beside the simulated factory AX-12A at the
same control period: tripod-mode stiffness k, the compliance slope (servo error against the
torque the measured foot forces impose), the servos' sag under the standing load, the
sensor force's step-response dead time and time constant, and what they predict for the
standing controller's force loop (K_P k, the spectral radius of its proportional path, the
largest stable K_P; Table 6.2: K_P = 5e-3 m/N). On the robot it runs as a rollout (pre-flight,
stand-up, watchdog, sit-down, torque off at the end).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys

from hexapod_gym._command import standalone
from hexapod_gym._tables import markdown_table
from hexapod_gym.control.params import params_for
from hexapod_gym.episode.backends import BACKENDS, SIM_BACKENDS
from hexapod_gym.identification import fit
from hexapod_gym.identification import protocol as experiment


def simulate(period_s: float, compliance_slope_ticks: float = 32.0, response_s: float = 0.0,
             latency_steps: int = 0, seed: int = 0,
             protocol: experiment.IdentificationProtocol | None = None,
             plant: dict | None = None, backend: str = "sim") -> experiment.IdentificationRecord:
    """Run the experiment on a noiseless simulated robot (``backend``: "sim", PyBullet, or
    "mujoco") with the given AX-12A plant knobs (and ``plant``: further SimConfig overrides,
    ``a__b`` nested, applied last)."""
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.episode.backends import SIM_BACKENDS, open_backend
    from hexapod_gym.episode.experiments import apply_plant
    from hexapod_gym.robot.ax12 import AX12AParams

    cfg = dataclasses.replace(
        SimConfig(control_period_s=period_s).noiseless(),
        actuator=AX12AParams(compliance_slope_ticks=compliance_slope_ticks,
                             setpoint_time_constant_s=response_s),
        command_latency_steps=latency_steps,
    )
    cfg = apply_plant(cfg, plant or {})
    if backend not in SIM_BACKENDS:
        raise ValueError(f"simulate: backend must be one of {tuple(SIM_BACKENDS)}, got "
                         f"{backend!r}")
    robot, _ = open_backend(backend, sim_config=cfg, seed=seed)
    with robot:
        rec = experiment.run_identification(robot, protocol)
    rec.meta.update(compliance_slope_ticks=compliance_slope_ticks, response_s=response_s,
                    latency_steps=latency_steps, plant=dict(plant or {}))
    return rec


def on_hardware(backend_kind: str, config_path: str | None, protocol: experiment.IdentificationProtocol,
                seed: int = 0, plant: dict | None = None) -> experiment.IdentificationRecord:
    """Run the experiment as a rollout on the real robot or the emulated one (HIL, lockstep;
    ``plant``: the emulated robot's simulator's SimConfig overrides, the truth a fit of the
    record should recover)."""
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.episode.backends import open_backend
    from hexapod_gym.episode.experiments import apply_plant
    from hexapod_gym.real.config import load_config
    from hexapod_gym.rollout.run import run_rollout

    if backend_kind not in ("emulated", "real"):
        raise ValueError(f"on_hardware: backend must be 'emulated' or 'real', got "
                         f"{backend_kind!r}")
    config = load_config(config_path)
    if plant and backend_kind != "emulated":
        raise ValueError(f"a plant is a simulator's: backend {backend_kind!r} has its own")
    backend, rig = open_backend(backend_kind, sim_config=apply_plant(SimConfig(), plant or {}),
                                seed=seed, real_config=config, hil_mode="lockstep")
    policy = experiment.IdentificationPolicy(protocol, backend.control_period_s, source=backend_kind)
    try:
        res = run_rollout(backend, policy, seconds=protocol.duration_s)
    finally:
        backend.close()
        if rig is not None:
            rig.close()
    if res.exit_code != 0:
        raise RuntimeError(f"the identification rollout stopped: {res.stop_reason}")
    rec = policy.record.finish()
    if plant:
        rec.meta["plant"] = dict(plant)
    return rec


def loop_prediction(features: fit.PlantFeatures, k_p_m_per_n: float) -> dict[str, float]:
    """K_P k, the proportional path's spectral radius and the largest stable K_P [m/N]."""
    gain = k_p_m_per_n * features.tripod_stiffness_n_per_m
    tau, dead, period = features.tau_s, features.dead_time_s, features.period_s
    g_max = fit.max_stable_gain(tau, dead, period)
    return {
        "loop_gain": gain,
        "spectral_radius": fit.force_loop_spectral_radius(gain, tau, dead, period),
        "max_stable_k_p_m_per_n": g_max / features.tripod_stiffness_n_per_m,
    }


def table(columns: dict[str, fit.PlantFeatures], k_p: float) -> str:
    """Markdown table of the features and loop predictions, one column per plant."""
    pred = {name: loop_prediction(f, k_p) for name, f in columns.items()}

    def row(label: str, fmt, get) -> list[str]:
        return [label, *(fmt(get(n)) for n in columns)]

    femur = lambda n: columns[n].mean_abs_sag_ticks(1)
    tibia = lambda n: columns[n].mean_abs_sag_ticks(2)
    rows = [
        row("control period [ms]", "{:.0f}".format, lambda n: 1e3 * columns[n].period_s),
        row("tripod-mode stiffness k [N/m]", "{:.0f}".format,
            lambda n: columns[n].tripod_stiffness_n_per_m),
        row("compliance slope, sag vs held torque fit [ticks]", "{:.0f}".format,
            lambda n: columns[n].compliance.compliance_slope_ticks),
        row("... nearest register step (2-128) [ticks]", "{:.0f}".format,
            lambda n: columns[n].compliance.snapped_compliance_slope_ticks),
        row("femur sag, goal - present under the standing load [ticks]", "{:.1f}".format, femur),
        row("tibia sag [ticks]", "{:.1f}".format, tibia),
        row("force step response: dead time [ms]", "{:.0f}".format,
            lambda n: 1e3 * columns[n].dead_time_s),
        row("force step response: time constant [ms]", "{:.1f}".format,
            lambda n: 1e3 * columns[n].tau_s),
        row(f"loop gain K_P k (K_P = {k_p:g} m/N)", "{:.2f}".format,
            lambda n: pred[n]["loop_gain"]),
        row("spectral radius of the P path (< 1: stable)", "{:.2f}".format,
            lambda n: pred[n]["spectral_radius"]),
        row("largest stable K_P [m/N]", "{:.2g}".format,
            lambda n: pred[n]["max_stable_k_p_m_per_n"]),
    ]
    return markdown_table(["", *columns], rows)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym identify``."""
    ap.add_argument("--backend", choices=BACKENDS, default="sim",
                    help="where the see-saw runs: sim (PyBullet, default), mujoco, the "
                         "emulated or the real robot")
    ap.add_argument("--config", default=None, help="robot YAML (real / emulated)")
    ap.add_argument("--from-record", default=None, metavar="NPZ",
                    help="analyse a saved record instead of running the experiment")
    ap.add_argument("--period", type=float, default=0.01,
                    help="control period of the sim runs [s] (real: the config's)")
    ap.add_argument("--compliance-slope-ticks", type=float, default=32.0,
                    help="sim: AX-12A compliance slope of every servo [ticks] (factory 32)")
    ap.add_argument("--response", type=float, default=0.0,
                    help="sim: servo first-order goal response [s]")
    ap.add_argument("--latency-steps", type=int, default=0, help="sim: command latency")
    ap.add_argument("--plant", default="", metavar="JSON",
                    help="sim / emulated: SimConfig overrides as JSON (a__b nested), e.g. "
                         "'{\"command_latency_steps\": 2}': the plant a fit should recover")
    ap.add_argument("--offsets-mm", type=float, nargs="+", default=None, metavar="MM",
                    help="see-saw offsets [mm], in order (default 0 1 2 -1 -2 0; smaller for "
                         "a stiffer robot whose raised tripod unloads)")
    ap.add_argument("--hold-s", type=float, default=None, help="hold of each offset [s]")
    ap.add_argument("--k-p", type=float, default=params_for("standing").leg.k_p,
                    help="force controller K_P to predict for [m/N] (Table 6.2)")
    ap.add_argument("--record", default=None, metavar="NPZ", help="save the record")
    ap.add_argument("--json", default=None, metavar="JSON", help="save the features")
    ap.add_argument("--seed", type=int, default=0, help="run seed (sensor noise)")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.identification``: the same as ``hexapod-gym identify``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym identify",
                      description=__doc__.splitlines()[0])


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym identify``: print the feature table; 2 on bad input or a failed run."""
    try:
        kw = {}
        if args.offsets_mm is not None:
            kw["offsets_m"] = tuple(1e-3 * v for v in args.offsets_mm)
        if args.hold_s is not None:
            kw["hold_s"] = args.hold_s
        protocol = experiment.IdentificationProtocol(**kw)
        from hexapod_gym.episode.experiments import plant_overrides

        plant = plant_overrides(args.plant)
        if args.from_record:
            rec = experiment.IdentificationRecord.load(args.from_record)
            name = f"record ({rec.source})"
        elif args.backend in SIM_BACKENDS:
            rec = simulate(args.period, args.compliance_slope_ticks, args.response,
                           args.latency_steps, args.seed, protocol, plant, args.backend)
            name = (f"{args.backend} slope {args.compliance_slope_ticks:g}, response {1e3 * args.response:g} ms, "
                    f"latency {args.latency_steps}")
        else:
            rec = on_hardware(args.backend, args.config, protocol, args.seed, plant)
            name = args.backend
        measured = fit.extract_features(rec)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.record:
        rec.save(args.record)
    columns = {name: measured}
    engine = args.backend if args.backend in SIM_BACKENDS else "sim"
    is_default_sim = (not args.from_record and args.backend in SIM_BACKENDS
                      and args.compliance_slope_ticks == 32.0
                      and args.response == 0.0 and args.latency_steps == 0 and not plant)
    if not is_default_sim:
        try:
            columns[f"{engine}, factory AX-12A"] = fit.extract_features(
                simulate(rec.control_period_s, protocol=rec.protocol, backend=engine))
        except ValueError as exc:  # e.g. offsets that unload the simulated robot's tripod
            print(f"(no sim reference with this protocol: {exc})", file=sys.stderr)
    print(table(columns, args.k_p))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({n: {**f.as_dict(), **loop_prediction(f, args.k_p)}
                       for n, f in columns.items()}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
