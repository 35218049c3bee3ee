"""``hexapod-gym benchmark``: uncompensated, classical and learned policies on the dissertation's
experiments, through one code path (the Gymnasium env), with a reproducible report.

Modules: :mod:`~.suites` (scenarios and the quick/full suites), :mod:`~.policies` (policy
specifications and loading), :mod:`~.runner` (jobs, processes, Ray), :mod:`~.report` (CSV, JSON,
Markdown, plots), :mod:`~.perf` (the performance section), :mod:`~.cli`.
"""
