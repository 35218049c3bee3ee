"""``hexapod-gym`` command line: the project's entry points.

    hexapod-gym stand [--seconds 3] [--seed 0] [--gui]   standing rollout on the simulator
    hexapod-gym benchmark [--suite quick|full] ...       policies on the dissertation's experiments
    hexapod-gym scenario NAME [--mode both] ...          one dissertation experiment
    hexapod-gym train / evaluate ...                     residual RL (SB3) and its evaluation
    hexapod-gym ladder --levels 0-7 ...                  policies over the terrain ladder
    hexapod-gym terrain export|info NAME ...             STL / cut list / roughness of a terrain
    hexapod-gym tune [--n-trials 100] [--workers 2] ...  Optuna tuning of the classical gains
    hexapod-gym rollout / plot ...                       sim, emulated or real robot; MCAP logs
    hexapod-gym identify [--backend sim|emulated|real]   plant identification (tripod see-saw)
    hexapod-gym identify-plant [--trials 50] ...         plants the dissertation's figures allow
    hexapod-gym speed / env-speed / throughput ...       simulator and env speed
    hexapod-gym converge ...                             physics-rate convergence study
    hexapod-gym vector-speed [--ns 1 4 16] ...           the batched vector env vs the single env
    hexapod-gym sim2sim [--quick] [--single] ...         the scenarios in PyBullet vs MuJoCo
    hexapod-gym where [--config NAME | --policy NAME]    paths of the packaged configs, policies

``hexapod-gym COMMAND --help`` gives each command's options; ``hexapod-gym --version`` the
package version. A command whose optional dependencies are missing names the extra to install.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
import types
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from hexapod_gym import __version__, resources
from hexapod_gym._command import execute, non_negative_int, positive_float

#: Top-level module -> the extra of pyproject.toml that installs it.
EXTRA_OF_MODULE = {
    "stable_baselines3": "rl", "torch": "rl", "tensorboard": "rl", "tqdm": "rl", "rich": "rl",
    "dynamixel_sdk": "real", "serial": "real", "mcap": "real",
    "matplotlib": "plot",
    "ray": "cluster",
    "mujoco": "mujoco",
    "optuna": "tune", "cmaes": "tune",
}


def add_stand_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym stand``."""
    ap.add_argument("--seconds", type=positive_float, default=3.0, help="[s], > 0")
    ap.add_argument("--seed", type=non_negative_int, default=0, help="run seed (sensor noise)")
    ap.add_argument("--gui", action="store_true", help="open the PyBullet GUI")


def cmd_stand(args: argparse.Namespace) -> int:
    """Stand the simulated robot at the Appendix C pose and print its posture and foot forces."""
    from dataclasses import replace

    from hexapod_gym.backends.config import GRAVITY_M_S2, SimConfig
    from hexapod_gym.backends.sim import SimBackend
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


def add_where_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym where``."""
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--config", metavar="NAME",
                   help="print only the path of this packaged training config (e.g. ppo), for "
                        "rl_zoo3's -conf")
    g.add_argument("--policy", metavar="NAME",
                   help="print only the folder of this shipped policy (e.g. ppo_residual)")


def cmd_where(args: argparse.Namespace) -> int:
    """Print where the package's data is: the URDF, the training configs (``hexapod-gym train
    --config NAME``; their paths are what rl_zoo3's ``-conf`` takes from an installed wheel)
    and the shipped policies (``--policies NAME``); or one path (``--config``, ``--policy``)."""
    from hexapod_gym._command import UsageError

    try:
        if args.config is not None:
            print(resources.training_config_path(args.config))
            return 0
        if args.policy is not None:
            folder = resources.baselines_dir() / args.policy
            if not (folder / "provenance.json").is_file():
                raise FileNotFoundError(f"no shipped policy {args.policy!r} in "
                                        f"{resources.baselines_dir()}; shipped: "
                                        f"{', '.join(_shipped()) or 'none'}")
            print(folder)
            return 0
    except FileNotFoundError as exc:
        raise UsageError(str(exc)) from None
    root = resources.data_root()
    layout = "source checkout" if resources.source_root() == root else "installed package data"
    print(f"hexapod_gym {__version__}: {resources.package_dir()}")
    print(f"data ({layout}): {root}")
    print(f"URDF: {resources.urdf_path()}")
    print("training configs (hexapod-gym train --config NAME; rl_zoo3 -conf PATH):")
    for name in resources.training_config_names():
        print(f"  {name:<22} {resources.training_config_path(name)}")
    print("shipped policies (--policies NAME; hexapod-gym rollout --policy NAME):")
    for name in _shipped():
        folder = resources.baselines_dir() / name
        kind = "trained model" if (folder / "model.zip").is_file() else "tuned gains"
        print(f"  {name:<22} {folder} ({kind})")
    return 0


def _shipped() -> list[str]:
    """Folders of baselines/ with a provenance.json: trained models and tuned gains."""
    base = resources.baselines_dir()
    return sorted(d.name for d in base.iterdir() if (d / "provenance.json").is_file()) \
        if base.is_dir() else []


#: command -> (module with add_arguments and run, one-line help). Only the module of the
#: command given is imported (a command's heavy or optional dependencies cost nothing to the
#: others); "" is this module (:data:`LOCAL_COMMANDS`: ``stand``, ``where``).
COMMANDS: dict[str, tuple[str, str]] = {
    "stand": ("", "standing rollout on the simulator"),
    "benchmark": ("hexapod_gym.benchmark.cli", "compare policies on the dissertation's experiments"),
    "evaluate": ("hexapod_gym.benchmark.evaluate",
                 "trained residual policies vs the classical controller on the test set"),
    "scenario": ("hexapod_gym.scenarios.__main__",
                 "run an experiment of the registry (the dissertation's protocol)"),
    "train": ("hexapod_gym.rl.cli", "train a residual policy (SB3)"),
    "rollout": ("hexapod_gym.rollout.run", "run a policy on sim / emulated / real robot"),
    "plot": ("hexapod_gym.rollout.log", "posture-vs-time figure of an MCAP rollout log"),
    "identify": ("hexapod_gym.identification.__main__",
                 "plant identification: tripod see-saw on sim / emulated / real robot"),
    "identify-plant": ("hexapod_gym.identification.plant_search",
                       "search the plants the dissertation's measured figures allow (Optuna)"),
    "speed": ("hexapod_gym.perf.sim_speed", "simulator speed benchmark"),
    "env-speed": ("hexapod_gym.perf.env_speed", "PhantomXPosture-v0 speed, layer by layer"),
    "throughput": ("hexapod_gym.perf.throughput",
                   "sim s / wall s and decisions / s, bare PyBullet to the batched env"),
    "tune": ("hexapod_gym.tuning.cli",
             "tune the classical controller's gains (Optuna, on the training terrain pool)"),
    "training-speed": ("hexapod_gym.perf.training_speed",
                       "PPO training throughput: decisions per wall second while learning"),
    "vector-speed": ("hexapod_gym.perf.vector_speed",
                     "batched vector env vs single env, per robot"),
    "converge": ("hexapod_gym.tools.converge", "physics-rate convergence study"),
    "ladder": ("hexapod_gym.benchmark.ladder", "policies over the terrain ladder, level by level"),
    "terrain": ("hexapod_gym.terrain.cli", "terrain export (STL, cut list) and roughness info"),
    "sim2sim": ("hexapod_gym.benchmark.sim2sim",
                "the dissertation's scenarios in PyBullet and MuJoCo side by side"),
    "where": ("", "where the packaged training configs, shipped policies and URDF are"),
}
#: The commands defined in this module: name -> (add_arguments, run).
LOCAL_COMMANDS = {"stand": (add_stand_arguments, cmd_stand), "where": (add_where_arguments, cmd_where)}


def _missing_extra(exc: ModuleNotFoundError, prog: str) -> int:
    """One line naming the extra that installs the missing module (exit 2); else re-raise."""
    extra = EXTRA_OF_MODULE.get((exc.name or "").partition(".")[0])
    if extra is None:
        raise exc
    print(f"error: {prog} needs the {extra} extra: pip install 'hexapod_gym[{extra}]'",
          file=sys.stderr)
    return 2


def _chosen_command(argv: list[str]) -> str | None:
    """The command named in ``argv`` (the first argument that is not an option)."""
    for a in argv:
        if not a.startswith("-"):
            return a if a in COMMANDS else None
    return None


def build_parser(command: str | None = None) -> tuple[argparse.ArgumentParser, dict]:
    """The ``hexapod-gym`` parser with a subparser per command; ``command``'s is filled by its
    module's ``add_arguments`` (the others only carry their help line). Returns the parser and
    the subparsers by name. Raises ModuleNotFoundError when ``command``'s module needs a
    missing extra."""
    ap = argparse.ArgumentParser(
        prog="hexapod-gym", description="PhantomX MK-II posture control: simulate, benchmark, train, "
        "evaluate and run on the robot. hexapod-gym COMMAND --help gives the options of each.")
    ap.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    # dest is no option name of any command (rollout has --command)
    sub = ap.add_subparsers(dest="hexapod_gym_command", required=True, metavar="COMMAND")
    parsers = {name: sub.add_parser(name, help=help_, description=help_)
               for name, (_, help_) in COMMANDS.items()}
    if command is not None:
        module_name = COMMANDS[command][0]
        if module_name:
            module = importlib.import_module(module_name)
            add_arguments, run = module.add_arguments, module.run
        else:
            add_arguments, run = LOCAL_COMMANDS[command]
        add_arguments(parsers[command])
        parsers[command].set_defaults(run=run)
    return ap, parsers


class _Deferred(types.ModuleType):
    """Stands in for a module in ``sys.modules`` until one of its attributes is read; then it
    imports the module, takes over its namespace and hands it the attribute."""

    def __getattr__(self, attr: str):
        name = self.__name__
        if sys.modules.get(name) is self:
            del sys.modules[name]
        real = importlib.import_module(name)
        self.__dict__.update(real.__dict__)
        return getattr(real, attr)


#: Engines whose import prints (PyBullet's C extension writes its build banner to stdout).
DEFERRED_FOR_HELP = ("pybullet",)


@contextmanager
def _engines_deferred(enabled: bool) -> Iterator[None]:
    """While building a parser for ``--help``, modules that import an engine at the top get a
    stand-in for it (:class:`_Deferred`): a help text uses no engine, so none is imported and
    its banner stays out of the help. Whatever touches the engine later imports it then."""
    placed = []
    if enabled:
        for name in DEFERRED_FOR_HELP:
            if name not in sys.modules:
                sys.modules[name] = _Deferred(name)
                placed.append(name)
    try:
        yield
    finally:
        for name in placed:  # an untouched stand-in leaves sys.modules as it found it
            if isinstance(sys.modules.get(name), _Deferred):
                del sys.modules[name]


def _wants_help(argv: list[str]) -> bool:
    """-h or --help among the arguments (before a ``--``)."""
    head = argv[:argv.index("--")] if "--" in argv else argv
    return any(a in ("-h", "--help") for a in head)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = _chosen_command(argv)
    prog = f"hexapod-gym {command}"
    with _engines_deferred(_wants_help(argv)):
        try:
            ap, parsers = build_parser(command)
        except ModuleNotFoundError as exc:
            return _missing_extra(exc, prog)
        args = ap.parse_args(argv)
    name = args.hexapod_gym_command
    own = argv[argv.index(name) + 1:]
    try:
        return execute(parsers[name], args.run, args, own)
    except ModuleNotFoundError as exc:
        return _missing_extra(exc, prog)


if __name__ == "__main__":
    sys.exit(main())
