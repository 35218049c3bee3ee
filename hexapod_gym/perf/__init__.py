"""Speed measurements: how many simulated seconds per second each layer costs, and the loop
rate of the emulated serial bus.

* :mod:`~.timing` - the shared clocks, core pinning, loop statistics and machine summary;
* :mod:`~.bare_pybullet` - the floor: ``stepSimulation`` alone on the backend's world (the only
  module here that calls PyBullet directly);
* :mod:`~.sim_speed` - ``hexapod-gym speed``: bare PyBullet vs the servo interface;
* :mod:`~.env_speed` - ``hexapod-gym env-speed``: ``PhantomXPosture-v0`` layer by layer;
* :mod:`~.vector_speed` - ``hexapod-gym vector-speed``: the batched vector env of N robots
  (scalar and batched controllers) against the single env, per robot;
* :mod:`~.bus_speed` - ``python -m hexapod_gym.perf.bus_speed``: the emulated Dynamixel bus;
* :mod:`~.report` - the benchmark report's performance section.
"""
