# Ablation of issue 32: ppo_posture_mixture_mujoco.yml with gentler PPO updates. In the first
# pilots (session 17, 1 seed, 40 min) PPO's updates ran at an approximate KL of 0.03-0.055 and
# clipped 30-37 % of the samples, and the validation return fell from about -1700 to -4500
# while the training episodes' tilt fell as the exploration noise shrank (std 0.22 to 0.15):
# here the learning rate is a third and each update stops once its KL passes 0.015 (SB3's
# target_kl). Everything else the same:
#   hexapod-gym train --algo ppo --config train/ablations/ppo_posture_mixture_kl_mujoco.yml --seed 0
PhantomXPosture-v0:
  n_envs: 32
  n_timesteps: 3000000
  policy: hexapod_gym.rl.residual_init.ResidualPPOPolicy   # action layer zeroed: starts at the classical controller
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
  n_steps: 64
  batch_size: 256
  n_epochs: 5
  learning_rate: 1.0e-4
  target_kl: 0.015
  gamma: 0.98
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
