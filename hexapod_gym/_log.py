"""Logging of the package: library code logs, the command-line front-ends show it.

Library modules log through ``logging.getLogger(__name__)`` (progress at INFO, problems at
WARNING; the env's warnings go through Gymnasium's logger); as a library should, the package
installs no handler of its own beyond ``logging.NullHandler``, so a program that imports it
decides what is shown. The front-ends (``hexapod-gym``, the ``python -m`` commands) call
:func:`show_progress`, which sends the package's INFO records to standard error as plain lines
(standard output stays the commands' results).
"""

from __future__ import annotations

import logging
import sys

#: The package's root logger name.
ROOT = "hexapod_gym"


class _CurrentStderr(logging.StreamHandler):
    """A stream handler writing to whatever ``sys.stderr`` is at each record (a test's capture,
    a redirected stream), not to the stream of when it was made."""

    def __init__(self) -> None:
        super().__init__(sys.stderr)

    def emit(self, record: logging.LogRecord) -> None:
        self.stream = sys.stderr
        super().emit(record)


def show_progress(level: int = logging.INFO) -> None:
    """Show the package's log records of ``level`` and above on standard error, one plain line
    each (idempotent: one handler however often it is called)."""
    logger = logging.getLogger(ROOT)
    logger.setLevel(level)
    if not any(isinstance(h, _CurrentStderr) for h in logger.handlers):
        handler = _CurrentStderr()
        handler.setFormatter(logging.Formatter("%(message)s"))
        logger.addHandler(handler)


logging.getLogger(ROOT).addHandler(logging.NullHandler())
