"""The built wheel installed into a fresh venv behaves like the checkout (issue 14).

The wheel is built with build isolation (setuptools from the configured index), installed with
its core dependencies - from pip's configured index and cache, the local one on the project
machines, ~10 s - into a venv without pip (this interpreter's pip drives it via ``--python``),
and used from a folder outside the checkout; an editable install finds the same data in the
checkout. The rl-extra check installs torch and
stable-baselines3 as well (~1.3 GB): it runs only with HEXAPOD_GYM_INSTALL_TEST=1.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import venv
import zipfile
from pathlib import Path

import pytest

import hexapod_gym

ROOT = Path(__file__).resolve().parents[1]
#: Warnings the build printed before issue 14 (explicit package list vs data folders, remaps).
BUILD_WARNINGS = ("BuildBackendWarning", "SetuptoolsDeprecationWarning", "SetuptoolsWarning",
                  "Package would be ignored")


def _run(cmd: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run([str(c) for c in cmd], check=False, cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def _check(res: subprocess.CompletedProcess) -> subprocess.CompletedProcess:
    assert res.returncode == 0, f"{res.args} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}"
    return res


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """(wheel path, verbose build log)."""
    out = tmp_path_factory.mktemp("wheel")
    res = _check(_run([sys.executable, "-m", "pip", "wheel", "-v", "--no-deps", "-w", out, ROOT],
                      cwd=out))
    wheels = list(out.glob("hexapod_gym-*.whl"))
    assert len(wheels) == 1, wheels
    return wheels[0], res.stdout + res.stderr


def _venv(tmp: Path, *requirements: str | Path) -> tuple[Path, Path]:
    """A fresh venv (no system site-packages) with ``requirements``; (python, work dir)."""
    venv.create(tmp / "venv", with_pip=False, symlinks=os.name != "nt")
    bindir = tmp / "venv" / ("Scripts" if os.name == "nt" else "bin")
    python = bindir / ("python.exe" if os.name == "nt" else "python")
    _check(_run([sys.executable, "-m", "pip", "--python", python, "install", "-q",
                 *requirements], cwd=tmp, timeout=900))
    work = tmp / "work"  # outside the checkout: nothing can come from the source tree
    work.mkdir()
    return python, work


@pytest.fixture(scope="module")
def installed(built, tmp_path_factory):
    """(venv python, work dir) of a venv with the wheel and its core dependencies only."""
    tmp = tmp_path_factory.mktemp("core")
    yield _venv(tmp, built[0])
    shutil.rmtree(tmp / "venv")  # venvs are large: keep none of them in pytest's kept tmp dirs


@pytest.fixture
def scratch(tmp_path):
    """tmp_path, its venv removed afterwards."""
    yield tmp_path
    shutil.rmtree(tmp_path / "venv", ignore_errors=True)


def test_build_is_warning_free_and_ships_the_data_in_the_package(built):
    wheel, log = built
    assert wheel.name == f"hexapod_gym-{hexapod_gym.__version__}-py3-none-any.whl"
    for w in BUILD_WARNINGS:
        assert w not in log, f"the build warns ({w}):\n{log[-4000:]}"
    names = set(zipfile.ZipFile(wheel).namelist())
    for f in ("_data/assets/urdf/phantomx_mk2.urdf", "_data/baselines/ppo_residual/model.zip",
              "_data/baselines/ppo_residual/vecnormalize.pkl",
              "_data/baselines/ppo_residual/provenance.json", "_data/train/ppo.yml",
              "_data/baselines/ppo_residual_tuned/model.zip",
              "_data/baselines/ppo_residual_tuned/params.json",  # the gains it corrects
              "_data/baselines/ppo_residual_tuned/eval/training_curves.json",
              "_data/baselines/ppo_residual_walking/deploy.json",  # its gate (walking only)
              "_data/train/ppo_posture_tuned.yml",
              "_data/train/sac.yml", "real/configs/phantomx_mk2_tikam2018.yaml", "resources.py"):
        assert f"hexapod_gym/{f}" in names, f
    dist_info = f"hexapod_gym-{hexapod_gym.__version__}.dist-info/"
    assert f"{dist_info}licenses/LICENSE" in names
    # nothing but the package: no top-level baselines / train / assets importables
    assert {n.split("/")[0] for n in names} == {"hexapod_gym", dist_info.rstrip("/")}
    assert not any("__pycache__" in n for n in names)


def test_installed_env_makes_and_resets(installed):
    python, work = installed
    code = ("import gymnasium as gym, hexapod_gym; env = gym.make('PhantomXPosture-v0'); "
            "obs, info = env.reset(seed=0); print(hexapod_gym.__file__, obs.shape)")
    out = _check(_run([python, "-c", code], cwd=work)).stdout
    assert "site-packages" in out and str(ROOT) not in out


def test_installed_version_cli(installed):
    python, work = installed
    exe = python.with_name("hexapod-gym.exe" if os.name == "nt" else "hexapod-gym")
    res = _check(_run([exe, "--version"], cwd=work))
    assert res.stdout == f"hexapod-gym {hexapod_gym.__version__}\n"


def test_installed_resources_are_package_data(installed):
    python, work = installed
    code = ("from hexapod_gym import resources as r; "
            "from hexapod_gym.policies import resolve; "
            "print(r.shipped_policy_dir('ppo_residual')); print(r.training_config_path('ppo')); "
            "print(r.urdf_path()); print(resolve('ppo_residual').path); "
            "print(r.source_root()); print(r.shipped_policy_names())")
    lines = _check(_run([python, "-c", code], cwd=work)).stdout.splitlines()
    policy, config, urdf, resolved, source, names = lines
    site = Path(policy).parents[2]
    assert site.name == "hexapod_gym" and site.parent.name == "site-packages"
    assert Path(policy, "model.zip").is_file() and resolved == policy
    for p in (config, urdf):
        assert Path(p).is_file() and Path(p).is_relative_to(site / "_data")
    assert source == "None"
    assert names == ("['ppo_residual', 'ppo_residual_posture', 'ppo_residual_tuned', "
                     "'ppo_residual_walking']")


def test_installed_residual_on_tuned_gains_loads_by_name_with_its_gains(installed):
    """The shipped residual on classical_tuned resolves by name from site-packages with the
    params.json it corrects (the training seeds of a checkout are not package data)."""
    python, work = installed
    code = ("from hexapod_gym.policies import resolve; s = resolve('ppo_residual_tuned'); "
            "print(s.kind, s.path, s.params_file, s.action_repeat); "
            "print(s.env_overrides({'task': 'walk_random_blocks'})['controller_params'].leg.k_p)")
    lines = _check(_run([python, "-c", code], cwd=work)).stdout.splitlines()
    kind, path, params, repeat = lines[0].split()
    assert kind == "trained" and int(repeat) == 5 and "site-packages" in path
    assert Path(params) == Path(path) / "params.json" and not (Path(path) / "seeds").exists()
    from hexapod_gym.control.params_io import read_params_file

    tuned = read_params_file(ROOT / "baselines" / "classical_tuned" / "params.json")["walking"]
    assert float(lines[1]) == tuned.leg.k_p


def test_installed_walking_residual_loads_by_name_with_its_gate(installed):
    """The residual gated to the walking set keeps its gate in site-packages (deploy.json is
    package data): without it the installed model would act in standing too."""
    python, work = installed
    code = ("from hexapod_gym.policies import resolve; s = resolve('ppo_residual_walking'); "
            "print(s.kind, s.path, s.residual_modes, s.acts_in('standing'), s.acts_in('walking'))")
    kind, path, modes, standing, walking = _check(_run([python, "-c", code], cwd=work)).stdout.split()
    assert kind == "trained" and "site-packages" in path
    assert (modes, standing, walking) == ("('walking',)", "False", "True")


def test_installed_train_without_rl_extra_names_the_extra(installed):
    python, work = installed
    helped = _run([python.with_name("hexapod-gym"), "train", "--help"], cwd=work)
    assert helped.returncode == 0 and helped.stdout.startswith("usage: hexapod-gym train")
    res = _run([python.with_name("hexapod-gym"), "train", "--seed", "0"], cwd=work)
    assert res.returncode == 2
    assert res.stderr == ("error: hexapod-gym train needs the rl extra: "
                          "pip install 'hexapod_gym[rl]'\n")


def test_editable_install_finds_the_same_data_in_the_checkout(scratch):
    python, work = _venv(scratch, "-e", ROOT)
    code = ("from hexapod_gym import resources as r; print(r.shipped_policy_dir('ppo_residual')); "
            "print(r.training_config_path('ppo')); print(r.urdf_path())")
    policy, config, urdf = _check(_run([python, "-c", code], cwd=work)).stdout.splitlines()
    assert Path(policy) == ROOT / "baselines" / "ppo_residual"
    assert Path(config) == ROOT / "train" / "ppo.yml"
    assert Path(urdf) == ROOT / "assets" / "urdf" / "phantomx_mk2.urdf"


@pytest.mark.slow_install
@pytest.mark.skipif(os.environ.get("HEXAPOD_GYM_INSTALL_TEST") != "1",
                    reason="installs torch + stable-baselines3 (~1.3 GB, ~1 min); "
                           "set HEXAPOD_GYM_INSTALL_TEST=1 to run")
def test_installed_rl_extra_runs_train_and_reads_the_shipped_config(built, scratch):
    # torch first, pinned to the local CPU wheel (as the Makefile does), then the wheel with [rl]
    python, work = _venv(scratch, "torch==2.13.0")
    _check(_run([sys.executable, "-m", "pip", "--python", python, "install", "-q",
                 f"{built[0]}[rl]"], cwd=work, timeout=900))
    res = _check(_run([python.with_name("hexapod-gym"), "train", "--help"], cwd=work))
    assert res.stdout.startswith("usage: hexapod-gym train [-h]")
    code = ("from hexapod_gym import resources as r; from hexapod_gym.rl.hyperparams import "
            "load_config; c = load_config(r.training_config_path('ppo'), 'PhantomXPosture-v0', "
            "'ppo'); print(c.n_envs, c.source)")
    n_envs, source = _check(_run([python, "-c", code], cwd=work)).stdout.split()
    assert int(n_envs) >= 1 and "site-packages" in source
