# The off-policy alternative of issue 32: SAC on the task mixture of ppo_posture_mixture_mujoco.yml
# (the same env: 32 robots over the tasks, a 5-period (50 ms) history, the plant family with latency
# from 0, classical_tuned as the base, model selection on the held-out block fields), for the
# comparison with PPO at equal wall time:
#   hexapod-gym train --algo sac --config train/sac_posture_mixture_mujoco.yml --seed 0
# The pre-tanh action mean starts at zero (ResidualSACPolicy: the classical controller); 4
# gradient steps per env step of the 32 robots (one per 8 transitions) keep the learner within
# the env workers' pace on 2 cores.
PhantomXPosture-v0:
  n_envs: 32
  n_timesteps: 3000000
  policy: hexapod_gym.rl.residual_init.ResidualSACPolicy   # pre-tanh mean zeroed: starts at the classical controller
  normalize: true
  env_wrapper:
    - hexapod_gym.rl.wrappers.ActionRepeat: {repeat: 5}    # decide at 20 Hz, the VMC rate (§6.1.2.2)
  callback:
    - hexapod_gym.rl.training.StopAfterWallTime: {minutes: 55}
  env_kwargs:
    backend: mujoco                                         # the batched engine (MujocoRobots)
    task: walk_random_blocks
    controller_params: classical_tuned                      # the base controller: the tuned walking set
    terrain_seeds: "0-9999"                                 # the training pool
    domain_randomization: {compliance_slope_ticks: [32, 128], command_latency_steps: [0, 5]}
    observation_history: 5                                  # the last 5 control periods' readings and actions (50 ms)
    reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 1.0, tilt_rate: 0.05, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}
  learning_rate: 3.0e-4
  buffer_size: 500000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 4
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-3.0)"

# Settings of hexapod_gym's own training pipeline (rl_zoo3 reads only the entry above).
hexapod_gym:
  PhantomXPosture-v0:
    robots_per_process: 16                # 2 workers x 16 robots stepped at once
    learner_threads: 1                    # torch in the learner: the workers own the cores
    eval_env_kwargs:
      backend: mujoco
      terrain_seeds: "10000-10099"                          # held out: model selection
      domain_randomization: false                           # select on the nominal plant
    eval_freq: 20000
    n_eval_episodes: 5
    checkpoint_freq: 20000
    task_mixture:                         # 32 robots (hexapod_gym.rl.mixture)
      - {name: blocks, robots: 16}                                            # the entry's task
      - {name: flat, robots: 4, env_kwargs: {task: walk_flat}}
      - {name: slope, robots: 2, env_kwargs: {task: walk_flat, terrain: slope_side}}
      - {name: heightfield, robots: 2, env_kwargs: {task: walk_flat, terrain: smooth_random}}
      - {name: stand, robots: 2, env_kwargs: {task: stand}}
      - {name: height_step, robots: 2, env_kwargs: {task: height_step}}
      - {name: roll_step, robots: 1, env_kwargs: {task: roll_step}}
      - {name: pitch_step, robots: 1, env_kwargs: {task: pitch_step}}
      - {name: rocks, robots: 2, env_kwargs: {task: rocks}}
