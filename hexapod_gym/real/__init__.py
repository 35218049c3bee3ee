"""hexapod_gym.real"""
