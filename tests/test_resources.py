"""hexapod_gym.resources in a source checkout, and the release metadata agreeing on the version."""

from pathlib import Path

import pytest
import yaml

import hexapod_gym
from hexapod_gym import resources

ROOT = Path(__file__).resolve().parents[1]


def test_checkout_data_is_the_top_level_folders():
    assert resources.source_root() == ROOT and resources.data_root() == ROOT
    assert resources.urdf_path() == ROOT / "assets" / "urdf" / "phantomx_mk2.urdf"
    assert resources.shipped_policy_dir("ppo_residual") == ROOT / "baselines" / "ppo_residual"
    assert "ppo_residual" in resources.shipped_policy_names()
    assert resources.training_config_path("ppo") == ROOT / "train" / "ppo.yml"
    assert resources.training_config_path("sac.yml") == ROOT / "train" / "sac.yml"
    assert {"ppo", "sac"} <= set(resources.training_config_names())


def test_missing_resources_list_what_exists():
    with pytest.raises(FileNotFoundError, match=r"no shipped policy 'nope' .*shipped: .*ppo_resid"):
        resources.shipped_policy_dir("nope")
    with pytest.raises(FileNotFoundError,
                       match=r"no training config .td3. .*available: ppo, ppo_posture, ppo_posture_mixture_mujoco, ppo_posture_tuned, ppo_posture_tuned_mujoco, sac, sac_posture_mixture_mujoco"):
        resources.training_config_path("td3")


def test_installed_layout_wins_and_incomplete_policies_are_not_shipped(tmp_path, monkeypatch):
    pkg = tmp_path / "site-packages" / "hexapod_gym"
    (pkg / "_data" / "baselines" / "good").mkdir(parents=True)
    (pkg / "_data" / "baselines" / "partial").mkdir()
    for f in resources.POLICY_FILES:
        (pkg / "_data" / "baselines" / "good" / f).write_bytes(b"x")
    (pkg / "_data" / "baselines" / "partial" / "model.zip").write_bytes(b"x")
    monkeypatch.setattr(resources, "package_dir", lambda: pkg)
    assert resources.source_root() is None and resources.data_root() == pkg / "_data"
    assert resources.shipped_policy_names() == ["good"]
    with pytest.raises(FileNotFoundError, match="vecnormalize.pkl, provenance.json missing"):
        resources.shipped_policy_dir("partial")
    assert resources.training_config_names() == []
    (pkg / "_data").rename(pkg / "elsewhere")  # neither installed data nor a checkout
    with pytest.raises(FileNotFoundError, match="hexapod_gym data not found"):
        resources.data_root()


def test_citation_and_changelog_name_the_package_version():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text())
    assert cff["cff-version"] == "1.2.0" and cff["version"] == hexapod_gym.__version__
    thesis = cff["references"][0]
    assert thesis["authors"][0]["family-names"] == "Tikam" and thesis["year"] == 2018
    assert f"## [{hexapod_gym.__version__}]" in (ROOT / "CHANGELOG.md").read_text()
    assert "BSD 3-Clause" in (ROOT / "LICENSE").read_text()
