"""The compiled core's on-disk cache works where the package itself is read-only (an installed
wheel in a system site-packages): numba then caches in the per-user cache directory
($XDG_CACHE_HOME/numba), so a second process loads the kernels instead of compiling them.

The package's folder is made unwritable for numba by its own writability check (its in-tree
cache locator's ``ensure_cache_path``, numba/core/caching.py) raising PermissionError, as it
does on a read-only site-packages; this machine's tests run as root, who can write anywhere."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PROBE = r"""
import json
import numba.core.caching as caching

def read_only(self):
    raise PermissionError("read-only site-packages")

caching.InTreeCacheLocator.ensure_cache_path = read_only
import numpy as np
from hexapod_gym.core.servo import ServoRows, sample_present

st = ServoRows(1)
sample_present(np.zeros(1, np.int64), st.step_count, st.pp_every, st.ticks, st.present)
print(json.dumps({"hits": sum(sample_present.stats.cache_hits.values()),
                  "misses": sum(sample_present.stats.cache_misses.values())}))
"""


def _run(tmp_path: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(XDG_CACHE_HOME=str(tmp_path / "cache"), PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", PROBE], env=env, capture_output=True, text=True,
                         timeout=300, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_kernels_cache_per_user_when_the_package_is_read_only(tmp_path):
    first = _run(tmp_path)
    assert first["misses"] == 1 and first["hits"] == 0
    cached = list((tmp_path / "cache" / "numba").rglob("*.nbi"))
    assert cached, "no cache index in the per-user numba cache"
    second = _run(tmp_path)
    assert second["hits"] == 1 and second["misses"] == 0
