"""Build hook: copy the data kept at the top of the source tree into the wheel.

The URDF (``assets/urdf/``), the shipped policies (``baselines/<name>/``) and the training
configs (``train/*.yml``) stay where they are in the repository and are installed as
``hexapod_gym/_data/<same relative path>``; :mod:`hexapod_gym.resources` finds them in either
layout. Everything else is configured in pyproject.toml.
"""

from glob import glob
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

#: Files (glob patterns relative to the repository root) installed under hexapod_gym/_data/.
TOP_LEVEL_DATA = (
    "assets/urdf/*.urdf",
    "baselines/*/model.zip",
    "baselines/*/vecnormalize.pkl",
    "baselines/*/provenance.json",
    "baselines/*/deploy.json",  # the controller modes a residual acts in (rl.ship --residual-modes)
    "baselines/*/params.json",  # tuned gain sets (hexapod-gym tune; the gains a residual corrects)
    "baselines/*/eval/evaluations.npz",
    "baselines/*/eval/training_curves.json",
    "train/*.yml",
)


class BuildPyWithData(build_py):
    """build_py whose package data also holds TOP_LEVEL_DATA (so sdist ships it too)."""

    def _top_level_data(self):
        # setuptools runs in the project root and wants paths relative to it.
        files = sorted({Path(f).as_posix() for pattern in TOP_LEVEL_DATA for f in glob(pattern)})
        build_dir = str(Path(self.build_lib, "hexapod_gym", "_data"))
        return [("hexapod_gym._data", ".", build_dir, files)]

    def _get_data_files(self):
        return super()._get_data_files() + self._top_level_data()

    def get_data_files_without_manifest(self):
        return super().get_data_files_without_manifest() + self._top_level_data()


setup(cmdclass={"build_py": BuildPyWithData})
