"""``hexapod-gym train``: train a residual policy from an rl-zoo style config.

    hexapod-gym train --algo ppo --env PhantomXPosture-v0 --seed 0 [--timesteps N]
                      [--config train/ppo.yml] [--out runs/ppo_seed0] [--resume CKPT.zip]
                      [--n-envs 2] [--no-progress]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from hexapod_gym import resources
from hexapod_gym._command import non_negative_int, positive_float, positive_int, standalone


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym train``."""
    ap.add_argument("--algo", default="ppo", choices=["ppo", "sac"])
    ap.add_argument("--env", default="PhantomXPosture-v0")
    ap.add_argument("--config", type=Path, default=None,
                    help="hyperparameter YAML (default: train/<algo>.yml)")
    ap.add_argument("--seed", type=non_negative_int, default=0)
    ap.add_argument("--timesteps", type=positive_int, default=None, help="override n_timesteps")
    ap.add_argument("--n-envs", type=positive_int, default=None, help="override n_envs")
    ap.add_argument("--robots-per-process", type=positive_int, default=None,
                    help="override robots_per_process (robots stepped by one batched vector "
                         "env per worker process)")
    ap.add_argument("--max-wall-minutes", type=positive_float, default=None,
                    help="override the wall-time stop (StopAfterWallTime) [min]")
    ap.add_argument("--out", type=Path, default=None, help="run folder (default runs/<algo>_seed<N>)")
    ap.add_argument("--resume", type=Path, default=None, help="checkpoint .zip to continue from")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.rl.cli``: the same as ``hexapod-gym train``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym train",
                      description=__doc__.splitlines()[0])


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym train``: train, save model, VecNormalize and provenance in the run folder."""
    from hexapod_gym.rl.hyperparams import load_config
    from hexapod_gym.rl.training import train

    cfg_path = args.config or resources.training_config_path(args.algo)
    cfg = load_config(cfg_path, args.env, args.algo)
    if args.n_envs is not None:
        cfg = replace(cfg, n_envs=args.n_envs)
    if args.max_wall_minutes is not None:
        cfg = replace(cfg, max_wall_minutes=args.max_wall_minutes)
    if args.robots_per_process is not None:
        cfg = replace(cfg, robots_per_process=args.robots_per_process)
    out = args.out or Path("runs") / f"{args.algo}_seed{args.seed}"
    print(f"training {cfg.algo} on {cfg.env_id} for {args.timesteps or cfg.n_timesteps} steps "
          f"with {cfg.n_envs} envs ({cfg.robots_per_process} per process), seed {args.seed} -> {out}", flush=True)
    model = train(cfg, out, seed=args.seed, total_timesteps=args.timesteps,
                  resume_from=args.resume, progress_bar=not args.no_progress)
    print(f"done: {model.num_timesteps} steps; model, VecNormalize and provenance in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
