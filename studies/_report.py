"""Where the studies write: ``results/<study>/`` under the repository root (scratch, git-ignored).

    from _report import RESULTS, add_out, tee

    add_out(ap, "my_study")     # --out, default results/my_study/
    args = ap.parse_args(argv)
    with tee(args.out):         # what it prints also goes to results/my_study/report.txt
        ...

A study run as ``python studies/NAME.py`` has studies/ on sys.path, so ``_report`` imports
as a top-level module (as tests/real/test_fault_walk.py imports a study).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The studies' output root: repository-root relative, whatever the working directory.
RESULTS = ROOT / "results"
REPORT = "report.txt"


def add_out(ap: argparse.ArgumentParser, study: str) -> None:
    """``--out DIR``: the study's output folder, default ``results/<study>/``."""
    ap.add_argument("--out", type=Path, default=RESULTS / study,
                    help=f"output folder; what the study prints also goes to its {REPORT} "
                         f"(default: results/{study}/)")


class _Tee:
    def __init__(self, *streams) -> None:
        self.streams = streams

    def write(self, text: str) -> int:
        for s in self.streams:
            s.write(text)
        return len(text)

    def flush(self) -> None:
        for s in self.streams:
            s.flush()

    def __getattr__(self, name):  # isatty, encoding, fileno, ...: the terminal's
        return getattr(self.streams[0], name)


@contextlib.contextmanager
def tee(folder: Path, name: str = REPORT) -> Iterator[Path]:
    """Copy everything printed to stdout inside the block into ``folder/name`` (the folder is
    made; the file rewritten, line-buffered, so a long study's report grows as it prints).
    Yields the report's path; stdout is restored on leaving, also on an error."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    stdout = sys.stdout
    with path.open("w", buffering=1) as f:
        sys.stdout = _Tee(stdout, f)
        try:
            yield path
        finally:
            sys.stdout = stdout
