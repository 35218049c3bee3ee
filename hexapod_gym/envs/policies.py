"""The classical posture controller as a policy (obs -> action) for ``PhantomXPosture-v0``.

* :class:`ZeroResidualPolicy` - residual mode: the classical controller already runs inside the
  env, so its policy is the zero correction.
* :class:`ClassicalServoPolicy` - servo mode: a :class:`PostureController` outside the env that
  turns each observation into 18 normalised goal ticks. It gives exactly the goal ticks that the
  residual env's controller sends with a zero action, so the two runs are the same trajectory
  bit for bit.

Design choice: the servo policy is bound to its env and keeps its own controller. The
controller's state (leg force integrators, VMC derivative filters, the held 20 Hz VMC outputs,
the gait phase and smoothed command, the ServoDriver interpolation) cannot be recovered from
one observation, and the float32 observation rounds the IMU quaternion and foot forces, which
would change the controller's output in the last bits. So the policy checks that it is given
the env's latest observation and reads the full-precision readings that observation was made
from (``env.last_sensor_reading``), with the env's command and current setpoints; it resets its
controller when the env starts a new episode and must be called once per step. A policy for the
real robot would build the same controller on the real backend's readings.
"""

from __future__ import annotations

import numpy as np

from hexapod_gym.control.posture_controller import PostureController


class ZeroResidualPolicy:
    """The classical controller in residual mode: always the zero correction."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.shape = tuple(shape)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.shape, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """stable-baselines3-style ``predict``: (action, state); batched observations allowed."""
        obs = np.asarray(obs)
        batch = obs.shape[:-1]
        return np.zeros(batch + self.shape, dtype=np.float32), state


class ClassicalServoPolicy:
    """The Figure 7.4 controller as a servo-mode policy of one env (see the module docstring)."""

    def __init__(self, env) -> None:
        env = env.unwrapped
        if getattr(env, "control_mode", None) != "servo":
            raise ValueError("ClassicalServoPolicy needs a PhantomXPostureEnv in servo mode")
        self.env = env
        self.controller = PostureController(env.controller_params, env.controller_mode,
                                            env.control_period_s)
        self._episode: int | None = None
        self._next_step: int | None = None

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        env = self.env
        if env._last_obs is None or not np.array_equal(np.asarray(obs), env._last_obs):
            raise ValueError("ClassicalServoPolicy must be called with its env's latest "
                             "observation (it reads the full-precision sensor readings behind it)")
        if env.episode_index != self._episode:
            if env.elapsed_steps != 0:
                raise RuntimeError("ClassicalServoPolicy must see an episode from its first step")
            self.controller.reset()
            self._episode = env.episode_index
            self._next_step = 0
        if env.elapsed_steps != self._next_step:
            raise RuntimeError("ClassicalServoPolicy must be called exactly once per env step "
                               f"(env at step {env.elapsed_steps}, policy at {self._next_step})")
        h, r, pt = env.current_setpoints
        s = self.controller.setpoints
        if (s.height_m, s.roll_rad, s.pitch_rad) != (h, r, pt):
            self.controller.set_setpoints(h, r, pt)
        ticks, imu, forces = env.last_sensor_reading
        goal = self.controller.step(ticks, imu, forces, env.command)
        self._next_step = env.elapsed_steps + 1
        return env.ticks_to_action(goal)

    def predict(self, obs, state=None, episode_start=None, deterministic: bool = True):
        """stable-baselines3-style ``predict`` for a single (unbatched) observation."""
        obs = np.asarray(obs)
        if obs.ndim != 1:
            raise ValueError("ClassicalServoPolicy is bound to one env: pass one observation")
        return self(obs), state
