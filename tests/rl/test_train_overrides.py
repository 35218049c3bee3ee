"""``hexapod-gym train --env-kwarg KEY=VALUE``: one env option of the config overridden, checked
as the env checks it before anything trains."""

from __future__ import annotations

import pytest

from hexapod_gym._command import UsageError
from hexapod_gym.rl.cli import env_kwarg_overrides

BASE = {"task": "walk_random_blocks", "domain_randomization": {"command_latency_steps": [2, 5]}}


def test_overrides_are_yaml_values_over_the_configs_env_kwargs():
    out = env_kwarg_overrides(["observation_history=5",
                               "domain_randomization={command_latency_steps: [0, 5]}"], BASE)
    assert out == {"task": "walk_random_blocks", "observation_history": 5,
                   "domain_randomization": {"command_latency_steps": [0, 5]}}
    assert BASE["domain_randomization"] == {"command_latency_steps": [2, 5]}  # not changed
    assert env_kwarg_overrides([], BASE) == BASE


@pytest.mark.parametrize("pair, match", [
    ("observation_history", "KEY=VALUE"),
    ("=5", "KEY=VALUE"),
    ("observation_history=[1", "not YAML"),
    ("no_such_option=1", "no_such_option"),
    ("observation_history=99", "observation_history"),
    ("observation_history=yes", "observation_history"),  # YAML's yes is True: not an integer
])
def test_bad_overrides_are_named_before_training(pair, match):
    with pytest.raises(UsageError, match=match):
        env_kwarg_overrides([pair], BASE)
