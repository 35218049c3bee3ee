# SAC hyperparameters, rl-zoo style (hexapod_gym.rl.hyperparams). Train with
#   python train/train.py --algo sac --seed 0
PhantomXPosture-v0:
  n_envs: 2
  n_timesteps: 1000000
  max_wall_minutes: 55
  policy: MlpPolicy
  normalize: true
  action_repeat: 5
  eval_freq: 16000
  n_eval_episodes: 3
  checkpoint_freq: 20000
  env_kwargs:
    task: walk_table_e1
    terrain: random_blocks
    terrain_seeds: {range: [0, 10000]}
    reward_weights: {progress: 1.0, posture: 1.0, height: 0.25, action: 0.05, energy: 0.01, fall: 10.0, posture_sigma_rad: 0.07}
  eval_env_kwargs:
    terrain_seeds: {range: [10000, 10100]}  # held out
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-3.0)"
