"""Where the package's data lives: the URDF, the shipped policies and the training configs.

In the source tree (and an editable install) they sit at the top of the repository -
``assets/urdf/``, ``baselines/<name>/``, ``train/<algo>.yml`` - which stays their source of
truth; an installed wheel carries copies of them, with the same relative paths, in the package
as ``hexapod_gym/_data/`` (setup.py puts them there). :func:`data_root` picks the one that
exists, so every function here works in both layouts.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

#: File name of the PhantomX MK-II URDF under assets/urdf/ (written by hexapod_gym.robot.urdf).
URDF_NAME = "phantomx_mk2.urdf"
#: Folder of the package data inside an installed wheel.
INSTALLED_DATA = "_data"
#: Files every shipped policy folder holds.
POLICY_FILES = ("model.zip", "vecnormalize.pkl", "provenance.json")


def package_dir() -> Path:
    """The ``hexapod_gym`` package folder (found with importlib.resources)."""
    return Path(str(resources.files("hexapod_gym")))


def source_root() -> Path | None:
    """The repository root when the package runs from a source checkout, else None."""
    root = package_dir().parent
    return root if (root / "pyproject.toml").is_file() and (root / "setup.py").is_file() else None


def data_root() -> Path:
    """Folder holding ``assets/``, ``baselines/`` and ``train/``: installed copy or checkout."""
    installed = package_dir() / INSTALLED_DATA
    if installed.is_dir():
        return installed
    root = source_root()
    if root is None:
        raise FileNotFoundError(
            f"hexapod_gym data not found: no {installed} (installed wheel) and no source "
            f"checkout above {package_dir()}; reinstall hexapod_gym"
        )
    return root


def urdf_path() -> Path:
    """Path of the PhantomX MK-II URDF (``assets/urdf/phantomx_mk2.urdf``)."""
    path = data_root() / "assets" / "urdf" / URDF_NAME
    if not path.is_file():
        raise FileNotFoundError(
            f"PhantomX URDF not found at {path}; regenerate it with "
            "`python -m hexapod_gym.robot.urdf --write` or reinstall hexapod_gym"
        )
    return path


def baselines_dir() -> Path:
    """Folder of the shipped policies (``baselines/``); it may not exist."""
    return data_root() / "baselines"


def shipped_policy_names() -> list[str]:
    """Names of the shipped policies: folders of ``baselines/`` holding every POLICY_FILES."""
    base = baselines_dir()
    if not base.is_dir():
        return []
    return sorted(d.name for d in base.iterdir() if all((d / f).is_file() for f in POLICY_FILES))


def shipped_policy_dir(name: str) -> Path:
    """Folder of the shipped policy ``name`` (model.zip, vecnormalize.pkl, provenance.json)."""
    folder = baselines_dir() / name
    missing = [f for f in POLICY_FILES if not (folder / f).is_file()]
    if missing:
        why = f"{', '.join(missing)} missing in {folder}" if folder.is_dir() else f"no {folder}"
        raise FileNotFoundError(f"no shipped policy {name!r} ({why}); shipped: "
                                f"{', '.join(shipped_policy_names()) or 'none'}")
    return folder


def training_config_names() -> list[str]:
    """Names of the training configs in ``train/`` (``ppo``, ``sac``, ...)."""
    folder = data_root() / "train"
    return sorted(p.stem for p in folder.glob("*.yml")) if folder.is_dir() else []


def training_config_path(name: str) -> Path:
    """Path of the training config ``name`` (``"ppo"`` or ``"ppo.yml"``) in ``train/``."""
    stem = name.removesuffix(".yml")
    path = data_root() / "train" / f"{stem}.yml"
    if not path.is_file():
        raise FileNotFoundError(
            f"no training config {name!r} at {path}; available: "
            f"{', '.join(training_config_names()) or 'none'}"
        )
    return path
