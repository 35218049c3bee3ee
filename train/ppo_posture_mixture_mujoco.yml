# The task mixture of issue 32 on the batched MuJoCo layout of ppo_posture_tuned_mujoco.yml: the
# same reward, base controller (classical_tuned), pools and PPO settings, with
#   - the robots split over tasks (hexapod_gym.rl.mixture): 16 on random block fields, 4 on flat
#     ground, 4 on slopes and smooth heightfields, 6 standing (stand, the height / roll / pitch
#     step tests), 2 on rocks; each group its own batched vector env;
#   - a history of the last 5 control periods' readings and actions (50 ms) in the observation (observation_history),
#     so that the command latency and the servo compliance can be inferred;
#   - the plant family with latency from 0 (command_latency_steps [0, 5], compliance slope
#     32-128), the nominal plant's 0 included.
# Model selection stays on the held-out block fields (eval_env_kwargs). TensorBoard shows the
# reward terms and the posture metrics per group (posture/<group>/...):
#   hexapod-gym train --algo ppo --config train/ppo_posture_mixture_mujoco.yml --seed 0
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
  learning_rate: 3.0e-4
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
