"""Provenance of a saved model: a JSON file beside it with everything needed to reproduce it."""

from __future__ import annotations

import json
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any


def git_commit(repo_dir: str | Path | None = None) -> dict[str, Any]:
    """The git commit of the code and whether the work tree had uncommitted changes."""
    cwd = str(repo_dir or Path(__file__).resolve().parents[2])
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=cwd, capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=cwd, capture_output=True, text=True,
                                    check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


def machine() -> dict[str, Any]:
    """What ran the training."""
    import torch

    return {
        "hostname": platform.node(),
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "cuda": torch.cuda.is_available(),
    }


def write_provenance(
    path: str | Path,
    *,
    config: dict[str, Any],
    seed: int,
    total_timesteps: int,
    wall_time_s: float,
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write ``path`` (JSON): git commit, full command, config, seed, steps, wall time, machine."""
    import stable_baselines3

    record = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "git": git_commit(),
        "command": shlex.join([sys.executable, *sys.argv]),
        "config": config,
        "seed": seed,
        "total_timesteps": int(total_timesteps),
        "wall_time_s": float(wall_time_s),
        "machine": machine(),
        "stable_baselines3": stable_baselines3.__version__,
        **(extra or {}),
    }
    path = Path(path)
    path.write_text(json.dumps(record, indent=2, default=str) + "\n")
    return path
