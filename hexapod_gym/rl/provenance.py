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
    """The package version, and from a checkout its git commit and whether it had changes."""
    from hexapod_gym import resources
    from hexapod_gym._version import __version__

    record: dict[str, Any] = {"commit": None, "dirty": None, "version": __version__}
    cwd = repo_dir or resources.source_root()
    if cwd is None:  # an installed package: the version is all there is
        return record
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=str(cwd), capture_output=True,
                                text=True, check=True).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                    cwd=str(cwd), capture_output=True, text=True,
                                    check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError):
        return record
    return {**record, "commit": commit, "dirty": dirty}


def relative_paths(value: Any, roots: list[Path]) -> Any:
    """``value`` (nested dicts / lists / strings) with every ``root/`` prefix removed from paths."""
    if isinstance(value, dict):
        return {k: relative_paths(v, roots) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [relative_paths(v, roots) for v in value]
    if isinstance(value, (str, Path)):
        text = str(value)
        for root in roots:
            text = text.replace(f"{root}{os.sep}", "")
        return text
    return value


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
    git: dict[str, Any] | None = None,
) -> Path:
    """Write ``path`` (JSON): git commit, full command, config, seed, steps, wall time, machine.

    Paths inside the repository (installed: the package data) are recorded relative to it.
    ``git``: the :func:`git_commit` taken when the run started (the code that trained; the
    checkout may have moved on by the time the model is saved); None takes it now.
    """
    import stable_baselines3

    from hexapod_gym import resources

    record = {
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "git": git if git is not None else git_commit(),
        "command": shlex.join([sys.executable, *sys.argv]),
        "config": config,
        "seed": seed,
        "total_timesteps": int(total_timesteps),
        "wall_time_s": float(wall_time_s),
        "machine": machine(),
        "stable_baselines3": stable_baselines3.__version__,
        **(extra or {}),
    }
    record = relative_paths(record, [resources.data_root()])
    path = Path(path)
    path.write_text(json.dumps(record, indent=2, default=str) + "\n")
    return path
