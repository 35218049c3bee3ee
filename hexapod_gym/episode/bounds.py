"""Bounds of the commands and setpoints a task may ask for: what the observation can hold.

The env and the rollout validate against them (:func:`hexapod_gym.episode.tasks.validate_command`,
:func:`~hexapod_gym.episode.tasks.validate_schedule`). Our choice, wide around the dissertation's
values (full speed 0.082 m/s, h_d 0.078-0.168 m, setpoints to +-0.15 rad).
"""

#: |vx|, |vy| of a gait command [m/s].
MAX_LINEAR_COMMAND_M_S = 0.5
#: |yaw rate| of a gait command [rad/s].
MAX_YAW_COMMAND_RAD_S = 2.0
#: Largest height setpoint h_d [m].
MAX_HEIGHT_SETPOINT_M = 0.3
#: |phi_d|, |theta_d| [rad].
MAX_ANGLE_SETPOINT_RAD = 0.5
