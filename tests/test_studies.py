"""Every study in studies/ is runnable: ``python studies/NAME.py --help`` exits 0 with its usage
(a smoke test; the studies themselves take minutes to hours)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: The studies; modules starting with "_" are their helpers (studies/_report.py), not studies.
STUDIES = sorted(p for p in (ROOT / "studies").glob("*.py") if not p.name.startswith("_"))


def test_there_are_studies_and_scripts_holds_only_the_test_helpers():
    assert len(STUDIES) >= 10
    helpers = {p.name for p in (ROOT / "scripts").glob("*.py")}
    assert all(n.startswith("record_") or n == "rate_guard_hog.py" for n in helpers), helpers


@pytest.mark.parametrize("study", STUDIES, ids=lambda p: p.stem)
def test_every_study_answers_help(study):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    r = subprocess.run([sys.executable, str(study), "--help"], cwd=ROOT, env=env,
                       capture_output=True, text=True, timeout=120, check=False)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "usage:" in r.stdout
