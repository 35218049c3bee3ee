"""Every study in studies/ writes under ``results/`` by default (issue 30 item 5): it has an
``--out`` option whose default lies under the repository's results/ folder, either through
``_report.add_out(ap, NAME)`` (``results/NAME/``) or an ``add_argument("--out", default=...)``.
Read from each study's source (ast), not by running it: fast. The slow ``--help`` run of
every study is tests/test_studies.py."""

from __future__ import annotations

import ast
import io
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
STUDIES = sorted(p for p in (ROOT / "studies").glob("*.py") if not p.name.startswith("_"))


def _evaluate(node: ast.expr) -> Path | None:
    """A default expression built from literals, ROOT, RESULTS and Path, as a path (relative
    ones taken from the repository root, where the studies are run); None if it is not one."""
    names = {"ROOT": ROOT, "RESULTS": RESULTS, "Path": Path}
    try:
        value = eval(compile(ast.Expression(node), "<default>", "eval"),
                     {"__builtins__": {}}, names)
    except Exception:  # noqa: BLE001 - any other expression: not a known path
        return None
    if not isinstance(value, (str, Path)):
        return None
    path = Path(value)
    return path if path.is_absolute() else ROOT / path


def out_defaults(source: str) -> list[Path | None]:
    """The defaults of the ``--out`` options the source declares (None: no usable default)."""
    found: list[Path | None] = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
        if name == "add_out" and len(node.args) == 2 and isinstance(node.args[1], ast.Constant):
            found.append(RESULTS / node.args[1].value)
        elif (name == "add_argument" and node.args and isinstance(node.args[0], ast.Constant)
              and node.args[0].value == "--out"):
            default = next((k.value for k in node.keywords if k.arg == "default"), None)
            found.append(None if default is None else _evaluate(default))
    return found


def under_results(path: Path | None) -> bool:
    return path is not None and path.resolve() != RESULTS and path.resolve().is_relative_to(
        RESULTS)


def test_the_check_reads_each_way_of_declaring_out():
    assert out_defaults('add_out(ap, "x")') == [RESULTS / "x"]
    assert out_defaults('ap.add_argument("--out", default="results/x")') == [RESULTS / "x"]
    assert out_defaults('ap.add_argument("--out", default=ROOT / "results" / "x" / "a.png")'
                        ) == [RESULTS / "x" / "a.png"]
    assert out_defaults('ap.add_argument("--out", type=Path, default=RESULTS / "x")'
                        ) == [RESULTS / "x"]
    assert out_defaults('ap.add_argument("--out", type=Path, default=Path("results/x"))'
                        ) == [RESULTS / "x"]
    for src in ('ap.add_argument("--out", default=None)', 'ap.add_argument("--out")',
                'ap.add_argument("--out", default="docs/reports/x")', 'ap.add_argument("--n")'):
        assert not any(under_results(p) for p in out_defaults(src)), src


def test_there_are_studies():
    assert len(STUDIES) >= 10


@pytest.mark.parametrize("study", STUDIES, ids=lambda p: p.stem)
def test_every_study_writes_under_results_by_default(study):
    defaults = out_defaults(study.read_text())
    assert defaults, f"{study.name}: no --out option (studies/_report.py: add_out)"
    assert all(under_results(p) for p in defaults), (
        f"{study.name}: --out default {defaults} not under results/")


def test_report_helper_tees_stdout_into_the_folder_and_restores_it(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "studies"))
    import _report

    assert _report.RESULTS == RESULTS
    import argparse

    ap = argparse.ArgumentParser()
    _report.add_out(ap, "some_study")
    assert ap.parse_args([]).out == RESULTS / "some_study"
    screen = io.StringIO()
    monkeypatch.setattr(sys, "stdout", screen)
    with _report.tee(tmp_path / "a" / "b") as path:
        print("row 1")
        print("row 2", flush=True)
    assert sys.stdout is screen
    assert path == tmp_path / "a" / "b" / "report.txt"
    assert path.read_text() == screen.getvalue() == "row 1\nrow 2\n"
    with pytest.raises(RuntimeError), _report.tee(tmp_path, "x.txt"):
        print("before the error")
        raise RuntimeError
    assert sys.stdout is screen and (tmp_path / "x.txt").read_text() == "before the error\n"
