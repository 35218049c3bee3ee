"""Terrain seed pools as text."""

import pytest

from hexapod_gym.terrain.seeds import format_seeds, parse_seeds


def test_seed_specs():
    assert parse_seeds("0-4,10") == [0, 1, 2, 3, 4, 10]
    assert parse_seeds(7) == [7] and parse_seeds(range(3, 6)) == [3, 4, 5]
    assert parse_seeds({"range": [2, 5]}) == [2, 3, 4]  # the YAML form, end excluded
    assert format_seeds(parse_seeds("10000-10099,20000")) == "10000-10099,20000"


@pytest.mark.parametrize(("spec", "error", "match"), [
    ("5-2", ValueError, "ends before"), ("a-b", ValueError, "not a seed"),
    ("1,,2", ValueError, "empty entry"), ([], ValueError, "empty"), ("-3", ValueError, "seed"),
    ([1, 1], ValueError, "repeats"), ([1.5], TypeError, "integers"), (True, TypeError, "int"),
    (3.0, TypeError, "string like"),
])
def test_bad_seed_specs_say_what_is_wrong(spec, error, match):
    with pytest.raises(error, match=match):
        parse_seeds(spec)


def test_the_env_takes_a_text_pool():
    import gymnasium as gym

    import hexapod_gym  # noqa: F401

    env = gym.make("PhantomXPosture-v0", task="walk_random_blocks", terrain_seeds="3-5")
    assert env.unwrapped.terrain_seeds == [3, 4, 5]
    env.close()
