"""The package's Markdown tables, through tabulate (the library behind pandas' ``to_markdown``).

Every report, tool and script that writes a table gives its header and rows of already formatted
cells here (the numbers' formats stay the callers'): :func:`markdown_table` pads the columns, writes
the ``|---|`` rule and escapes a ``|`` inside a cell (``max |Δz|``), which the hand-built tables
did not. Imported lazily by the callers' functions, so ``--help`` does not pay tabulate's import.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence


def _cell(c: object) -> str:
    return ("" if c is None else str(c)).replace("|", "\\|")


def markdown_table(header: Sequence[object], rows: Iterable[Sequence[object]],
                   align: Sequence[str] | None = None) -> str:
    """A GitHub Markdown table (no trailing newline) of ``header`` and ``rows``; cells are shown
    as ``str(cell)`` (None as an empty cell), never re-parsed as numbers. ``align``: one of
    "left"/"right"/"center" per column (default all left). A short row is padded with empty
    cells (tabulate would drop the header's extra columns)."""
    from tabulate import tabulate

    n = len(header)
    body = [[_cell(c) for c in r] + [""] * (n - len(r)) for r in rows]
    return tabulate(body, headers=[_cell(h) for h in header], tablefmt="github",
                    disable_numparse=True, colalign=align)
