"""The dissertation's experiments (SPEC §4; Tikam 2018 §6.2, §7.3, Appendix E) as simulator
scenarios, each run compensated and uncompensated.

    from hexapod_gym.scenarios import run_scenario
    r = run_scenario("walk_table_e1", "compensated", seed=0, start_dx_m=0.025)
    r.metrics["max_abs_roll_deg"], r.trace, r.steps, r.saturation_side

Command line: ``python -m hexapod_gym.scenarios NAME [--mode both] [--seed] [--out DIR]``;
sim-vs-dissertation report: ``python -m hexapod_gym.scenarios.report [--quick]``.

Modules: :mod:`~.schedules` (step-test setpoints), :mod:`~.drivers` (the walking operator),
:mod:`~.registry` (scenarios and options), :mod:`~.runner` (the loop), :mod:`~.result`
(recording, ground truth), :mod:`~.characterise` (step tests), :mod:`~.saturation`
(saturation history, oscillation between limits), :mod:`~.output` and :mod:`~.plot` (files),
:mod:`~.dissertation` (reference values and criteria), :mod:`~.report`.
"""

from hexapod_gym.episode.experiments import EXPERIMENTS, experiment_names, get_experiment
from hexapod_gym.scenarios.result import ScenarioResult
from hexapod_gym.scenarios.runner import RunRequest, plan_runs, run_many, run_scenario

__all__ = [
    "EXPERIMENTS",
    "RunRequest",
    "ScenarioResult",
    "experiment_names",
    "get_experiment",
    "plan_runs",
    "run_many",
    "run_scenario",
]
