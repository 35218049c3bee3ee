"""The shape every ``hexapod-gym`` subcommand has, so the CLI is one argparse tree.

A command module defines

* ``add_arguments(parser)``: fills an :class:`argparse.ArgumentParser` (the ``hexapod-gym``
  subparser, or the module's own parser under ``python -m``);
* ``run(args) -> int``: does the work; bad input it finds after parsing raises
  :class:`UsageError`, which becomes argparse's one-line ``usage ... error: ...`` with exit
  status 2, the same as a bad option;
* ``main(argv=None)``: ``return standalone(add_arguments, run, argv, prog=..., description=...)``
  so ``python -m hexapod_gym.<module>`` works like ``hexapod-gym <command>``.

:mod:`hexapod_gym.cli` imports only the module of the command given, fills its subparser with
that module's ``add_arguments`` and calls ``run`` (see :func:`execute`). The value parsers below
give out-of-range values the same one-line error everywhere.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

AddArguments = Callable[[argparse.ArgumentParser], None]
Run = Callable[[argparse.Namespace], "int | None"]


class UsageError(ValueError):
    """Bad command-line input found after parsing: reported as ``prog: error: <message>``."""


def execute(parser: argparse.ArgumentParser, run: Run, args: argparse.Namespace,
            argv: Sequence[str]) -> int:
    """``run(args)``; a :class:`UsageError` becomes ``parser.error`` (usage line, exit 2).

    ``args.command_argv`` is set to ``argv``, the command's own arguments (what follows the
    command name), for a report that records how it was made.
    """
    from hexapod_gym._log import show_progress

    show_progress()  # the library's progress records, as lines on stderr
    args.command_argv = list(argv)
    try:
        return int(run(args) or 0)
    except UsageError as exc:
        parser.error(str(exc))
    return 2  # not reached: parser.error exits


def standalone(add_arguments: AddArguments, run: Run, argv: Sequence[str] | None = None, *,
               prog: str, description: str | None = None) -> int:
    """The ``main`` of a command module: its own parser, same arguments and errors."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    add_arguments(parser)
    argv = list(sys.argv[1:] if argv is None else argv)
    return execute(parser, run, parser.parse_args(argv), argv)


def writable_folder(path: str | Path, option: str = "--out") -> Path:
    """``path`` as a folder this process can write into, made if missing; a
    :class:`UsageError` naming ``option`` when it cannot be (checked before any work, so a
    long run does not fail at its end)."""
    path = Path(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as exc:
        raise UsageError(f"{option} {path}: cannot write there "
                         f"({exc.strerror or type(exc).__name__})") from None
    return path


def require(*modules: str) -> None:
    """Check that the top-level ``modules`` are installed, before any work (found, not
    imported): a missing one raises ModuleNotFoundError, which the ``hexapod-gym`` front end
    reports as one line naming the extra that installs it."""
    for name in modules:
        if importlib.util.find_spec(name) is None:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)


def _number(text: str, kind: type, check: Callable[[float], bool], what: str) -> float:
    try:
        v = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not (math.isfinite(v) and check(v)):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text}")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _number(text, float, lambda v: v > 0, "a finite number > 0")


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _number(text, float, lambda v: v >= 0, "a finite number >= 0")


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return int(_number(text, int, lambda v: v >= 1, "an integer >= 1"))


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return int(_number(text, int, lambda v: v >= 0, "an integer >= 0"))
