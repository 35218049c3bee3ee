"""The fixture recorders of ``scripts/`` (not a package) as modules, for the tests that replay
their cases: ``load_recorder("record_backend_fixtures")``. Importable from any test because
pytest puts ``tests/`` (the folder of the root conftest.py) on sys.path."""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

SCRIPTS = Path(__file__).resolve().parents[1] / "scripts"


def load_recorder(name: str) -> ModuleType:
    """``scripts/<name>.py`` imported as module ``name``."""
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
