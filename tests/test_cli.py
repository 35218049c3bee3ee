"""The ``hexapod-gym`` front end: version, usage lines, exit codes, missing-extra errors."""

import argparse
import importlib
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


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_subcommand_usage_names_the_subcommand(command, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main([command, "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: hexapod-gym {command} [-h]")
    assert cli.COMMANDS[command][1] in " ".join(out.split())  # the description is the help line


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    out = capsys.readouterr().out
    for name, (_, help_) in cli.COMMANDS.items():
        assert name in out and help_.split()[0] in out


@pytest.mark.parametrize("command", [c for c, (m, _) in cli.COMMANDS.items() if m])
def test_each_module_fills_its_own_subparser_and_runs_standalone(command):
    """The subparser is filled by the module's add_arguments: `python -m` on the module gives
    the same options as `hexapod-gym COMMAND` (one argument list, two front doors)."""
    module = importlib.import_module(cli.COMMANDS[command][0])
    assert callable(module.add_arguments) and callable(module.run) and callable(module.main)
    _, parsers = cli.build_parser(command)
    standalone = argparse.ArgumentParser(prog=f"hexapod-gym {command}")
    module.add_arguments(standalone)
    assert parsers[command].format_usage() == standalone.format_usage()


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
    assert "argument --seconds: must be a finite number > 0, got -1" in capsys.readouterr().err
    for argv, message in [
        (["benchmark", "--policies", "no_such_policy"], "error: policy 'no_such_policy'"),
        (["benchmark", "--only", "swim"], "unknown experiment"),
        (["benchmark", "--repeats", "0"], "argument --repeats: must be an integer >= 1, got 0"),
        (["speed", "--seconds", "nan"], "argument --seconds: must be a finite number > 0"),
        (["train", "--timesteps", "1.5"], "argument --timesteps: must be an integer >= 1"),
        (["vector-speed", "--ns", "0"], "argument --ns: must be an integer >= 1, got 0"),
        (["scenario"], "a scenario NAME is required"),
        (["evaluate", "--terrain-seeds", "3"], "lie in the train pool"),
    ]:
        with pytest.raises(SystemExit) as exc:
            cli.main(argv)
        assert exc.value.code == 2, argv
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert lines[0].startswith(f"usage: hexapod-gym {argv[0]}"), err
        assert lines[-1].startswith(f"hexapod-gym {argv[0]}: error:") and message in err, err


def _cli_without(module: str, *argv: str) -> subprocess.CompletedProcess:
    """Run the CLI in a fresh interpreter in which ``module`` cannot be imported."""
    code = (f"import sys; sys.modules[{module!r}] = None; from hexapod_gym.cli import main; "
            f"sys.exit(main({list(argv)!r}))")
    return subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("missing", ["stable_baselines3", "torch"])
def test_missing_rl_extra_is_one_line_naming_the_extra(missing):
    help_ = _cli_without(missing, "train", "--help")  # the options are readable without it
    assert help_.returncode == 0 and help_.stdout.startswith("usage: hexapod-gym train")
    res = _cli_without(missing, "train", "--algo", "ppo")
    assert res.returncode == 2
    assert res.stderr == ("error: hexapod-gym train needs the rl extra: "
                          "pip install 'hexapod_gym[rl]'\n")
    assert res.stdout == ""


def test_a_missing_module_that_is_no_extra_still_raises():
    res = _cli_without("hexapod_gym.perf.sim_speed", "speed")
    assert res.returncode == 1
    assert "Traceback" in res.stderr and "ModuleNotFoundError" in res.stderr
    assert "pip install" not in res.stderr
