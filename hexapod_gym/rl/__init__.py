"""Residual reinforcement learning on top of the classical posture controller (SB3 + torch).

Reusable pieces; the command-line scripts and YAML configs live in the top-level ``train/``.
"""
