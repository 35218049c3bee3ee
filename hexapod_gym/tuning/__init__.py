"""Tuning of the classical posture controller's gains (issue 19): an Optuna study over the VMC
and leg force gains and limits of the standing and walking parameter sets
(:mod:`~hexapod_gym.tuning.space`), scored on the training terrain pool
(:mod:`~hexapod_gym.tuning.objective`), stored resumably (:mod:`~hexapod_gym.tuning.study`),
shipped as the policy ``classical_tuned`` (:mod:`~hexapod_gym.tuning.export`, files by
:mod:`~hexapod_gym.control.params_io`), with a sensitivity report
(:mod:`~hexapod_gym.tuning.sensitivity`) and a Monte Carlo robustness check over the
domain-randomised plants (:mod:`~hexapod_gym.tuning.robustness`).

``add_arguments(parser)`` and ``main(args)`` are the ``hexapod-gym tune`` subcommand.
"""

from hexapod_gym.tuning.cli import add_arguments, main

__all__ = ["add_arguments", "main"]
