"""The ``hexapod-gym`` front end: version, usage lines, exit codes, missing-extra errors."""

import subprocess
import sys

import pytest

import hexapod_gym
from hexapod_gym import cli


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"hexapod-gym {hexapod_gym.__version__}\n"


@pytest.mark.parametrize("command", ["speed", "env-speed", "vector-speed", "converge", "train",
                                     "benchmark", "scenario", "evaluate", "identify"])
def test_subcommand_usage_names_the_subcommand(command, capsys):
    argv0 = sys.argv[0]
    with pytest.raises(SystemExit) as exc:
        cli.main([command, "--help"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: hexapod-gym {command} [-h]")
    assert sys.argv[0] == argv0  # restored after the command


def test_bad_usage_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["stand", "--no-such-option"])
    assert exc.value.code == 2
    assert "unrecognized arguments: --no-such-option" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        cli.main([])
    assert exc.value.code == 2


def test_out_of_range_values_and_unknown_policies_are_one_line_errors(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["stand", "--seconds", "-1"])
    assert exc.value.code == 2
    assert "--seconds: must be a positive number of seconds" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        cli.main(["benchmark", "--policies", "no_such_policy"])
    assert str(exc.value.code).startswith("error: policy 'no_such_policy'")
    with pytest.raises(SystemExit) as exc:
        cli.main(["benchmark", "--only", "swim"])
    assert "unknown experiment" in str(exc.value.code)


def _cli_without(module: str, *argv: str) -> subprocess.CompletedProcess:
    """Run the CLI in a fresh interpreter in which ``module`` cannot be imported."""
    code = (f"import sys; sys.modules[{module!r}] = None; from hexapod_gym.cli import main; "
            f"sys.exit(main({list(argv)!r}))")
    return subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("missing", ["stable_baselines3", "torch"])
@pytest.mark.parametrize("argv", [("train", "--help"), ("train", "--algo", "ppo")])
def test_missing_rl_extra_is_one_line_naming_the_extra(missing, argv):
    res = _cli_without(missing, *argv)
    assert res.returncode == 2
    assert res.stderr == ("error: hexapod-gym train needs the rl extra: "
                          "pip install 'hexapod_gym[rl]'\n")
    assert res.stdout == ""


def test_a_missing_module_that_is_no_extra_still_raises():
    res = _cli_without("hexapod_gym.perf.sim_speed", "speed")
    assert res.returncode == 1
    assert "Traceback" in res.stderr and "ModuleNotFoundError" in res.stderr
    assert "extra" not in res.stderr
