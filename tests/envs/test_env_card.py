"""docs/ENV_CARD.md's observation, reward and info tables are the code's (hexapod_gym.envs.card)."""

from __future__ import annotations

from pathlib import Path

import pytest

from hexapod_gym.envs import card
from hexapod_gym.episode import observation, rewards, tasks

CARD = Path(__file__).resolve().parents[2] / "docs" / "ENV_CARD.md"


def test_the_committed_card_matches_the_code():
    _, changed = card.render(CARD.read_text())
    assert not changed, f"ENV_CARD.md's {changed} table(s) are stale: run {card.COMMAND}"
    assert card.main(["--check", str(CARD)]) == 0


def test_the_tables_list_every_slice_and_term_the_env_has():
    """Every observation slice and every reward term appears, with its size and default
    weight; a slice without a description or a term without a docstring is an error."""
    import gymnasium as gym

    import hexapod_gym  # noqa: F401 - registers the env

    env = gym.make("PhantomXPosture-v0", privileged_observations=True)
    try:
        slices = env.unwrapped.observation_slices
    finally:
        env.close()
    obs = observation.observation_table()
    for name, sl in slices.items():
        assert f"| `{name}`" in obs and f"| {sl.stop - sl.start} |" in obs, name
    rew = rewards.reward_table()
    for name in rewards.REWARD_TERMS:
        assert f"| {name} | " in rew, name
    assert rew.count("\n") == len(rewards.REWARD_TERMS) + 2
    assert "| tilt_rate |" in rew and "| 10 |" in rew  # fall's default weight


def test_the_info_table_lists_every_key_a_step_reports():
    """The keys of a step's info are the active reward terms, then INFO_CONTENT's, in its
    order (the table is made from INFO_CONTENT: a key the env adds without a description, or
    a description of a key the env no longer has, fails here)."""
    import gymnasium as gym
    import numpy as np

    import hexapod_gym  # noqa: F401 - registers the env

    env = gym.make("PhantomXPosture-v0", episode_seconds=0.01)  # one step: the last
    try:
        env.reset(seed=0)
        *_, info = env.step(np.zeros(6))
    finally:
        env.close()
    keys = list(info)
    n_terms = sum(k.startswith("reward_") for k in keys)
    assert n_terms and all(k.startswith("reward_") for k in keys[:n_terms])
    assert keys[n_terms:] == [*tasks.INFO_CONTENT, "episode_metrics"]
    table = tasks.info_table()
    assert all(f"| `{k}` |" in table for k in tasks.INFO_CONTENT)


def test_a_stale_or_unmarked_card_is_named(tmp_path, monkeypatch):
    path = tmp_path / "card.md"
    path.write_text(CARD.read_text().replace("| progress | w ·", "| progress | 2 w ·"))
    assert card.main(["--check", str(path)]) == 1
    assert card.main([str(path)]) == 0 and card.main(["--check", str(path)]) == 0
    path.write_text("no markers here\n")
    with pytest.raises(ValueError, match="generated: observation"):
        card.main(["--check", str(path)])
    monkeypatch.delitem(observation.SLICE_CONTENT, "foot_forces")
    with pytest.raises(ValueError, match="foot_forces"):
        observation.observation_table()
