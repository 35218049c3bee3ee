# Ablation of issue 32 (session 23): pair 8's recipe (ppo_posture_walking_flat_tilt_mujoco.yml)
# deciding at 50 Hz instead of 20 Hz. Pair 8's bound (pair 9) and budget (its resumed seed)
# do not limit it; a residual held for 50 ms cannot react within a foot's contact transient on
# a block edge (the leg force controllers run at 100 Hz, the VMC at 20 Hz, §6.1.2.2). What
# changes with the rate, so that the rest is pair 8's in time:
#   - action repeat 2 (20 ms decisions, pair 8: 5, 50 ms);
#   - gamma 0.992 = 0.98^(2/5): the same 2.5 s horizon in time;
#   - n_steps 160 and batch 640: the same 3.2 s of simulated time per rollout and 8 minibatches;
#   - a 12-period history (0.12 s, six decisions; pair 8: 5 periods, 50 ms, one decision).
#   hexapod-gym train --algo ppo --config train/ablations/ppo_posture_walking_flat_tilt_50hz_mujoco.yml --seed 1
PhantomXPosture-v0:
  n_envs: 32
  n_timesteps: 8000000                    # the wall-time stop ends it first
  policy: hexapod_gym.rl.residual_init.ResidualPPOPolicy   # action layer zeroed: starts at the classical controller
  normalize: true
  env_wrapper:
    - hexapod_gym.rl.wrappers.ActionRepeat: {repeat: 2}    # decide at 50 Hz (pair 8: 20 Hz, the VMC rate)
  callback:
    - hexapod_gym.rl.training.StopAfterWallTime: {minutes: 55}
  env_kwargs:
    backend: mujoco                                         # the batched engine (MujocoRobots)
    task: walk_random_blocks
    controller_params: classical_tuned                      # the base controller: the tuned walking set
    terrain_seeds: "0-9999"                                 # the training pool
    domain_randomization: false                             # the nominal plant (pair 3 / pair 7)
    observation_history: 12                                 # the last 12 control periods' readings and actions (0.12 s)
    reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 1.0, tilt_rate: 0.05, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}
  n_steps: 160
  batch_size: 640
  n_epochs: 5
  learning_rate: 1.0e-4
  target_kl: 0.015
  gamma: 0.992
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-1.5)"

# Settings of hexapod_gym's own training pipeline (rl_zoo3 reads only the entry above).
hexapod_gym:
  PhantomXPosture-v0:
    robots_per_process: 16                # 2 workers x 16 robots stepped at once
    learner_threads: 1                    # torch in the learner: the workers own the cores
    eval_env_kwargs:
      backend: mujoco
      terrain_seeds: "10000-10099"                          # held out: model selection
      domain_randomization: false                           # select on the nominal plant
    eval_freq: 50000                      # decisions (pair 8: 20000 at 20 Hz, the same sim time)
    n_eval_episodes: 5
    checkpoint_freq: 50000
    task_mixture:                         # 32 robots (hexapod_gym.rl.mixture)
      - {name: blocks, robots: 16}                                            # the entry's task
      - {name: flat, robots: 8, env_kwargs: {task: walk_flat, reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 10.0, tilt_rate: 0.5, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}}}
      - {name: slope, robots: 4, env_kwargs: {task: walk_flat, terrain: slope_side}}
      - {name: heightfield, robots: 4, env_kwargs: {task: walk_flat, terrain: smooth_random}}
