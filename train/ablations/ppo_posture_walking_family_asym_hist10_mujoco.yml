# Ablation of issue 32 (session 23): pair 8's walking-gated recipe (ppo_posture_walking_flat_tilt_mujoco.yml)
# trained on both plant families at once, with the two levers that should let one actor tell
# them apart. Pairs 3-5 showed that one actor with a 5-period (50 ms) history and no privileged critic
# trades the nominal plant against the randomised family; pair 8 (nominal only) loses +24 / +5 %
# on the randomised plants of the test pool. Three changes from pair 8:
#   - half of every walking group runs on the randomised family (command latency 0-5 periods,
#     compliance slope 32-128, the family of the test pool's randomised plants);
#   - a 10-period history (0.1 s of readings and actions, two decisions; pair 8: 5 periods, 50 ms);
#   - the asymmetric critic of ppo_posture_mixture_asym_mujoco.yml: the critic sees ground truth and
#     the episode's plant, the actor never does (zeroed before its network).
#   hexapod-gym train --algo ppo --config train/ablations/ppo_posture_walking_family_asym_hist10_mujoco.yml --seed 1
PhantomXPosture-v0:
  n_envs: 32
  n_timesteps: 3000000
  policy: hexapod_gym.rl.asymmetric.AsymmetricResidualPPOPolicy   # action layer zeroed; the critic sees the privileged slices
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
    observation_history: 10                                 # the last 10 control periods' readings and actions (0.1 s)
    privileged_observations: true                           # the critic's: ground truth
    privileged_plant: true                                  # the critic's: the episode's plant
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
      domain_randomization: false                           # select on the nominal plant (as pair 8)
    eval_freq: 20000
    n_eval_episodes: 5
    checkpoint_freq: 20000
    task_mixture:                         # 32 robots (hexapod_gym.rl.mixture)
      - {name: blocks, robots: 8}                                             # the entry's task, randomised plants
      - {name: blocks_nominal, robots: 8, env_kwargs: {domain_randomization: false}}
      - {name: flat, robots: 4, env_kwargs: {task: walk_flat, reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 10.0, tilt_rate: 0.5, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}}}
      - {name: flat_nominal, robots: 4, env_kwargs: {task: walk_flat, domain_randomization: false, reward_weights: {progress: 0.0, progress_deficit: 2.0, posture: 0.0, tilt: 10.0, tilt_rate: 0.5, height: 0.0, action: 0.05, energy: 0.0, fall: 50.0}}}
      - {name: slope, robots: 2, env_kwargs: {task: walk_flat, terrain: slope_side}}
      - {name: slope_nominal, robots: 2, env_kwargs: {task: walk_flat, terrain: slope_side, domain_randomization: false}}
      - {name: heightfield, robots: 2, env_kwargs: {task: walk_flat, terrain: smooth_random}}
      - {name: heightfield_nominal, robots: 2, env_kwargs: {task: walk_flat, terrain: smooth_random, domain_randomization: false}}
