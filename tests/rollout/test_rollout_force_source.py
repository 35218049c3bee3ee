"""``rollout --force-source``: the classical policy on estimated foot forces completes on the
simulator; an unknown source is refused by the parser."""

from __future__ import annotations

import pytest

from hexapod_gym.rollout.run import main


def test_rollout_with_estimated_forces_completes(capsys):
    assert main(["--backend", "sim", "--seconds", "0.3", "--force-source", "estimated_load"]) == 0
    assert "completed" in capsys.readouterr().out


def test_unknown_force_source_is_refused():
    with pytest.raises(SystemExit) as exc:
        main(["--backend", "sim", "--force-source", "strain_gauge"])
    assert exc.value.code == 2
