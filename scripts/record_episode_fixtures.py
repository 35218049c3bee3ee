"""Record the episode layer's per-period functions as test fixtures (issue 28, item 6).

Run with the implementation to be replaced (it was run at commit 8b891cc, before the compiled
episode kernels of :mod:`hexapod_gym.core.episode`):

    PYTHONPATH=. python scripts/record_episode_fixtures.py

Writes ``tests/fixtures/core/episode_layer.npz``: for each case (a single MuJoCo env with a
task, control mode and options, driven by random actions, some outside [-1, 1], through its
autoresets), every control period's inputs and outputs of

* ``ObservationBuilder.read_sensors`` (present ticks, foot forces, the last height before the
  call -> height estimate, feet in contact),
* ``ObservationBuilder.update_gait`` (phase, active, swing and the parity state before ->
  the gait observation),
* ``ObservationBuilder.observe`` (every slice's input -> the float32 observation),
* ``RewardFunction.__call__`` (the StepState -> reward and every term, NaN where inactive),
* ``PostureTask.after_step``'s velocity along the command, fall and crossing tests,
* ``RunningPostureSummary.add`` (its arguments -> ``metrics()`` after the sample).

``tests/core/test_episode_kernels.py`` replays them through the kernels and compares bit for
bit.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "core" / "episode_layer.npz"
STEPS = 90

#: name -> PhantomXPostureEnv keyword arguments (backend "mujoco", 0.2 s episodes).
CASES: dict[str, dict] = {
    "walk_priv_dr": {"task": "walk_table_e1", "privileged_observations": True,
                     "domain_randomization": True},
    "blocks_energy": {"task": "walk_random_blocks", "terrain_seeds": [3, 4],
                      "reward_weights": {"alive": 0.5, "tilt": 0.2, "tilt_rate": 0.1,
                                         "progress_deficit": 0.3}},
    "board": {"task": "balance_board"},
    "rocks_servo": {"task": "rocks", "control_mode": "servo"},
}

METRIC_KEYS = ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg",
               "fraction_within_2deg", "rms_height_error_mm", "max_abs_height_error_mm",
               "min_feet_in_contact", "mean_feet_in_contact", "fell", "distance_x_m",
               "path_length_m", "duration_s")


def record_case(name: str, kw: dict) -> dict[str, np.ndarray]:
    from hexapod_gym.backends.config import SimConfig
    from hexapod_gym.envs import PhantomXPostureEnv
    from hexapod_gym.episode import observation as obs_mod
    from hexapod_gym.episode import rewards as rew_mod
    from hexapod_gym.episode import tasks as task_mod
    from hexapod_gym.metrics import RunningPostureSummary

    log: dict[str, list] = {}

    def put(key, value):
        log.setdefault(key, []).append(np.asarray(value, dtype=float))

    B = obs_mod.ObservationBuilder
    orig_read, orig_gait, orig_obs = B.read_sensors, B.update_gait, B.observe

    def read_sensors(self, ticks, imu, forces):
        put("rs_ticks", ticks)
        put("rs_forces", forces)
        put("rs_last", math.nan if self._last_height is None else self._last_height)
        h, n = orig_read(self, ticks, imu, forces)
        put("rs_h", h)
        put("rs_n", n)
        return h, n

    def update_gait(self, phase, active, swing):
        put("g_in", [phase, float(active), self._gait_parity, self._gait_prev_phase])
        put("g_swing", swing)
        orig_gait(self, phase, active, swing)
        put("g_out", [*self._gait_obs, self._gait_parity, self._gait_prev_phase])

    def observe(self, command, setpoints, diag, privileged=None):
        ticks, imu, forces = self._sensors
        put("o_ticks", ticks)
        put("o_quat", imu.quaternion_wxyz)
        put("o_rate", imu.angular_rate_rad_s)
        put("o_forces", forces)
        put("o_cmd", command)
        put("o_sp", setpoints)
        put("o_h", self.height)
        put("o_gait", self._gait_obs)
        put("o_swing", self._swing_obs)
        put("o_diag_on", diag is not None)
        if diag is None:
            put("o_diag", np.zeros(21))
        else:
            put("o_diag", np.concatenate([diag.vmc_output, diag.force_setpoints_n,
                                          diag.delta_z_m, diag.leg_swing]))
        put("o_priv", np.zeros(11) if privileged is None else np.concatenate(
            [privileged[0], privileged[1], privileged[2], privileged[3]]))
        out = orig_obs(self, command, setpoints, diag, privileged)
        log.setdefault("o_out", []).append(out.copy())
        return out

    R = rew_mod.RewardFunction
    orig_call = R.__call__
    names = list(rew_mod.REWARD_TERMS)

    def reward_call(self, s):
        put("r_in", [s.roll_error_rad, s.pitch_error_rad, s.height_error_m,
                     s.velocity_along_command_m_s, s.command_speed_m_s,
                     math.nan if s.energy_j is None else s.energy_j, s.dt_s, float(s.fell),
                     s.roll_rate_rad_s, s.pitch_rate_rad_s])
        put("r_action", s.action)
        total, info = orig_call(self, s)
        put("r_total", total)
        put("r_terms", [info.get(f"reward_{n}", math.nan) for n in names])
        return total, info

    T = task_mod.PostureTask
    orig_after = T.after_step

    def after_step(self, episode):
        x0, y0 = self._prev_xy
        orig_after(self, episode)
        put("a_in", [self.position_m[0] - x0, self.position_m[1] - y0, self.yaw_rad,
                     episode.control_period_s, *self._command_tuple, self._command_speed,
                     self.roll_pitch_rad[0], self.roll_pitch_rad[1], float(self.body_contacts),
                     self.position_m[0],
                     math.nan if self.finish_x_m is None else self.finish_x_m])
        put("a_out", [self.velocity_along_command_m_s, float(self.fell), float(self.crossed)])

    S = RunningPostureSummary
    orig_add = S.add

    def add(self, t, e_roll, e_pitch, e_height, feet, x, y, fell):
        put("m_in", [t, e_roll, e_pitch, e_height, feet, x, y, float(fell), float(self.n == 0)])
        orig_add(self, t, e_roll, e_pitch, e_height, feet, x, y, fell)
        m = self.metrics()
        put("m_out", [m[k] for k in METRIC_KEYS])

    B.read_sensors, B.update_gait, B.observe = read_sensors, update_gait, observe
    R.__call__ = reward_call
    T.after_step = after_step
    S.add = add
    try:
        env = PhantomXPostureEnv(backend="mujoco", sim_config=SimConfig(settle_s=0.1),
                                 episode_seconds=0.2, **kw)
        rng = np.random.default_rng(7)
        env.reset(seed=5)
        n_act = env.action_space.shape[0]
        for k in range(STEPS):
            if env.control_mode == "servo":
                ticks = env.last_sensor_reading[0]
                a = env.ticks_to_action(ticks) + rng.normal(0.0, 0.02, n_act)
            else:
                a = rng.uniform(-1.2, 1.2, n_act) * (k % 4 != 0)
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        env.close()
    finally:
        B.read_sensors, B.update_gait, B.observe = orig_read, orig_gait, orig_obs
        R.__call__ = orig_call
        T.after_step = orig_after
        S.add = orig_add
    out = {f"{name}/{k}": np.stack(v) for k, v in log.items()}
    out[f"{name}/o_out"] = np.stack(log["o_out"]).astype(np.float32)
    return out


def main() -> int:
    arrays: dict[str, np.ndarray] = {}
    for name, kw in CASES.items():
        arrays.update(record_case(name, kw))
        print(name, {k.split("/")[1]: v.shape for k, v in arrays.items()
                     if k.startswith(name + "/")})
    OUT.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(OUT, **arrays)
    print(f"wrote {OUT} ({OUT.stat().st_size} bytes)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
