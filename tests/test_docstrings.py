"""API docstrings say what and why; measured results, their sessions and dates live in docs/.

The clear-cut cases are checked: a docstring (module, class or function, read with ``ast``, so
comments and strings are not) that names a work session ("session 14") or a 2026 date. The
figures of past runs belong in docs/results.md and the guides, with the command that
regenerates them.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import hexapod_gym

PACKAGE = Path(hexapod_gym.__file__).resolve().parent

#: "session 1" .. "session 99" (any case), and a 2026 date or year.
FORBIDDEN = re.compile(r"\bsessions? [1-9][0-9]?\b|\b2026\b", re.IGNORECASE)

DOC_NODES = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)


def docstring_hits(source: str, name: str = "<string>") -> list[str]:
    """``name:line: object: excerpt`` for every forbidden phrase in ``source``'s docstrings."""
    hits = []
    for node in ast.walk(ast.parse(source, name)):
        if not isinstance(node, DOC_NODES):
            continue
        doc = ast.get_docstring(node, clean=False)
        if not doc:
            continue
        line = node.body[0].lineno if node.body else 1
        for m in FORBIDDEN.finditer(doc):
            excerpt = doc[max(0, m.start() - 40):m.end() + 20].replace("\n", " ")
            hits.append(f"{name}:{line}: {getattr(node, 'name', '<module>')}: ...{excerpt}...")
    return hits


def test_the_check_finds_sessions_and_dates_in_docstrings_only():
    src = ('"""Module: measured in session 14."""\n'
           "# a comment about session 3 is not a docstring\n"
           "class A:\n"
           '    """Timed on 2026-12-22."""\n'
           "    def f(self):\n"
           '        """Sessions 7-9 made it faster."""\n'
           '        s = "session 5"\n'
           "def g():\n"
           '    """A session (no number), 20260 samples, and 12026 ticks are fine."""\n')
    hits = docstring_hits(src)
    assert len(hits) == 3, hits
    assert [h.split(": ")[1] for h in hits] == ["<module>", "A", "f"]


def test_no_session_or_2026_date_in_the_package_docstrings():
    hits = []
    for path in sorted(PACKAGE.rglob("*.py")):
        hits += docstring_hits(path.read_text(encoding="utf-8"),
                               str(path.relative_to(PACKAGE.parent)))
    assert not hits, ("docstrings name a session or a 2026 date; the measured figures belong "
                      "in docs/results.md (or a guide):\n" + "\n".join(hits))
