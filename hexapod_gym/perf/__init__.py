"""Speed measurements: how many simulated seconds per second each layer costs, and the loop
rate of the emulated serial bus.

* :mod:`~.timing` - the shared clocks, core pinning, loop statistics and machine summary;
* :mod:`~.bare_pybullet` - the floors: ``stepSimulation`` alone on the backend's world, and the
  torque-only floor (friction motors off, a Python P-D law) (the only module here that calls
  PyBullet directly);
* :mod:`~.sim_speed` - ``hexapod-gym speed``: bare PyBullet vs the servo interface;
* :mod:`~.env_speed` - ``hexapod-gym env-speed``: ``PhantomXPosture-v0`` layer by layer;
  ``--profile`` breaks the env row into timed sections per control tick (:mod:`~.profile`);
* :mod:`~.throughput` - ``hexapod-gym throughput``: sim s / wall s and decisions
  / s of every layer as a ratio to the torque-only floor, the batched env, 2-process scaling;
* :mod:`~.vector_speed` - ``hexapod-gym vector-speed``: the batched vector env of N robots
  (scalar and batched controllers) against the single env, per robot;
* :mod:`~.bus_speed` - ``python -m hexapod_gym.perf.bus_speed``: the emulated Dynamixel bus;
* the benchmark report's performance section is :mod:`hexapod_gym.benchmark.perf`.
"""
