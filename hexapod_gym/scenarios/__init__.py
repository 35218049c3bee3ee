"""hexapod_gym.scenarios"""
