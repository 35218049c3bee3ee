# PPO hyperparameters, rl-zoo style (hexapod_gym.rl.hyperparams). Train with
#   python train/train.py --algo ppo --seed 0
# Residual on the walking posture controller: random block fields made the Appendix E-2 way,
# training terrain seeds [0, 10000), evaluation on the held-out seeds [10000, 10100); never on
# the Table E.1 field.
PhantomXPosture-v0:
  n_envs: 2
  robots_per_process: 1       # robots per worker process (batched vector env); 16 cores: e.g.
                              # n_envs 32, robots_per_process 2
  n_timesteps: 3000000
  max_wall_minutes: 55
  policy: MlpPolicy
  normalize: true
  action_repeat: 5            # decide at 20 Hz, the VMC rate (§6.1.2.2)
  eval_freq: 16000
  n_eval_episodes: 3
  checkpoint_freq: 20000
  env_kwargs:
    task: walk_table_e1
    terrain: random_blocks
    terrain_seeds: {range: [0, 10000]}      # the training pool
    reward_weights: {progress: 1.0, posture: 1.0, height: 0.25, action: 0.05, energy: 0.01, fall: 10.0, posture_sigma_rad: 0.07}
  eval_env_kwargs:
    terrain_seeds: {range: [10000, 10100]}  # held out
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-1.5)"
