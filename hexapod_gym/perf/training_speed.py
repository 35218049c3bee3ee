"""PPO training throughput: env steps (decisions) per wall second *while learning*.

``hexapod-gym training-speed [--steps 4096] [--config train/ppo.yml]`` runs PPO with the
hyperparameters of the training config (``n_steps``, ``batch_size``, ``n_epochs``, network, the
residual policy class, VecNormalize, ActionRepeat 5) for ``--steps`` env steps per row, one row
after another in the same run, and prints decisions per wall second and the ratio to the first
row. Rows (2 robots unless said):

* ``SubprocVecEnv of single envs`` - how the shipped policy was trained (``gym.make`` per
  process through SB3's SubprocVecEnv; its rate: docs/results.md, "Performance");
* ``pipeline default`` - ``train/`` today: ``MultiProcessVecEnv``, 1 robot per process
  (:func:`hexapod_gym.rl.training.make_vec_env`);
* ``one process, batched`` - both robots in one batched vector env (the controller batched over
  the robots, :class:`hexapod_gym.envs.vector.PhantomXVectorEnv`) and PPO in the same process;
* ``2 processes x 2 robots`` - 4 robots (``n_envs`` 4 with the same ``n_steps``: a rollout
  holds twice the samples);
* ``MuJoCo: one process, 16 robots``, ``MuJoCo: 2 processes x 8 robots`` and ``2 processes x
  16 robots`` - the batched engine (``backend="mujoco"``: each worker's robots stepped at once
  by :class:`~hexapod_gym.backends.mujoco_batch.MujocoRobots`), 16 or 32 robots per env step
  (the same ``n_steps``: a 32-robot rollout holds twice the samples); the last is
  ``train/ppo_posture_tuned_mujoco.yml``'s layout, what ``make train`` runs;
* ``2 runs at once`` - two independent PPO runs (seeds 0 and 1) started together, each with the
  one-process batched layout of the shipped recipe (``train/ppo_posture_tuned.yml``:
  ``robots_per_process: 2``); the row is their summed decisions per wall second, the research
  loop's throughput when training seeds side by side (``make train SEEDS="0 1 2"``).

No evaluation or checkpoint callbacks: the time is rollouts and gradient updates only. The
machine is shared and noisy: compare rows of one run, not runs.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

from hexapod_gym import resources
from hexapod_gym._command import positive_int, standalone
from hexapod_gym.perf.timing import machine_summary

#: (row name, n_envs, robots per process, SB3's SubprocVecEnv of single envs, runs at once,
#: engine: the env's backend)
LAYOUTS: tuple[tuple[str, int, int, bool, int, str], ...] = (
    ("SubprocVecEnv of single envs (how ppo_residual was trained)", 2, 1, True, 1, "sim"),
    ("pipeline default: MultiProcessVecEnv, 1 robot per process", 2, 1, False, 1, "sim"),
    ("one process, batched vector env of 2 robots", 2, 2, False, 1, "sim"),
    ("2 processes x 2 robots (batched)", 4, 2, False, 1, "sim"),
    ("2 runs at once (seeds 0, 1), each a batched worker of 2 robots", 2, 2, False, 2, "sim"),
    ("MuJoCo: one process, 16 robots stepped at once", 16, 16, False, 1, "mujoco"),
    ("MuJoCo: 2 processes x 8 robots stepped at once", 16, 8, False, 1, "mujoco"),
    ("MuJoCo: 2 processes x 16 robots stepped at once (make train)", 32, 16, False, 1, "mujoco"),
)


def _vec_env(cfg, n_envs: int, robots_per_process: int, single_envs: bool, seed: int):
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from hexapod_gym.rl.training import make_vec_env
    from hexapod_gym.rl.wrappers import ActionRepeat

    if single_envs:
        import hexapod_gym.envs  # noqa: F401 - registers the env ids

        return sb3_make_vec_env(cfg.env_id, n_envs=n_envs, seed=seed, env_kwargs=cfg.env_kwargs,
                                vec_env_cls=SubprocVecEnv,
                                vec_env_kwargs={"start_method": "forkserver"},
                                wrapper_class=ActionRepeat,
                                wrapper_kwargs={"repeat": cfg.action_repeat})
    return make_vec_env(cfg.env_id, n_envs, seed, cfg.env_kwargs, True, cfg.action_repeat,
                        robots_per_process)


def measure_row(cfg, n_envs: int, robots_per_process: int, single_envs: bool, steps: int,
                seed: int = 0) -> float:
    """Decisions per wall second of PPO learning ``steps`` env steps on this layout."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from hexapod_gym.rl.residual_init import zero_action_layer
    from hexapod_gym.rl.training import set_learner_threads

    set_learner_threads(cfg.learner_threads)  # as the pipeline's train()
    env = _vec_env(cfg, n_envs, robots_per_process, single_envs, seed)
    try:
        if cfg.normalize:
            env = VecNormalize(env, norm_obs=True, norm_reward=True)
        model = PPO(cfg.policy_class_or_name(), env, seed=seed, device="cpu", verbose=0,
                    **cfg.algo_kwargs)
        zero_action_layer(model)
        model.learn(total_timesteps=1)  # warm-up: process start-up and one rollout + update
        done0, t0 = model.num_timesteps, time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        # whole rollouts: learn() runs until num_timesteps >= its target
        return (model.num_timesteps - done0) / (time.perf_counter() - t0)
    finally:
        env.close()


def _run_worker(cfg, n_envs: int, robots_per_process: int, single_envs: bool, steps: int,
                seed: int, barrier, queue) -> None:
    """One of several PPO runs measured at once: wait for the others, measure, report."""
    barrier.wait()
    queue.put(measure_row(cfg, n_envs, robots_per_process, single_envs, steps, seed))


def measure_concurrent(cfg, n_envs: int, robots_per_process: int, single_envs: bool,
                       steps: int, runs: int) -> float:
    """Summed decisions per wall second of ``runs`` PPO runs (seeds 0..runs-1) learning at the
    same time, each in its own (non-daemonic: it starts env workers) process."""
    import multiprocessing as mp
    import queue as queue_module

    ctx = mp.get_context("spawn")
    barrier, queue = ctx.Barrier(runs), ctx.Queue()
    procs = [ctx.Process(target=_run_worker, daemon=False,
                         args=(cfg, n_envs, robots_per_process, single_envs, steps, k,
                               barrier, queue)) for k in range(runs)]
    for p in procs:
        p.start()
    rates: list[float] = []
    try:
        while len(rates) < runs:
            try:
                rates.append(queue.get(timeout=1.0))
            except queue_module.Empty:
                # a run that died cannot report: stop at once instead of waiting for it
                bad = [p.exitcode for p in procs if p.exitcode not in (None, 0)]
                if bad or all(p.exitcode is not None for p in procs):
                    raise RuntimeError(f"a concurrent training run failed (exit codes "
                                       f"{[p.exitcode for p in procs]})") from None
    finally:
        for p in procs:
            p.join(timeout=60)
            if p.is_alive():
                p.terminate()
    return float(sum(rates))


def add_arguments(ap: argparse.ArgumentParser) -> None:
    """The options of ``hexapod-gym training-speed``."""
    ap.add_argument("--steps", type=positive_int, default=4096,
                    help="env steps (decisions) per row, after a warm-up")
    ap.add_argument("--config", type=Path, default=None,
                    help="hyperparameter YAML (default: the shipped train/ppo.yml)")
    ap.add_argument("--n-steps", type=positive_int, default=None,
                    help="override the config's n_steps per env (and cap batch_size by it)")
    ap.add_argument("--rows", type=positive_int, nargs="+", default=None, metavar="K",
                    help=f"only these rows (1..{len(LAYOUTS)})")


def run(args: argparse.Namespace) -> int:
    """``hexapod-gym training-speed``: print the table, exit status 0."""
    from hexapod_gym._command import UsageError
    from hexapod_gym.rl.hyperparams import load_config

    rows = args.rows or list(range(1, len(LAYOUTS) + 1))
    bad = [k for k in rows if not 1 <= k <= len(LAYOUTS)]
    if bad:
        raise UsageError(f"--rows {bad}: rows are 1..{len(LAYOUTS)}")
    cfg = load_config(args.config or resources.training_config_path("ppo"), "PhantomXPosture-v0",
                      "ppo")
    if args.n_steps is not None:
        kw = dict(cfg.algo_kwargs, n_steps=args.n_steps)
        kw["batch_size"] = min(int(kw.get("batch_size", 64)), args.n_steps)
        cfg = replace(cfg, algo_kwargs=kw)
    source = "/".join(Path(cfg.source).parts[-2:])  # e.g. train/ppo.yml: no machine path
    print(f"machine: {machine_summary()}; PPO ({source}, n_steps "
          f"{cfg.algo_kwargs.get('n_steps')}), {args.steps} env steps per row "
          f"after a warm-up, ActionRepeat {cfg.action_repeat}", flush=True)
    from hexapod_gym._tables import markdown_table

    table: list[list[str]] = []
    first = None
    for k in rows:
        name, n_envs, rpp, single, runs, engine = LAYOUTS[k - 1]
        row_cfg = cfg
        if engine != "sim":
            row_cfg = replace(cfg, env_kwargs={**cfg.env_kwargs, "backend": engine})
        if runs == 1:
            rate = measure_row(row_cfg, n_envs, rpp, single, args.steps)
        else:
            rate = measure_concurrent(row_cfg, n_envs, rpp, single, args.steps, runs)
        first = first or rate
        table.append([name, str(n_envs), f"{rate:.0f}", f"{rate / first:.2f}x"])
        # each row takes minutes: its figure as soon as it is measured, the table at the end
        print(f"row {k}: {name}: {rate:.0f} decisions / wall s", file=sys.stderr, flush=True)
    print(markdown_table(["layout", "robots per run", "decisions / wall s", "x row 1"], table))
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m hexapod_gym.perf.training_speed``: the same as ``hexapod-gym training-speed``."""
    return standalone(add_arguments, run, argv, prog="hexapod-gym training-speed",
                      description=__doc__.splitlines()[0])


if __name__ == "__main__":
    raise SystemExit(main())
