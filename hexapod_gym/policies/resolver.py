"""The one resolver of policy names: what a name means for the benchmark, evaluate, the ladder,
the tuner and the rollout on the robot.

A policy is named by a string:

* ``uncompensated`` and ``classical``: the dissertation's gait without and with posture control
  (Tables 7.1-7.4 gains, zero residual);
* a folder given by path, or the name of a folder under ``baselines/`` (the shipped policies,
  :func:`hexapod_gym.resources.baselines_dir`), holding

  - a trained residual model (``model.zip``, ``vecnormalize.pkl``, ``provenance.json``, as
    :mod:`hexapod_gym.rl.training` writes them): the classical controller with the model's foot
    z corrections; when the model was trained on tuned gains it runs on *those* gains (the
    folder's ``params.json``, which training copies there, else the tuned policy its
    provenance names). A model folder wins over a ``params.json`` beside it: the folder is the
    model, the file its base controller;
  - or a tuned classical controller (``params.json`` of ``hexapod-gym tune``, zero residual);

  a model folder may also hold ``deploy.json``, how the model is deployed:
  ``{"residual_modes": ["walking"]}`` gates the residual to the controller modes named (the
  rest run the base controller, zero residual: :attr:`PolicySpec.residual_modes`);

* the path of a model ``.zip`` (for example ``run/best/best_model.zip``: its statistics beside
  it, its provenance beside or one folder up).

:func:`resolve` checks the name and every file it needs before anything is simulated or moved,
and returns a :class:`PolicySpec`; a name that means nothing is a :class:`PolicyNotFound`, a
file that is there but unusable a :class:`PolicyLoadError`, each one line saying why.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hexapod_gym import resources
from hexapod_gym.control.params import PostureParams
from hexapod_gym.control.params_io import MODES as CONTROLLER_MODES
from hexapod_gym.control.params_io import (
    PARAMS_FILE,
    named_params,
    read_params_file,
    read_residual_modes,
    tuned_policy_dir,
)

BUILTIN = ("uncompensated", "classical")
#: Where shipped policies live: the repository's ``baselines/`` folder (installed: package data).
BASELINES_DIR = resources.baselines_dir()
#: The file names a trained model folder holds (rl.training).
MODEL_FILE = "model.zip"
PROVENANCE_FILE = "provenance.json"


class PolicyLoadError(ValueError):
    """A policy that cannot be used as named; the message says why."""


class PolicyNotFound(PolicyLoadError, FileNotFoundError):
    """A policy name that is neither built in nor a policy folder or file."""


@dataclass(frozen=True)
class PolicySpec:
    """A resolved policy.

    label: its name in reports (a trained model's: its folder's name). kind: "uncompensated",
    "classical" or "trained". path: the policy's folder (None: built in). model_zip: a trained
    model's zip. action_repeat: control periods per decision (trained: the provenance's).
    params_file: the ``params.json`` of the tuned gains it runs on (None: the dissertation's).
    training_env_kwargs: a trained model's training ``env_kwargs`` (``{}`` otherwise).
    residual_modes: the controller modes ("standing" / "walking", the task's parameter set) in
    which a trained model's residual acts; in the others the policy is its base controller with
    the zero residual, bit for bit (default both; a folder's ``deploy.json`` narrows it).
    """

    label: str
    kind: str
    path: Path | None = None
    action_repeat: int = 1
    params_file: Path | None = None
    model_zip: Path | None = None
    provenance_path: Path | None = None
    training_env_kwargs: dict[str, Any] | None = None
    residual_modes: tuple[str, ...] = CONTROLLER_MODES

    def acts_in(self, mode: str) -> bool:
        """Whether the model's residual acts in controller ``mode`` ("standing" / "walking");
        True for the built-in and tuned policies (whose residual is zero anyway)."""
        if mode not in CONTROLLER_MODES:
            raise ValueError(f"controller mode must be one of {CONTROLLER_MODES}, got {mode!r}")
        return self.kind != "trained" or mode in self.residual_modes

    @property
    def controller_mode(self) -> str:
        return "uncompensated" if self.kind == "uncompensated" else "compensated"

    def params(self, mode: str) -> PostureParams | str:
        """The parameter set this policy's controller runs in controller ``mode`` ("standing"
        / "walking"): the tuned set of its ``params.json``, else the mode's name (the
        dissertation's set)."""
        if self.params_file is None:
            return mode
        return named_params(self.params_file, mode)

    def env_overrides(self, env_kwargs: dict[str, Any]) -> dict[str, Any]:
        """Keyword arguments this policy adds to ``PhantomXPosture-v0``'s: the controller mode,
        the tuned parameter set of the task's mode, and for a trained model the residual bound
        and the observation history it was trained with."""
        from hexapod_gym.episode.experiments import get_experiment

        out: dict[str, Any] = {"controller_mode": self.controller_mode}
        if self.params_file is not None:
            mode = get_experiment(env_kwargs.get("task", "walk_table_e1")).episodic.params
            out["controller_params"] = self.params(mode)
        trained = self.training_env_kwargs or {}
        for option in ("residual_limit_m", "observation_history", "privileged_observations",
                       "privileged_plant"):
            if option in trained:
                out[option] = trained[option]
        return out


#: Task names that older provenance files record, renamed since (a file is read as it was
#: written; the env itself no longer takes the old names).
PROVENANCE_TASK_RENAMES = {"walk": "walk_table_e1", "walk_blocks": "walk_table_e1"}


def resolve(name: str | Path) -> PolicySpec:
    """The :class:`PolicySpec` a policy name or path stands for (module docstring)."""
    name = str(name)
    if name in BUILTIN:
        return PolicySpec(name, name)
    candidates = [Path(name)]
    if not Path(name).is_absolute():
        candidates.append(resources.baselines_dir() / name)  # looked up now: checkout or wheel
    for c in candidates:
        if c.is_file() and c.suffix.lower() == ".zip":
            return _trained(c, c.parent)
        if c.is_dir() and (c / MODEL_FILE).is_file():
            return _trained(c / MODEL_FILE, c)
        tuned = tuned_policy_dir(c) if c.exists() else None
        if tuned is not None:
            params_file = tuned / PARAMS_FILE
            _check_params(params_file)
            return PolicySpec(tuned.name, "classical", tuned, params_file=params_file)
        if c.is_dir():
            raise PolicyLoadError(f"{c}: a folder, but it holds no {MODEL_FILE} (a trained "
                                  f"model) and no {PARAMS_FILE} (tuned gains)")
        if c.is_file():
            raise PolicyLoadError(f"{c}: unsupported policy file type {c.suffix or '(none)'!r}; "
                                  f"supported: a model '.zip' or a folder")
    raise PolicyNotFound(
        f"policy {name!r}: not one of {BUILTIN}, and no such file or folder (no model.zip or "
        f"params.json at {' or '.join(str(c) for c in candidates)})")


def _check_params(path: Path) -> None:
    try:
        read_params_file(path)
    except ValueError as exc:
        raise PolicyLoadError(str(exc)) from None


def _trained(zip_path: Path, folder: Path) -> PolicySpec:
    """A trained model's spec: its provenance (beside the zip or one folder up), action repeat
    and the gains it was trained on."""
    prov = next((d / PROVENANCE_FILE for d in (zip_path.parent, zip_path.parent.parent)
                 if (d / PROVENANCE_FILE).is_file()), None)
    repeat, env_kwargs = 1, {}
    params_file = None
    if prov is not None:
        try:
            config = json.loads(prov.read_text())["config"]
            env_kwargs = dict(config.get("env_kwargs") or {})
            if env_kwargs.get("task") in PROVENANCE_TASK_RENAMES:
                env_kwargs["task"] = PROVENANCE_TASK_RENAMES[env_kwargs["task"]]
            repeat = int(config.get("action_repeat", 1))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise PolicyLoadError(f"{prov}: not a training provenance file ({exc})") from None
        if repeat < 1:
            raise PolicyLoadError(f"{prov}: action_repeat must be >= 1, got {repeat}")
        base = env_kwargs.get("controller_params")
        local = next((d / PARAMS_FILE for d in (prov.parent, folder)
                      if (d / PARAMS_FILE).is_file()), None)
        if local is not None:
            params_file = local
        elif base not in (None, "standing", "walking"):
            if not isinstance(base, str) or tuned_policy_dir(base) is None:
                raise PolicyLoadError(
                    f"{prov}: trained on controller_params {base!r}, but there is no "
                    f"{PARAMS_FILE} beside the model and no tuned policy of that name")
            params_file = tuned_policy_dir(base) / PARAMS_FILE  # type: ignore[operator]
    else:
        local = folder / PARAMS_FILE
        params_file = local if local.is_file() else None
    if params_file is not None:
        _check_params(params_file)
    return PolicySpec(folder.name, "trained", folder, repeat, params_file=params_file,
                      model_zip=zip_path, provenance_path=prov, training_env_kwargs=env_kwargs,
                      residual_modes=_residual_modes(zip_path.parent))


def _residual_modes(folder: Path) -> tuple[str, ...]:
    """:func:`~hexapod_gym.control.params_io.read_residual_modes`, a bad file a
    :class:`PolicyLoadError`."""
    try:
        return read_residual_modes(folder)
    except ValueError as exc:
        raise PolicyLoadError(str(exc)) from None


def make_policy(spec: PolicySpec, action_shape: tuple[int, ...], mode: str | None = None):
    """obs -> action for one episode of ``spec`` in ``PhantomXPosture-v0``: the zero residual
    for the classical ones and for a trained model gated off in controller ``mode`` (the task's
    parameter set, :meth:`PolicySpec.acts_in`; None: not gated), the trained model
    (:func:`hexapod_gym.policies.trained.load_trained_policy`) otherwise."""
    if spec.kind != "trained" or (mode is not None and not spec.acts_in(mode)):
        from hexapod_gym.envs.policies import ZeroResidualPolicy

        return ZeroResidualPolicy(action_shape)
    from hexapod_gym.policies.trained import load_trained_policy

    return load_trained_policy(spec.model_zip or spec.path)
