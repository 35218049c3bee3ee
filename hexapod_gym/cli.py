"""``hexapod-gym`` command line: the project's entry points.

    hexapod-gym stand [--seconds 3] [--seed 0] [--gui]   standing rollout on the simulator
    hexapod-gym benchmark [--suite quick|full] ...       policies on the dissertation's experiments
    hexapod-gym scenario NAME [--mode both] ...          one dissertation experiment
    hexapod-gym train / evaluate ...                     residual RL (SB3) and its evaluation
    hexapod-gym tune [--n-trials 100] [--workers 2] ...  Optuna tuning of the classical gains
    hexapod-gym rollout / plot ...                       sim, emulated or real robot; MCAP logs
    hexapod-gym identify [--backend sim|emulated|real]   plant identification (tripod see-saw)
    hexapod-gym speed / env-speed / converge ...         simulator speed and convergence
    hexapod-gym vector-speed [--ns 1 4 16] ...           the batched vector env vs the single env

``hexapod-gym COMMAND --help`` gives each command's options; ``hexapod-gym --version`` the
package version. A command whose optional dependencies are missing names the extra to install.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import time
from collections.abc import Iterator

import numpy as np

from hexapod_gym import __version__

#: Top-level module -> the extra of pyproject.toml that installs it.
EXTRA_OF_MODULE = {
    "stable_baselines3": "rl", "torch": "rl", "tensorboard": "rl", "tqdm": "rl", "rich": "rl",
    "dynamixel_sdk": "real", "serial": "real", "mcap": "real",
    "matplotlib": "plot",
    "ray": "cluster",
    "optuna": "tune", "cmaes": "tune",
}


def _positive_seconds(text: str) -> float:
    v = float(text)
    if not (v > 0 and np.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a positive number of seconds, got {text}")
    return v


def cmd_stand(args: argparse.Namespace) -> int:
    """Stand the simulated robot at the Appendix C pose and print its posture and foot forces."""
    from dataclasses import replace

    from hexapod_gym.backends.sim import GRAVITY_M_S2, SimBackend, SimConfig
    from hexapod_gym.control.posture import roll_pitch_from_quaternion
    from hexapod_gym.robot import geometry
    from hexapod_gym.robot.kinematics import forward_kinematics
    from hexapod_gym.robot.servo_map import ticks_to_radians
    from hexapod_gym.robot.urdf import TOTAL_MASS_KG

    cfg = replace(SimConfig(), gui=args.gui)
    t0 = time.perf_counter()
    with SimBackend(cfg, seed=args.seed) as robot:
        goal = robot.initial_goal_ticks
        print(f"PhantomX MK-II standing on flat ground, seed {args.seed}, "
              f"physics {cfg.physics_hz:g} Hz, control {1 / cfg.control_period_s:g} Hz")
        print(f"goal ticks (RR RM RF LR LM LF x coxa femur tibia): {goal.tolist()}")
        header = "  t [s]  height [mm]  roll [deg]  pitch [deg]  " + "  ".join(
            f"F_{n} [N]" for n in geometry.LEG_NAMES) + "  sum [N]"
        print(header)
        steps = round(args.seconds / cfg.control_period_s)
        every = max(1, round(0.5 / cfg.control_period_s))
        for i in range(steps):
            robot.write_goal_ticks(goal)
            robot.step()
            if (i + 1) % every == 0 or i == steps - 1:
                q = ticks_to_radians(robot.read_present_ticks()).reshape(6, 3)
                height = -forward_kinematics(q)[:, 2].mean()  # eq 5.19, all feet in contact
                roll, pitch = np.degrees(roll_pitch_from_quaternion(robot.read_imu().quaternion_wxyz))
                fz = robot.read_foot_forces_n()[:, 2]
                print(f"{robot.time_s:7.2f}  {1e3 * height:11.1f}  {roll:10.2f}  {pitch:11.2f}  "
                      + "  ".join(f"{f:8.2f}" for f in fz) + f"  {fz.sum():7.2f}")
        print(f"weight {TOTAL_MASS_KG * GRAVITY_M_S2:.2f} N; simulated {robot.time_s:.1f} s in "
              f"{time.perf_counter() - t0:.1f} s wall (including the 0.5 s settle)")
    return 0


@contextlib.contextmanager
def _prog(prog: str) -> Iterator[None]:
    """Run a command module's main with ``prog`` as ``sys.argv[0]``: argparse's default prog."""
    saved = sys.argv[:1]
    sys.argv[:1] = [prog]
    try:
        yield
    finally:
        sys.argv[:1] = saved


def _run(args: argparse.Namespace, rest: list[str]) -> int:
    """Dispatch to the command; a module the command needs that is missing -> its extra named."""
    prog = f"hexapod-gym {args.command}"
    try:
        if args.func is not None:
            return args.func(args)
        with _prog(prog):
            return importlib.import_module(args.module).main(rest) or 0
    except ModuleNotFoundError as exc:
        extra = EXTRA_OF_MODULE.get((exc.name or "").partition(".")[0])
        if extra is None:
            raise
        print(f"error: {prog} needs the {extra} extra: pip install 'hexapod_gym[{extra}]'",
              file=sys.stderr)
        return 2


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="hexapod-gym", description=__doc__.splitlines()[0])
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)
    st = sub.add_parser("stand", help="standing rollout on the simulator")
    st.add_argument("--seconds", type=_positive_seconds, default=3.0, help="[s], > 0")
    st.add_argument("--seed", type=int, default=0)
    st.add_argument("--gui", action="store_true", help="open the PyBullet GUI")
    st.set_defaults(func=cmd_stand)
    sp = sub.add_parser("speed", help="simulator speed benchmark", add_help=False)
    sp.set_defaults(func=None, module="hexapod_gym.perf.sim_speed")
    es = sub.add_parser("env-speed", help="PhantomXPosture-v0 speed, layer by layer",
                        add_help=False)
    es.set_defaults(func=None, module="hexapod_gym.perf.env_speed")
    vs = sub.add_parser("vector-speed", help="batched vector env vs single env, per robot",
                        add_help=False)
    vs.set_defaults(func=None, module="hexapod_gym.perf.vector_speed")
    cv = sub.add_parser("converge", help="physics-rate convergence study", add_help=False)
    cv.set_defaults(func=None, module="hexapod_gym.tools.converge")
    ro = sub.add_parser("rollout", help="run a policy on sim / emulated / real robot", add_help=False)
    ro.set_defaults(func=None, module="hexapod_gym.rollout.run")
    pl = sub.add_parser("plot", help="posture-vs-time figure of an MCAP rollout log", add_help=False)
    pl.set_defaults(func=None, module="hexapod_gym.rollout.log")
    idf = sub.add_parser("identify", help="plant identification: tripod see-saw on sim / "
                         "emulated / real robot", add_help=False)
    idf.set_defaults(func=None, module="hexapod_gym.identification.__main__")
    sc = sub.add_parser("scenario", help="run an experiment of the registry (the dissertation's "
                        "protocol)", add_help=False)
    sc.set_defaults(func=None, module="hexapod_gym.scenarios.__main__")
    bm = sub.add_parser("benchmark", help="compare policies on the dissertation's experiments",
                        add_help=False)
    bm.set_defaults(func=None, module="hexapod_gym.benchmark.cli")
    ev = sub.add_parser("evaluate", help="trained residual policies vs the classical controller",
                        add_help=False)
    ev.set_defaults(func=None, module="hexapod_gym.benchmark.evaluate")
    tr = sub.add_parser("train", help="train a residual policy (SB3)", add_help=False)
    tr.set_defaults(func=None, module="hexapod_gym.rl.cli")
    from hexapod_gym import tuning

    tu = sub.add_parser("tune", help="tune the classical controller's gains (Optuna)")
    tuning.add_arguments(tu)
    tu.set_defaults(func=tuning.main)
    args, rest = ap.parse_known_args(argv)
    if args.func is not None and rest:
        ap.error(f"unrecognized arguments: {' '.join(rest)}")
    return _run(args, rest)


if __name__ == "__main__":
    sys.exit(main())
