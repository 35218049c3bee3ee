"""Policies the robot runs (``hexapod-gym rollout``): sensor readings -> 18 goal ticks a tick.

:func:`load_rollout_policy` is the one entry point and takes the same names as the benchmark
and evaluate (:func:`hexapod_gym.policies.resolve`): ``"classical"`` is the Figure 7.4 posture
controller (:class:`~hexapod_gym.control.PostureController`, compensated), ``"uncompensated"``
the same gait and IK with posture control off (SPEC section 3), a tuned classical policy
(``classical_tuned``) the classical controller on its tuned gains, and a trained residual
(``ppo_residual``, ``ppo_residual_tuned``, a run's folder or its ``.zip``) the classical
controller - on the gains the model was trained on - with the model's foot z residual on top,
exactly as the env runs it (:class:`ResidualModelPolicy`). Everything is checked when the
policy is loaded, before a rollout opens a backend.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hexapod_gym.backends.base import ImuReading
from hexapod_gym.backends.config import SimConfig
from hexapod_gym.control import PostureController
from hexapod_gym.control.gait import GaitCommand
from hexapod_gym.control.params import GAITS, PostureParams, params_for, replace_nested
from hexapod_gym.control.posture_controller import foot_z_residual
from hexapod_gym.episode.experiments import calibrated_params
from hexapod_gym.policies.resolver import PolicyLoadError, PolicySpec, resolve
from hexapod_gym.robot import geometry


class Policy(Protocol):
    """Sensors -> 18 goal ticks, once per control tick."""

    name: str
    #: Sensors the policy reads ("imu", "force"); the rollout refuses torque on without them
    #: (a policy without the attribute is taken to need both).
    sensors: tuple[str, ...]

    def reset(self) -> None: ...

    def act(
        self, present_ticks: np.ndarray, imu: ImuReading, foot_forces_n: np.ndarray, command,
        force_valid: np.ndarray | None = None,
    ) -> np.ndarray:
        """Goal ticks (18,); ``force_valid`` (6,) bool marks the legs whose force reading is
        invalid this tick (None: all valid), which the controller leaves out."""
        ...

    @property
    def degraded(self) -> bool:
        """True when the last act could not control the support (too few valid stance legs)."""
        ...

    def standing_goal_ticks(self) -> np.ndarray: ...


class ControllerPolicy:
    """A :class:`PostureController` as a policy; ``controller.diagnostics`` after each act."""

    #: The posture controller reads roll/pitch (IMU) and the foot forces (contact, §6.1.4.1).
    sensors = ("imu", "force")

    def __init__(self, mode: str, params: str | PostureParams, control_period_s: float,
                 gait: str = "tripod", name: str | None = None,
                 sim_config: SimConfig | None = None) -> None:
        gains = controller_params(params, gait)
        if sim_config is not None:  # a simulated robot: the simulator's force-loop calibration
            gains = calibrated_params(gains, sim_config)
        self.controller = PostureController(gains, mode=mode, control_period_s=control_period_s)
        self.name = name or ("classical" if mode == "compensated" else "uncompensated")

    def reset(self) -> None:
        self.controller.reset()

    def act(self, present_ticks, imu, foot_forces_n, command, force_valid=None) -> np.ndarray:
        return self.controller.step(present_ticks, imu, foot_forces_n, command,
                                    force_valid=force_valid)

    @property
    def degraded(self) -> bool:
        d = self.controller.diagnostics
        return bool(d is not None and d.degraded)

    def standing_goal_ticks(self) -> np.ndarray:
        return self.controller.standing_goal_ticks()


def controller_params(params: str | PostureParams, gait: str = "tripod") -> PostureParams:
    """The ``params`` set ("standing" / "walking" or a PostureParams) with ``gait``; a phase
    gait (ripple, wave, tetrapod: 4-5 stance legs) distributes over its actual stance legs (the
    general distribution, as the benchmark's ``gaits`` suite), the tripod keeps the set's."""
    if gait not in GAITS:
        raise PolicyLoadError(f"gait must be one of {GAITS}, got {gait!r}")
    base = params_for(params)
    if gait == "tripod":
        return base
    return replace_nested(base, gait__gait=gait, distribution__method="general")


#: Training env options that describe the training arena, not the robot: left out when the
#: rollout rebuilds the trained env's config.
TRAINING_ARENA_OPTIONS = ("terrain", "terrain_seed", "terrain_seeds", "start_xy_m",
                          "start_yaw_rad", "finish_x_m")


class ResidualModelPolicy:
    """A trained residual model on top of the classical controller, as the env runs it.

    Every tick: the :class:`~hexapod_gym.episode.observation.ObservationBuilder` takes the
    readings (the env's observation code, so the model sees what it saw in training); every
    ``action_repeat`` ticks the model decides (VecNormalize statistics applied, deterministic,
    :func:`~hexapod_gym.policies.trained.load_trained_policy`) from the observation of the command,
    the setpoints and the controller's outputs of the last tick; the controller then steps with
    ``delta_z_residual_m = residual_limit_m * action`` (None for a zero action: a zero model is
    the classical controller bit for bit).

    model: the model's name, folder or ``.zip`` (:func:`~hexapod_gym.policies.resolve`), or its
    resolved :class:`PolicySpec`. params: "standing" or "walking" (the rollout's set): the
    controller runs that set of the gains the model was trained on (a tuned ``params.json``, or
    the dissertation's). A model whose ``residual_modes`` (its ``deploy.json``,
    :attr:`PolicySpec.residual_modes`) leave out ``params`` is gated off: the controller runs
    with no residual and the model is never asked. Raises :class:`PolicyLoadError` for anything
    that would make the run differ from training.
    """

    #: The classical controller's sensors, and the model's observation reads both too.
    sensors = ("imu", "force")

    def __init__(self, model: str | Path | PolicySpec, params: str = "standing",
                 control_period_s: float = 0.01, sim_config: SimConfig | None = None) -> None:
        from hexapod_gym.episode.experiments import get_experiment
        from hexapod_gym.episode.observation import ObservationBuilder

        spec = model if isinstance(model, PolicySpec) else resolve(model)
        if spec.kind != "trained" or spec.model_zip is None:
            raise PolicyLoadError(f"policy {spec.label!r} is not a trained model")
        zip_path = spec.model_zip
        if spec.provenance_path is None:
            raise PolicyLoadError(
                f"{zip_path}: no provenance.json beside it (or one folder up); the rollout needs "
                "the training config's action_repeat and env_kwargs")
        prov_path = spec.provenance_path
        from hexapod_gym.envs.config import EnvConfig
        from hexapod_gym.episode.backends import SIM_BACKENDS

        kw = dict(spec.training_env_kwargs or {})
        # the env the model trained in, checked as the env checks it; its arena is not the
        # robot's (and older provenance recorded a seed pool as "range(0, 10000)")
        for k in TRAINING_ARENA_OPTIONS:
            kw.pop(k, None)
        try:
            trained = EnvConfig.from_kwargs(**kw)
        except (TypeError, ValueError) as exc:
            raise PolicyLoadError(f"{prov_path}: env_kwargs: {exc}") from None
        if trained.control_mode != "residual":
            raise PolicyLoadError(
                f"{zip_path}: trained with control_mode={trained.control_mode!r}; the rollout "
                "runs residual models (foot z corrections on the classical controller) only")
        privileged = trained.privileged_observations or trained.privileged_plant
        if trained.backend not in SIM_BACKENDS:
            raise PolicyLoadError(f"{zip_path}: env_kwargs backend={trained.backend!r}")
        mode = trained.controller_mode
        task_params = get_experiment(trained.task).episodic.params
        base = trained.controller_params
        trained_params = base if base in ("standing", "walking") else task_params
        try:
            controller_params = spec.params(params)
        except ValueError as exc:
            raise PolicyLoadError(f"{prov_path}: controller_params: {exc}") from None
        #: False where the model is gated off in this parameter set (no residual, no decisions).
        self.residual_on = spec.acts_in(params)
        if trained_params != params and self.residual_on:
            warnings.warn(f"{zip_path} was trained with the {trained_params} parameter set; "
                          f"running it with {params}", stacklevel=2)
        trained_period = SimConfig().control_period_s
        if abs(control_period_s - trained_period) > 1e-12:
            raise PolicyLoadError(f"{zip_path}: trained at a {trained_period} s control period, "
                                  f"the robot runs at {control_period_s} s")
        normalize = _training_config(prov_path).get("normalize", False)
        if normalize and not zip_path.with_name("vecnormalize.pkl").is_file():
            raise PolicyLoadError(f"{zip_path}: trained with VecNormalize but there is no "
                                  f"vecnormalize.pkl beside it")
        self.residual_limit_m = trained.residual_limit_m
        self.spec = spec
        self.action_repeat = spec.action_repeat
        if sim_config is not None:  # a simulated robot: as the env the model trained in
            controller_params = calibrated_params(controller_params, sim_config)
        self.controller = PostureController(controller_params, mode=mode,
                                            control_period_s=control_period_s)
        self.observation = ObservationBuilder("residual", self.controller.params,
                                              force_range_n=SimConfig().foot_force.range_n,
                                              history=trained.observation_history,
                                              privileged=trained.privileged_observations,
                                              plant=trained.privileged_plant)
        self.model = _load_model(zip_path, (geometry.N_LEGS,), self.observation.size,
                                 spec.action_repeat)
        if privileged:
            _check_actor_blind(self.model, self.observation, zip_path)
        #: The privileged slices' values on the robot: zeros (the actor never reads them).
        self._privileged = ((np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(2))
                            if trained.privileged_observations else None)
        self.model_path = zip_path
        self.name = spec.label
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self.observation.reset()
        self._tick = 0
        self._diag = None
        self._dz: np.ndarray | None = None
        self.last_observation: np.ndarray | None = None
        self.last_action = np.zeros(geometry.N_LEGS)

    def act(self, present_ticks, imu, foot_forces_n, command, force_valid=None) -> np.ndarray:
        ob = self.observation
        ob.read_sensors(present_ticks, imu, foot_forces_n)
        if self.residual_on and self._tick % self.action_repeat == 0:
            s = self.controller.setpoints
            obs = ob.observe(GaitCommand.coerce(command).as_array(),
                             (s.height_m, s.roll_rad, s.pitch_rad), self._diag,
                             self._privileged)
            a = np.asarray(self.model(obs), dtype=float).reshape(geometry.N_LEGS)
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{self.name}: non-finite action {a}")
            a = np.clip(a, -1.0, 1.0)  # as the env clips its action
            self.last_observation, self.last_action = obs, a
            self._dz = foot_z_residual(a, self.residual_limit_m)
        ob.record_action(self.last_action)  # the action of this period (held between decisions)
        goal = self.controller.step(present_ticks, imu, foot_forces_n, command,
                                    delta_z_residual_m=self._dz, force_valid=force_valid)
        d = self._diag = self.controller.diagnostics
        ob.update_gait(d.gait_phase, d.gait_active, d.gait_swing)
        self._tick += 1
        return goal

    def standing_goal_ticks(self) -> np.ndarray:
        return self.controller.standing_goal_ticks()

    @property
    def degraded(self) -> bool:
        d = self.controller.diagnostics
        return bool(d is not None and d.degraded)


def _load_model(zip_path: Path, action_shape: tuple[int, ...], obs_size: int, repeat: int):
    """The model as obs -> action (VecNormalize applied, deterministic); checks its spaces."""
    try:
        from hexapod_gym.policies.trained import VecNormalizeLoadError, load_trained_policy
    except ImportError as exc:
        raise PolicyLoadError(f"{zip_path}: loading a trained model needs stable-baselines3 "
                              f"(the rl extra): {exc}") from None
    try:
        model = load_trained_policy(zip_path)
    except VecNormalizeLoadError as exc:  # the statistics are the culprit, not the model
        raise PolicyLoadError(str(exc)) from None
    except Exception as exc:  # noqa: BLE001 - a corrupt or foreign zip: say so, before anything moves
        raise PolicyLoadError(f"{zip_path}: cannot load the model: {exc}") from None
    obs_shape = getattr(model.observation_space, "shape", None)
    act_shape = getattr(model.action_space, "shape", None)
    if obs_shape != (obs_size,) or act_shape != action_shape:
        raise PolicyLoadError(
            f"{zip_path}: observation/action shapes {obs_shape}/{act_shape}, but the residual env "
            f"has ({obs_size},)/{action_shape}: not a PhantomXPosture-v0 residual model")
    rms = model.obs_rms
    if rms is not None and np.shape(rms.mean) != (obs_size,):
        raise PolicyLoadError(f"{zip_path}: vecnormalize.pkl has {np.shape(rms.mean)} "
                              f"observation statistics, the model ({obs_size},)")
    return model


def _check_actor_blind(model: Any, observation: Any, zip_path: Path) -> None:
    """A model trained with privileged slices runs on the robot only when its actor never
    reads them (an asymmetric critic, :mod:`hexapod_gym.rl.asymmetric`): PolicyLoadError
    otherwise, or when its critic-only ranges are not the layout's privileged slices."""
    from hexapod_gym.episode.observation import PRIVILEGED_SLICES

    blind = getattr(model.model.policy, "critic_only", None)  # the asymmetric policy's ranges
    if not blind:
        raise PolicyLoadError(f"{zip_path}: trained with privileged observations (simulator "
                              "ground truth or the plant's parameters), which no robot can "
                              "observe, and its actor reads them (only an asymmetric critic's "
                              "actor, rl.asymmetric, does not)")
    want = [[sl.start, sl.stop] for name, sl in observation.slices.items()
            if name in PRIVILEGED_SLICES]
    if sorted(map(list, blind)) != sorted(want):
        raise PolicyLoadError(f"{zip_path}: its actor is blind to {blind}, but the privileged "
                              f"slices of its layout are {want}")


def _training_config(prov_path: Path) -> dict:
    import json

    return dict(json.loads(prov_path.read_text()).get("config") or {})


def load_rollout_policy(name: str, params: str = "standing", control_period_s: float = 0.01,
                        gait: str = "tripod", sim_config: SimConfig | None = None) -> Policy:
    """The policy ``name`` stands for (:func:`hexapod_gym.policies.resolve`: the same names as
    the benchmark and evaluate) in the rollout's parameter set ``params`` ("standing" /
    "walking"); ``gait`` for the classical ones (:func:`controller_params`). A trained model
    runs the gait it was trained with (the tripod). ``sim_config``: the simulator's
    configuration when the robot is simulated (sim, mujoco), whose force-loop calibration the
    controller's gains take as the env's do (:func:`~hexapod_gym.episode.experiments.
    calibrated_params`); None on the robot's stack (emulated, real): the tables' gains.
    Raises :class:`PolicyLoadError`."""
    if params not in ("standing", "walking"):
        raise PolicyLoadError(f"params must be 'standing' or 'walking', got {params!r}")
    if gait not in GAITS:
        raise PolicyLoadError(f"gait must be one of {GAITS}, got {gait!r}")
    spec = resolve(name)
    if spec.kind == "trained":
        if gait != "tripod":
            raise PolicyLoadError(f"--gait {gait}: a trained model runs the gait it was trained "
                                  "with (the tripod)")
        return ResidualModelPolicy(spec, params, control_period_s, sim_config)
    try:
        gains = spec.params(params)
    except ValueError as exc:
        raise PolicyLoadError(str(exc)) from None
    return ControllerPolicy(spec.controller_mode, gains, control_period_s, gait, spec.label,
                            sim_config)
