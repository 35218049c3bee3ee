"""hexapod_gym.envs"""
