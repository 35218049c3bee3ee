# SAC hyperparameters (hexapod_gym.rl.hyperparams; rl_zoo3 reads the same file):
#   python train/train.py --algo sac --seed 0
#   python -m rl_zoo3.train --algo sac --env PhantomXPosture-v0 --gym-packages hexapod_gym -conf train/sac.yml
PhantomXPosture-v0:
  n_envs: 2
  n_timesteps: 1000000
  policy: hexapod_gym.rl.residual_init.ResidualSACPolicy   # pre-tanh mean zeroed: starts at the classical controller
  normalize: true
  env_wrapper:
    - hexapod_gym.rl.wrappers.ActionRepeat: {repeat: 5}
  callback:
    - hexapod_gym.rl.training.StopAfterWallTime: {minutes: 55}
  env_kwargs:
    task: walk_random_blocks
    terrain_seeds: "0-9999"
    reward_weights: {progress: 1.0, posture: 1.0, height: 0.25, action: 0.05, energy: 0.01, fall: 10.0, posture_sigma_rad: 0.07}
  learning_rate: 3.0e-4
  buffer_size: 300000
  batch_size: 256
  learning_starts: 2000
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 1
  policy_kwargs: "dict(net_arch=[128, 128], log_std_init=-3.0)"

hexapod_gym:
  PhantomXPosture-v0:
    eval_env_kwargs:
      terrain_seeds: "10000-10099"                          # held out
    eval_freq: 16000
    n_eval_episodes: 3
    checkpoint_freq: 20000
