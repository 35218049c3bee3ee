"""Training: vectorised envs, VecNormalize, model selection on the validation pool, checkpoints,
resume.

``train(config, out_dir, seed)`` writes::

    out_dir/model.zip            final model
    out_dir/vecnormalize.pkl     its VecNormalize statistics (when normalize is on)
    out_dir/provenance.json      git commit, command, config, seed, steps, wall time, machine
    out_dir/best/                EvalCallback's best model (+ vecnormalize.pkl)
    out_dir/eval/evaluations.npz learning curve on the evaluation env
    out_dir/checkpoints/         periodic checkpoints with their VecNormalize statistics
    out_dir/tb/                  TensorBoard logs
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import (
    BaseCallback,
    CallbackList,
    CheckpointCallback,
    EvalCallback,
)
from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

from hexapod_gym.rl.hyperparams import ExperimentConfig
from hexapod_gym.rl.mixture import robot_group_names
from hexapod_gym.rl.provenance import git_commit, write_provenance
from hexapod_gym.rl.residual_init import zero_action_layer
from hexapod_gym.rl.wrappers import ActionRepeat

log = logging.getLogger(__name__)

ALGO_CLASSES: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}


def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    subprocess: bool = True,
    action_repeat: int = 1,
    robots_per_process: int = 1,
    groups: list[Any] | None = None,
) -> VecEnv:
    """``n_envs`` copies of ``env_id`` (``groups``: a task mixture's robot groups instead,
    :mod:`hexapod_gym.rl.mixture`; PhantomXPosture-v0 only).

    PhantomXPosture-v0 with n_envs > 1: the robots are stepped by batched vector envs
    (:func:`hexapod_gym.rl.vec_env.make_robot_vec_env`), ``robots_per_process`` robots in each
    of ceil(n_envs / robots_per_process) worker processes (one process in all when
    ``subprocess`` is False); robot j is seeded ``seed + j`` as SB3 seeds its envs, so each
    robot runs the single env's trajectory whatever the layout. Any other env (or n_envs = 1):
    SB3's SubprocVecEnv (processes when ``subprocess`` and n_envs > 1) or DummyVecEnv of
    Monitor-wrapped ``gym.make`` envs.
    """
    import hexapod_gym.envs  # noqa: F401 - registers PhantomXPosture-v0 in this and child processes

    if groups is not None and not _has_robot_vector_env(env_id):
        raise ValueError(f"a task mixture needs the robot vector env of PhantomXPosture-v0, "
                         f"not {env_id!r}")
    if (n_envs > 1 or groups is not None) and _has_robot_vector_env(env_id):
        from hexapod_gym.rl.vec_env import make_robot_vec_env

        return make_robot_vec_env(n_envs, seed, env_kwargs, robots_per_process, subprocess,
                                  action_repeat, groups=groups)
    vec_cls = SubprocVecEnv if subprocess and n_envs > 1 else DummyVecEnv
    kwargs = {"start_method": "forkserver"} if vec_cls is SubprocVecEnv else None
    wrapper = None
    if action_repeat > 1:
        wrapper, wrapper_kwargs = ActionRepeat, {"repeat": action_repeat}
    return sb3_make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs or {},
                            vec_env_cls=vec_cls, vec_env_kwargs=kwargs, wrapper_class=wrapper,
                            wrapper_kwargs=wrapper_kwargs if wrapper else None)


#: The vector entry point of PhantomXPosture-v0 (hexapod_gym/__init__.py registers it).
ROBOT_VECTOR_ENTRY_POINT = "hexapod_gym.envs.vector:PhantomXVectorEnv"


def _has_robot_vector_env(env_id: str) -> bool:
    """True for env ids registered with the batched robot vector env (PhantomXPosture-v0)."""
    try:
        spec = gym.spec(env_id)
    except gym.error.Error:
        return False
    return spec.vector_entry_point == ROBOT_VECTOR_ENTRY_POINT


class StopAfterWallTime(BaseCallback):
    """Stop ``learn`` after ``minutes`` of wall time (the model is then saved as usual)."""

    def __init__(self, minutes: float) -> None:
        super().__init__()
        if not (minutes > 0):
            raise ValueError(f"minutes must be > 0, got {minutes}")
        self.minutes = float(minutes)
        self.deadline = time.monotonic() + 60.0 * self.minutes

    def _on_training_start(self) -> None:
        # counted from the start of learning (rl_zoo3 builds its callbacks earlier)
        self.deadline = time.monotonic() + 60.0 * self.minutes

    def _on_step(self) -> bool:
        return time.monotonic() < self.deadline


class ProgressLines(BaseCallback):
    """A line on stderr at every ``percent`` % of ``total_timesteps``: the progress bar's
    stand-in where stderr is no terminal (a log file gets a few lines, not a redrawn bar)."""

    def __init__(self, total_timesteps: int, percent: int = 10, label: str = "train") -> None:
        super().__init__()
        self.total = max(1, int(total_timesteps))
        self.percent = int(percent)
        self.label = label
        self._next = self.percent
        self._start = 0
        self._t0 = time.monotonic()

    def _on_training_start(self) -> None:
        self._start = self.model.num_timesteps  # a resumed run counts from its checkpoint
        self._t0 = time.monotonic()

    def _on_step(self) -> bool:
        done = self.model.num_timesteps - self._start
        if 100 * done >= self._next * self.total:
            pct = min(100, 100 * done // self.total)
            log.info(f"{self.label}: {pct} % ({done}/{self.total} steps, "
                     f"{time.monotonic() - self._t0:.0f} s)")
            self._next = (pct // self.percent + 1) * self.percent
        return True


def set_learner_threads(n: int) -> None:
    """torch's intra-op threads in this (the learner's) process (``learner_threads`` of the
    config: see :class:`~hexapod_gym.rl.hyperparams.ExperimentConfig`)."""
    import torch

    torch.set_num_threads(int(n))


def checkpoint_vecnormalize_path(checkpoint: Path) -> Path:
    """The VecNormalize file beside a model: the one CheckpointCallback saves beside
    ``<prefix>_<N>_steps.zip`` (``<prefix>_vecnormalize_<N>_steps.pkl``), else
    ``vecnormalize.pkl`` (what :func:`train` writes beside ``model.zip`` and ``best/``)."""
    parts = checkpoint.stem.rsplit("_", 2)  # rl_model_1000_steps -> rl_model, 1000, steps
    if len(parts) == 3 and parts[2] == "steps" and parts[1].isdigit():
        return checkpoint.with_name(f"{parts[0]}_vecnormalize_{parts[1]}_steps.pkl")
    return checkpoint.with_name("vecnormalize.pkl")


def train(
    config: ExperimentConfig,
    out_dir: str | Path,
    seed: int = 0,
    total_timesteps: int | None = None,
    resume_from: str | Path | None = None,
    progress_bar: bool = True,
    subprocess: bool = True,
    device: str = "cpu",
    callbacks: list[BaseCallback] | None = None,
    provenance_extra: dict[str, Any] | None = None,
) -> BaseAlgorithm:
    """Train ``config`` from scratch (residual output layer zeroed) or resume a checkpoint.
    ``provenance_extra``: more entries of provenance.json (they replace the recorded ones, e.g.
    ``command`` for a run started as a Ray task on the driver's command line)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    steps = int(total_timesteps or config.n_timesteps)
    algo_cls = ALGO_CLASSES[config.algo]
    set_learner_threads(config.learner_threads)

    started_at = git_commit()  # the code that trains, whatever the checkout is at the end
    base_params = copy_base_params(config.env_kwargs, out)
    groups = config.robot_groups()
    env = make_vec_env(config.env_id, config.n_envs, seed, config.env_kwargs, subprocess,
                       config.action_repeat, config.robots_per_process, groups=groups)
    eval_kwargs = {**config.env_kwargs, **config.eval_env_kwargs}
    eval_env = make_vec_env(config.env_id, 1, seed + 10_000, eval_kwargs, subprocess=False,
                            action_repeat=config.action_repeat)
    if resume_from is not None:
        checkpoint = Path(resume_from)
        if not checkpoint.is_file():
            raise FileNotFoundError(f"checkpoint not found: {checkpoint}")
        if config.normalize:
            vn = checkpoint_vecnormalize_path(checkpoint)
            if not vn.is_file():
                vn = checkpoint.with_name("vecnormalize.pkl")
            if not vn.is_file():
                raise FileNotFoundError(f"no VecNormalize statistics beside {checkpoint}")
            env = VecNormalize.load(str(vn), env)
        model = algo_cls.load(str(checkpoint), env=env, device=device,
                              tensorboard_log=str(out / "tb"))
        reset_num_timesteps = False
    else:
        if config.normalize:
            env = VecNormalize(env, norm_obs=True, norm_reward=True)
        policy = config.policy_class_or_name()
        model = algo_cls(policy, env, seed=seed, device=device, verbose=0,
                         tensorboard_log=str(out / "tb"),
                         **_with_critic_only(policy, config.algo_kwargs, env))
        zero_action_layer(model)
        reset_num_timesteps = True
    if config.normalize:
        eval_env = VecNormalize(eval_env, norm_obs=True, norm_reward=False, training=False)

    per_env = max(1, config.n_envs)
    cb = [
        CheckpointCallback(save_freq=max(1, config.checkpoint_freq // per_env),
                           save_path=str(out / "checkpoints"), save_vecnormalize=config.normalize),
        EvalCallback(eval_env, best_model_save_path=str(out / "best"),
                     log_path=str(out / "eval"), eval_freq=max(1, config.eval_freq // per_env),
                     n_eval_episodes=config.n_eval_episodes, deterministic=True,
                     callback_on_new_best=_SaveVecNormalize(out / "best") if config.normalize
                     else None),
        EpisodeTermsLogger(robot_group_names(groups) if groups else None),
        *(callbacks or []),
    ]
    if config.max_wall_minutes is not None:
        cb.append(StopAfterWallTime(config.max_wall_minutes))
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=CallbackList(cb), progress_bar=progress_bar,
                reset_num_timesteps=reset_num_timesteps, tb_log_name=config.algo)
    wall = time.perf_counter() - t0
    model.save(str(out / "model.zip"))
    if config.normalize:
        model.get_vec_normalize_env().save(str(out / "vecnormalize.pkl"))
    write_provenance(out / "provenance.json", config=config.as_dict(), seed=seed,
                     total_timesteps=model.num_timesteps, wall_time_s=wall,
                     extra={"resumed_from": str(resume_from) if resume_from else None,
                            "steps_this_run": steps,
                            "base_params": base_params, **(provenance_extra or {})},
                     git=started_at)
    env.close()
    eval_env.close()
    return model


def _with_critic_only(policy: Any, algo_kwargs: dict[str, Any], env: VecEnv) -> dict[str, Any]:
    """``algo_kwargs`` with an asymmetric policy's ``critic_only`` ranges filled in from the
    env's privileged slices (:mod:`hexapod_gym.rl.asymmetric`), unless given."""
    from hexapod_gym.rl.asymmetric import AsymmetricResidualPPOPolicy, critic_only_ranges

    if not (isinstance(policy, type) and issubclass(policy, AsymmetricResidualPPOPolicy)):
        return algo_kwargs
    policy_kwargs = dict(algo_kwargs.get("policy_kwargs") or {})
    if "critic_only" not in policy_kwargs:
        slices = env.get_attr("observation_slices", [0])[0]
        policy_kwargs["critic_only"] = critic_only_ranges(slices)
    return {**algo_kwargs, "policy_kwargs": policy_kwargs}


def copy_base_params(env_kwargs: dict[str, Any], out: Path) -> str | None:
    """A residual trained on tuned gains (``controller_params`` naming a tuned classical policy,
    e.g. "classical_tuned"): copy its ``params.json`` into the run folder, so that the model
    folder says which controller it corrects (evaluate, ship and the rollout read it there).
    Returns where the gains came from (for the provenance), None for the dissertation's sets."""
    import shutil

    from hexapod_gym import resources
    from hexapod_gym.control.params_io import MODES, PARAMS_FILE, tuned_policy_dir

    base = env_kwargs.get("controller_params")
    if base is None or (isinstance(base, str) and base in MODES):
        return None
    if not isinstance(base, (str, Path)):
        raise TypeError(f"env_kwargs controller_params must be 'standing'/'walking' or a tuned "
                        f"policy's name or folder to be recorded, got {base!r}")
    folder = tuned_policy_dir(base)
    if folder is None:
        raise FileNotFoundError(f"controller_params {base!r}: no params.json at that path or "
                                f"under baselines/")
    shutil.copyfile(folder / PARAMS_FILE, out / PARAMS_FILE)
    try:
        return str(folder.resolve().relative_to(resources.data_root().resolve()))
    except (ValueError, FileNotFoundError):
        return folder.name


class EpisodeTermsLogger(BaseCallback):
    """TensorBoard beside SB3's defaults: every reward term and the posture metrics per episode.

    For each finished training episode: ``reward_terms/<term>`` (the term's sum over the episode,
    from the ``reward_*`` entries of the step infos - the env reports every active term) and
    ``posture/<metric>`` (each numeric scalar of the episode's ``episode_metrics``: RMS / max
    roll and pitch [deg], height error [m], fall, distance [m], ...). Values are averaged over
    the episodes that ended since the last dump and written with SB3's logger at its next dump
    (``record_mean``). ``group_names`` (one per robot: a task mixture's groups) adds the same
    per group, ``posture/<group>/<metric>`` and ``reward_terms/<group>/<term>``. A curriculum's
    episodes add their ladder level, ``curriculum/[<group>/]ladder_level``."""

    def __init__(self, group_names: list[str] | None = None) -> None:
        super().__init__()
        self._sums: list[dict[str, float]] = []
        self.group_names = list(group_names) if group_names is not None else None

    def _on_training_start(self) -> None:
        n = self.training_env.num_envs
        if self.group_names is not None and len(self.group_names) != n:
            raise ValueError(f"EpisodeTermsLogger: {len(self.group_names)} group names for "
                             f"{n} robots")
        self._sums = [{} for _ in range(n)]

    def _on_step(self) -> bool:
        infos = self.locals.get("infos") or []
        dones = self.locals.get("dones")
        for i, info in enumerate(infos):
            sums = self._sums[i]
            for k, v in info.items():
                if k.startswith("reward_") and np.isscalar(v):
                    sums[k] = sums.get(k, 0.0) + float(v)
            if dones is not None and bool(dones[i]):
                if info.get("ladder_level") is not None:  # a curriculum's episode
                    pre = "" if self.group_names is None else f"{self.group_names[i]}/"
                    self.logger.record_mean(f"curriculum/{pre}ladder_level",
                                            float(info["ladder_level"]))
                prefixes = [""] if self.group_names is None else ["", f"{self.group_names[i]}/"]
                for pre in prefixes:
                    for k, v in sums.items():
                        self.logger.record_mean(f"reward_terms/{pre}{k[len('reward_'):]}", v)
                    for k, v in (info.get("episode_metrics") or {}).items():
                        if isinstance(v, (bool, int, float, np.number)) and \
                                np.isfinite(float(v)):
                            self.logger.record_mean(f"posture/{pre}{k}", float(v))
                self._sums[i] = {}
        return True


class _SaveVecNormalize(BaseCallback):
    """Save the training VecNormalize statistics next to each new best model."""

    def __init__(self, folder: Path) -> None:
        super().__init__()
        self.folder = folder

    def _on_step(self) -> bool:
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
            vn.save(str(self.folder / "vecnormalize.pkl"))
        return True


def learning_curve(out_dir: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(timesteps, mean return, std return) of the evaluations EvalCallback logged."""
    path = Path(out_dir) / "eval" / "evaluations.npz"
    if not path.is_file():
        raise FileNotFoundError(f"no evaluations logged at {path}")
    data = np.load(path)
    return data["timesteps"], data["results"].mean(axis=1), data["results"].std(axis=1)


def make_env(env_id: str, **kwargs: Any) -> gym.Env:
    """gym.make with hexapod_gym registered."""
    import hexapod_gym.envs  # noqa: F401

    return gym.make(env_id, **kwargs)
