"""The episode core and what it runs: robot (backend + controller), arena (terrain), task.

* :mod:`~hexapod_gym.episode.core` - :class:`Episode` and the :class:`Task` hooks: the one
  control loop;
* :mod:`~hexapod_gym.episode.experiments` - the one registry of experiments (options, variants,
  scenario and episodic forms), with :mod:`~.options`, :mod:`~.schedules` (setpoint schedules)
  and :mod:`~.walking_operator` (the operator of the walks);
* :mod:`~hexapod_gym.episode.tasks` - the env's posture task (setpoints, termination, metrics),
  :mod:`~.rewards` (one function per reward term), :mod:`~.observation` (the observation
  layout), :mod:`~.bounds`;
* :mod:`~hexapod_gym.episode.state` - where the task's view of the robot comes from (simulator
  truth, the robot's estimates); :mod:`~.backends` - opening the sim, emulated or real robot.

Numpy only above the backend: no PyBullet here.
"""
