# PPO for the residual with the posture-shaped recipe (issue 16). Same algorithm settings as
# train/ppo.yml; what changes is what the policy is paid for and what it trains on:
#   hexapod-gym train --algo ppo --config train/ppo_posture.yml --seed 0
#   python -m rl_zoo3.train --algo ppo --env PhantomXPosture-v0 --gym-packages hexapod_gym \
#       -conf train/ppo_posture.yml
# * reward: a quadratic tilt cost (1 deg scale: its slope does not vanish near level, where the
#   Gaussian posture kernel of ppo.yml is flat), a tilt-rate cost, progress as a constraint
#   (a cost only below 95 % of the commanded speed, no reward for speed), a larger fall cost;
# * plant: domain randomisation (envs/randomization.py) with the AX-12A compliance slope over
#   32-128 ticks and the command-to-motion latency over 2-5 servo periods (20-50 ms, the
#   17-50 ms range of the issue), a new training field per episode (terrain_seed).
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
    domain_randomization: {compliance_slope_ticks: [32, 128], command_latency_steps: [2, 5]}
    reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 1.0, tilt_rate: 0.05, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}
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
    robots_per_process: 2                 # both robots in one batched worker (the fastest 1-core layout)
    eval_env_kwargs:
      terrain_seeds: "10000-10099"                          # held out: model selection
      domain_randomization: false                           # select on the nominal plant
    eval_freq: 20000
    n_eval_episodes: 5
    checkpoint_freq: 20000
