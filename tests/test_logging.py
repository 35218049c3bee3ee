"""The package logs, its front-ends print: no ``print`` in library code, and the front-ends'
show_progress sends the library's records to standard error."""

from __future__ import annotations

import ast
import logging
from pathlib import Path

from hexapod_gym import _log

PACKAGE = Path(__file__).resolve().parents[1] / "hexapod_gym"
#: Functions that are front-ends: a command's main / run, or any function of the parsed
#: command line (a parameter named ``args`` or ``argv``), and what they define inside.
FRONT_END_NAMES = {"main", "run", "_main"}


def _is_front_end(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    params = {a.arg for a in (*fn.args.posonlyargs, *fn.args.args, *fn.args.kwonlyargs)}
    return fn.name in FRONT_END_NAMES or bool(params & {"args", "argv"})


def _library_prints(path: Path, root: Path = PACKAGE) -> list[str]:
    found = []

    def visit(node, front: bool, where: str) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(child, front or _is_front_end(child), f"{where}.{child.name}".lstrip("."))
                continue
            if (isinstance(child, ast.Call) and isinstance(child.func, ast.Name)
                    and child.func.id == "print" and not front):
                found.append(f"{path.relative_to(root)}:{child.lineno} ({where or 'module'})")
            visit(child, front, where)

    visit(ast.parse(path.read_text()), path.name in ("cli.py", "__main__.py"), "")
    return found


def test_library_code_does_not_print():
    bad = [hit for p in sorted(PACKAGE.rglob("*.py")) for hit in _library_prints(p)]
    assert not bad, ("print outside the command-line front-ends (log through "
                     "logging.getLogger(__name__) instead):\n" + "\n".join(bad))


def test_the_scan_finds_a_library_print_and_spares_front_ends(tmp_path):
    path = tmp_path / "probe.py"
    path.write_text("def helper():\n    print('x')\n"
                    "def main(argv=None):\n    def inner():\n        print('ok')\n    print('ok')\n"
                    "def _measure(args):\n    print('table')\n")
    assert _library_prints(path, tmp_path) == ["probe.py:2 (helper)"]


def test_show_progress_sends_info_to_the_current_stderr_once(capsys):
    logger = logging.getLogger("hexapod_gym.some.module")
    root = logging.getLogger(_log.ROOT)
    saved = (root.level, list(root.handlers))
    # as a fresh process has it (an earlier CLI test in this session may have shown progress)
    root.setLevel(logging.NOTSET)
    root.handlers[:] = [h for h in root.handlers if not isinstance(h, _log._CurrentStderr)]
    try:
        logger.info("before: not shown")
        _log.show_progress()
        _log.show_progress()
        logger.info("trial 3: distance 1.2")
        out = capsys.readouterr()
        assert out.err.count("trial 3: distance 1.2") == 1 and "before" not in out.err
        assert out.out == ""
    finally:
        root.setLevel(saved[0])
        root.handlers[:] = saved[1]


def test_every_logger_is_under_the_package_logger_even_run_as_main():
    """A module that runs as ``python -m`` is ``__main__``: a ``getLogger(__name__)`` there
    would log outside ``hexapod_gym`` and the front-end would show nothing (the rollout's
    progress markers, which the signal tests wait for, went missing so)."""
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        text = path.read_text()
        if '__name__ == "__main__"' in text and "getLogger(__name__)" in text:
            bad.append(str(path.relative_to(PACKAGE)))
    assert not bad, f"name the logger of these runnable modules: {bad}"


def test_a_python_m_front_end_shows_the_library_progress():
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONPATH": str(PACKAGE.parent)}
    r = subprocess.run([sys.executable, "-m", "hexapod_gym.rollout.run", "--backend", "sim",
                        "--seconds", "0.05", "--no-stand-up", "--no-sit-down"],
                       capture_output=True, text=True, env=env, cwd=PACKAGE.parent,
                       timeout=120, check=False)
    assert r.returncode == 0, r.stderr[-1000:]
    assert "rollout: start-up" in r.stderr and "rollout: control" in r.stderr
