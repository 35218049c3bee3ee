#!/usr/bin/env python
"""Train a residual policy: ``python train/train.py --algo ppo --seed 0`` (see --help).

A thin wrapper of ``hexapod-gym train`` (hexapod_gym/rl/cli.py); configs are train/<algo>.yml.
"""

import sys

from hexapod_gym.rl.cli import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
