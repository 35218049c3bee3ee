"""hexapod-gym training-speed: PPO learning on a layout, decisions per wall second."""

from hexapod_gym import cli


def test_training_speed_rows_run_and_report_whole_rollouts(capsys):
    assert cli.main(["training-speed", "--steps", "16", "--n-steps", "8", "--rows", "3"]) == 0
    out = capsys.readouterr().out
    assert "train/ppo.yml, n_steps 8" in out and "/work" not in out
    row = next(line for line in out.splitlines() if line.startswith("| one process"))
    rate = float(row.split("|")[3])
    assert rate > 0


def test_training_speed_rejects_unknown_rows(capsys):
    import pytest

    with pytest.raises(SystemExit) as exc:
        cli.main(["training-speed", "--rows", "9"])
    assert exc.value.code == 2
    assert "rows are 1..8" in capsys.readouterr().err


def test_training_speed_concurrent_runs_sum_two_learners(capsys):
    """Row 5 runs two PPO learners in their own processes at once and sums their rates."""
    assert cli.main(["training-speed", "--steps", "16", "--n-steps", "8", "--rows", "5"]) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("| 2 runs at once"))
    assert float(row.split("|")[3]) > 0


def test_a_concurrent_run_that_dies_is_an_error_not_a_hang():
    """A run whose process fails cannot report its rate: measure_concurrent raises at once."""
    import pytest

    from hexapod_gym.perf import training_speed

    with pytest.raises(RuntimeError, match="concurrent training run failed"):
        training_speed.measure_concurrent(None, 2, 2, False, 16, 2)  # no config: both die
