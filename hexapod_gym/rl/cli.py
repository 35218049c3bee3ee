"""``hexapod-gym train``: train a residual policy from an rl-zoo style config.

    hexapod-gym train --algo ppo --env PhantomXPosture-v0 --seed 0 [--timesteps N]
                      [--config ppo_posture_tuned | --config my.yml] [--out runs/ppo_seed0]
                      [--resume CKPT.zip] [--n-envs 2] [--no-progress]
    hexapod-gym train --seeds 0-9 [--ray-address ADDR] [--out runs/ppo_seeds0-9] ...

``--seeds`` (a list or ranges: ``0-9``, ``0,1,2``) trains one run per seed into
``<out>/seed<k>``, one after another here, or with ``--ray-address`` one Ray task per seed with
the CPUs of its vector env (:mod:`hexapod_gym.rl.seeds`); a summary of every seed's folder,
steps, wall time and evaluation reward ends it (``<out>/seeds.md``, ``seeds.json``).

``--config`` takes a YAML path or the name of a packaged config (``hexapod-gym where`` lists
them and prints their paths, which rl_zoo3's ``-conf`` takes from an installed wheel).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from hexapod_gym import resources
from hexapod_gym._cluster import add_ray_address, require_ray, workers_text
from hexapod_gym._command import (
    UsageError,
    non_negative_int,
    positive_float,
    positive_int,
    standalone,
    writable_folder,
)


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym train``."""
    ap.add_argument("--algo", default="ppo", choices=["ppo", "sac"],
                    help="SB3 algorithm (default ppo)")
    ap.add_argument("--env", default="PhantomXPosture-v0",
                    help="env id: the config's entry that is trained (default PhantomXPosture-v0)")
    ap.add_argument("--config", type=Path, default=None,
                    help="hyperparameter YAML: a path, or a packaged config's name (ppo, "
                         "ppo_posture, ppo_posture_tuned, sac; see hexapod-gym where); "
                         "default: the packaged <algo>")
    ap.add_argument("--seed", type=non_negative_int, default=None,
                    help="seed of the run (robot j of the vector env gets seed + j; default 0)")
    ap.add_argument("--seeds", default=None, metavar="LIST",
                    help="one run per seed instead, e.g. 0-9 or 0,1,2, into --out/seed<k> "
                         "(default --out runs/<algo>_seeds<LIST>), then one summary")
    add_ray_address(ap, "training run(s): one task per seed, with the CPUs of its n_envs")
    ap.add_argument("--timesteps", type=positive_int, default=None, help="override n_timesteps")
    ap.add_argument("--n-envs", type=positive_int, default=None, help="override n_envs")
    ap.add_argument("--robots-per-process", type=positive_int, default=None,
                    help="override robots_per_process (robots stepped by one batched vector "
                         "env per worker process)")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="override one of the config's env_kwargs (repeatable; VALUE is read "
                         "as YAML, e.g. observation_history=5 or domain_randomization="
                         "'{command_latency_steps: [0, 5]}'); the evaluation env gets it too "
                         "unless the config's eval_env_kwargs set that key")
    ap.add_argument("--max-wall-minutes", type=positive_float, default=None,
                    help="override the wall-time stop (StopAfterWallTime) [min]")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/<algo>_seed<N>)")
    ap.add_argument("--resume", type=Path, default=None, help="checkpoint .zip to continue from")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bar (drawn only when stderr is a terminal; otherwise a "
                         "line every 10 %%)")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.rl.cli``: the same as ``hexapod-gym train``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym train",
                      description=__doc__.splitlines()[0])


def config_path(config: str | Path | None, algo: str) -> Path:
    """The YAML that ``--config`` names: an existing file, else a packaged config of that name
    (``ppo`` or ``ppo.yml``: :func:`hexapod_gym.resources.training_config_path`); None: the
    packaged ``<algo>``. UsageError when it is neither."""
    if config is None:
        return resources.training_config_path(algo)
    path = Path(config)
    if path.is_file():
        return path
    if path.parent == Path(".") and path.suffix in ("", ".yml"):
        try:
            return resources.training_config_path(path.name)
        except FileNotFoundError:
            pass
    raise UsageError(f"--config {config}: no such file, and no packaged config of that name "
                     f"(packaged: {', '.join(resources.training_config_names()) or 'none'})")


def env_kwarg_overrides(pairs: list[str], env_kwargs: dict) -> dict:
    """``env_kwargs`` with the ``--env-kwarg KEY=VALUE`` pairs over them, each VALUE read as
    YAML; UsageError naming a pair without ``=``, a value that is no YAML, or a result the env
    would refuse (an option it does not have, a bad value: checked as the env checks it,
    :class:`~hexapod_gym.envs.config.EnvConfig`)."""
    import yaml

    from hexapod_gym.envs.config import EnvConfig

    out = dict(env_kwargs)
    for pair in pairs:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"--env-kwarg {pair!r}: give KEY=VALUE")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise UsageError(f"--env-kwarg {pair!r}: VALUE is not YAML ({exc})") from None
    try:
        EnvConfig.from_kwargs(**out)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"--env-kwarg: {exc}") from None
    return out


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym train``: train, save model, VecNormalize and provenance in the run folder.
    Every input is checked (config, env entry, checkpoint, run folder) before training starts."""
    import yaml

    from hexapod_gym.rl.hyperparams import load_config
    from hexapod_gym.rl.training import ProgressLines, train  # the rl extra, before any check

    if args.seeds is not None and args.seed is not None:
        raise UsageError("--seed and --seeds: give one seed or a list of them, not both")
    if args.seeds is not None and args.resume is not None:
        raise UsageError("--resume continues one run: it does not go with --seeds")
    cfg_path = config_path(args.config, args.algo)
    try:
        cfg = load_config(cfg_path, args.env, args.algo)
    except (FileNotFoundError, KeyError, TypeError, ValueError, yaml.YAMLError) as exc:
        raise UsageError(str(exc.args[0] if isinstance(exc, KeyError) else exc)) from None
    if args.env_kwarg:
        cfg = replace(cfg, env_kwargs=env_kwarg_overrides(args.env_kwarg, cfg.env_kwargs))
    if args.n_envs is not None:
        cfg = replace(cfg, n_envs=args.n_envs)
    if args.max_wall_minutes is not None:
        cfg = replace(cfg, max_wall_minutes=args.max_wall_minutes)
    if args.robots_per_process is not None:
        cfg = replace(cfg, robots_per_process=args.robots_per_process)
    try:
        cfg.robot_groups()  # a task mixture still adds up after the overrides
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.resume is not None and not args.resume.is_file():
        raise UsageError(f"--resume {args.resume}: no such checkpoint")
    if args.seeds is not None:
        return _run_seeds(args, cfg)
    require_ray(args.ray_address)
    seed = 0 if args.seed is None else args.seed
    out = writable_folder(args.out or Path("runs") / f"{args.algo}_seed{seed}",
                          "--out" if args.out is not None else "--out not given, and the default")
    steps = args.timesteps or cfg.n_timesteps
    print(f"training {cfg.algo} on {cfg.env_id} for {steps} steps "
          f"with {cfg.n_envs} envs ({cfg.robots_per_process} per process), seed {seed} -> {out}"
          + (f" as a Ray task (cluster {args.ray_address})" if args.ray_address else ""),
          flush=True)
    if args.ray_address is not None:
        from hexapod_gym.rl.seeds import SeedRun, command_line, train_seeds

        run_ = SeedRun(cfg, out, seed, args.timesteps, _progress(args, ray=True),
                       command_line(getattr(args, "command_argv", [])), args.resume)
        rec = train_seeds([run_], args.ray_address)[0]
        print(f"done: {rec['steps']} steps on {rec['host']}; model, VecNormalize and "
              f"provenance in {out}")
        return 0
    progress = _progress(args)
    lines = [ProgressLines(steps)] if progress == "lines" else []
    model = train(cfg, out, seed=seed, total_timesteps=args.timesteps,
                  resume_from=args.resume, progress_bar=progress == "bar", callbacks=lines)
    print(f"done: {model.num_timesteps} steps; model, VecNormalize and provenance in {out}")
    return 0


def _progress(args: argparse.Namespace, ray: bool = False) -> str:
    """"bar" on a terminal (not in a Ray task: its output is forwarded, not drawn), "lines"
    otherwise, "none" with --no-progress."""
    if args.no_progress:
        return "none"
    return "bar" if sys.stderr.isatty() and not ray else "lines"


def _run_seeds(args: argparse.Namespace, cfg) -> int:
    """``--seeds``: every seed's run folder checked, then the runs, then the summary."""
    import time

    from hexapod_gym.rl.seeds import SeedRun, command_line, train_seeds, write_summary
    from hexapod_gym.terrain.seeds import format_seeds, parse_seeds

    try:
        seeds = parse_seeds(args.seeds)
    except (TypeError, ValueError) as exc:
        raise UsageError(f"--seeds: {exc}") from None
    if any(s < 0 for s in seeds):
        raise UsageError(f"--seeds: seeds must be >= 0, got {format_seeds(seeds)}")
    require_ray(args.ray_address)
    base = writable_folder(args.out or Path("runs") / f"{args.algo}_seeds{format_seeds(seeds)}",
                           "--out" if args.out is not None else
                           "--out not given, and the default")
    folders = [writable_folder(base / f"seed{s}", "--out") for s in seeds]
    steps = args.timesteps or cfg.n_timesteps
    where = ("one after another here" if args.ray_address is None else
             workers_text(len(seeds), args.ray_address))
    print(f"training {cfg.algo} on {cfg.env_id} for {steps} steps with {cfg.n_envs} envs, "
          f"seeds {format_seeds(seeds)} ({len(seeds)} runs, {where}) -> {base}/seed<k>",
          flush=True)
    command = command_line(getattr(args, "command_argv", []))
    progress = _progress(args, ray=args.ray_address is not None)
    runs = [SeedRun(cfg, folder, s, args.timesteps, progress, command)
            for s, folder in zip(seeds, folders)]
    t0 = time.perf_counter()
    records = train_seeds(runs, args.ray_address)
    wall = time.perf_counter() - t0
    header = (f"`{command}`: {cfg.algo} on {cfg.env_id}, {steps} steps per seed, "
              f"{len(seeds)} seeds in {wall:.0f} s wall on {where}.")
    summary = write_summary(base, records, header)
    print(summary.read_text(), end="")
    print(f"summary: {summary}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
