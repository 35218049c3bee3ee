# The tuned posture recipe (ppo_posture_tuned.yml) at the batched layout of issue 28: MuJoCo,
# 32 robots per env step in 2 worker processes of 16 (each worker's robots stepped at once by
# hexapod_gym.backends.mujoco_batch.MujocoRobots as one mujoco.batch, the controller batched
# over them), the PPO learner in the main process on one torch thread (learner_threads). What
# `make train` runs; the same reward, plant family, pools and settings as ppo_posture_tuned.yml,
# except the engine, n_envs 32 (n_steps 64 x 32 = 2048 samples per rollout, twice the 512 x 2
# of the PyBullet recipe), and robots_per_process 16:
#   hexapod-gym train --algo ppo --config train/ppo_posture_tuned_mujoco.yml --seed 0
#   hexapod-gym training-speed --config train/ppo_posture_tuned_mujoco.yml --rows 7 8
#                                              # its decisions per wall second (row 8)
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
    domain_randomization: {compliance_slope_ticks: [32, 128], command_latency_steps: [2, 5]}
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
