import json
from pathlib import Path

import pytest

from hexapod_gym import __version__, resources
from hexapod_gym.rl import provenance


def test_relative_paths_strip_the_root_from_every_nested_path():
    root = Path("/home/u/hexapod_gym")
    record = {"command": "/home/u/hexapod_gym/.venv/bin/python train/train.py --out /tmp/run",
              "config": {"source": "/home/u/hexapod_gym/train/ppo.yml", "seed": 3,
                         "files": [Path("/home/u/hexapod_gym/baselines/x/model.zip")]},
              "other": "/home/u/hexapod_gym2/train/ppo.yml"}
    out = provenance.relative_paths(record, [root])
    assert out == {"command": ".venv/bin/python train/train.py --out /tmp/run",
                   "config": {"source": "train/ppo.yml", "seed": 3,
                              "files": ["baselines/x/model.zip"]},
                   "other": "/home/u/hexapod_gym2/train/ppo.yml"}


def test_git_commit_from_the_checkout_and_version_when_installed(monkeypatch, tmp_path):
    rec = provenance.git_commit()
    assert resources.source_root() is not None
    assert rec["version"] == __version__
    assert len(rec["commit"]) == 40 and isinstance(rec["dirty"], bool)
    # installed package: no checkout above it, so no git - only the version
    monkeypatch.setattr(resources, "source_root", lambda: None)
    assert provenance.git_commit() == {"commit": None, "dirty": None, "version": __version__}
    # a folder that is no git repository
    assert provenance.git_commit(tmp_path) == {"commit": None, "dirty": None,
                                               "version": __version__}


def test_written_provenance_records_repository_paths_relative(tmp_path):
    pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    root = resources.data_root()
    out = provenance.write_provenance(
        tmp_path / "provenance.json", config={"source": str(root / "train" / "ppo.yml")},
        seed=0, total_timesteps=1, wall_time_s=0.5, extra={"run": str(root / "runs" / "a")})
    text = out.read_text()
    prov = json.loads(text)
    assert prov["config"]["source"] == "train/ppo.yml" and prov["run"] == "runs/a"
    assert f"{root}/" not in text
    assert prov["git"]["version"] == __version__ and prov["git"]["commit"]


def test_committed_provenance_has_no_absolute_paths():
    for name in resources.shipped_policy_names():
        text = (resources.shipped_policy_dir(name) / "provenance.json").read_text()
        assert '"/' not in text and " /" not in text, f"{name}: absolute path in provenance.json"


def test_provenance_keeps_the_commit_the_run_started_from(tmp_path):
    """A run records the code it started from: the checkout may move on while it trains."""
    from hexapod_gym.rl.provenance import write_provenance

    started = {"commit": "0" * 40, "dirty": False, "version": "x"}
    path = write_provenance(tmp_path / "p.json", config={}, seed=0, total_timesteps=1,
                            wall_time_s=1.0, git=started)
    assert json.loads(path.read_text())["git"] == started
    now = json.loads(write_provenance(tmp_path / "q.json", config={}, seed=0, total_timesteps=1,
                                      wall_time_s=1.0).read_text())["git"]
    assert now["commit"] != started["commit"]
