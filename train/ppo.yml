# PPO hyperparameters for the residual on the walking posture controller. One file for both
# trainers (hexapod_gym.rl.hyperparams):
#   python train/train.py --algo ppo --seed 0                      # = hexapod-gym train
#   python -m rl_zoo3.train --algo ppo --env PhantomXPosture-v0 --gym-packages hexapod_gym \
#       -conf train/ppo.yml --eval-env-kwargs terrain_seeds:"'10000-10099'"
# Random block fields made the Appendix E-2 way: training terrain seeds 0-9999, evaluation
# (model selection) on the held-out seeds 10000-10099; never on the Table E.1 field.
PhantomXPosture-v0:
  n_envs: 2
  n_timesteps: 3000000
  policy: hexapod_gym.rl.residual_init.ResidualPPOPolicy   # action layer zeroed: starts at the classical controller
  normalize: true
  env_wrapper:
    - hexapod_gym.rl.wrappers.ActionRepeat: {repeat: 5}    # decide at 20 Hz, the VMC rate (§6.1.2.2)
  callback:
    - hexapod_gym.rl.training.StopAfterWallTime: {minutes: 55}
  env_kwargs:
    task: walk_random_blocks
    terrain_seeds: "0-9999"                                 # the training pool
    reward_weights: {progress: 1.0, posture: 1.0, height: 0.25, action: 0.05, energy: 0.01, fall: 10.0, posture_sigma_rad: 0.07}
  n_steps: 512
  batch_size: 256
  n_epochs: 5
  learning_rate: 3.0e-4
  gamma: 0.98
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[128, 128]), log_std_init=-1.5)"

# Settings of hexapod_gym's own training pipeline (rl_zoo3 reads only the entry above).
hexapod_gym:
  PhantomXPosture-v0:
    robots_per_process: 1      # robots per worker process (batched vector env); 16 cores: e.g.
                               # n_envs 32, robots_per_process 2
    eval_env_kwargs:
      terrain_seeds: "10000-10099"                          # held out: model selection
    eval_freq: 16000
    n_eval_episodes: 3
    checkpoint_freq: 20000
