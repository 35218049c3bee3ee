"""The env speed tool runs and reports every layer (the figures themselves are machine-bound)."""

from hexapod_gym.perf import env_speed


def test_env_speed_tool_reports_every_row(capsys):
    best = env_speed.measure(["--seconds", "0.2", "--repeats", "1"])
    out = capsys.readouterr().out
    assert len(best) == 6
    for name, (wall, cpu) in best.items():
        assert name in out
        assert wall > 0 and cpu > 0
    assert "env residual, zero action" in best
