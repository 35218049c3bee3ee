# Ablation of issue 32 (session 21): the nominal-plant recipe of pair 7 for a residual deployed gated
# to the walking set (deploy.json {"residual_modes": ["walking"]}). Pair 7's seeds beat
# classical_tuned on the nominal block fields and Table E.1 but walked 20-82 % worse on flat
# ground: the classical flat walk's tilt is about a fifth of the blocks' (0.25 / 0.52 deg max), so
# its quadratic tilt cost is a twentieth, and nothing in the return holds the residual near zero
# there. Two changes from ppo_posture_mixture_kl_mujoco.yml + domain_randomization=false:
#   - the 8 standing robots (stand, the steps, rocks) walk instead: a gated residual never acts
#     in the standing set, so their samples trained nothing it deploys;
#   - flat ground has 8 robots and is paid ten times the walkers' tilt and tilt-rate weights.
#   hexapod-gym train --algo ppo --config train/ablations/ppo_posture_walking_flat_tilt_mujoco.yml --seed 0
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
    domain_randomization: false                             # the nominal plant (pair 3 / pair 7)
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
      - {name: flat, robots: 8, env_kwargs: {task: walk_flat, reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 10.0, tilt_rate: 0.5, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}}}
      - {name: slope, robots: 4, env_kwargs: {task: walk_flat, terrain: slope_side}}
      - {name: heightfield, robots: 4, env_kwargs: {task: walk_flat, terrain: smooth_random}}
