"""The MuJoCo backend reproduces, bit for bit, the readings recorded from the implementation
the compiled array core replaced (``scripts/record_backend_fixtures.py``, run at e0ff118):
present ticks, IMU, foot forces, joint angles, energy, clock and the whole qpos / qvel, every
control period of seven cases (the Table E.1 field, sensor noise with command latency, slewing
with load friction, explicit gear friction, implicit back-EMF, the balance board, foam)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from recorder_scripts import load_recorder

pytest.importorskip("mujoco")

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures" / "core" / "mujoco_backend.npz"


REC = load_recorder("record_backend_fixtures")


@pytest.fixture(scope="module")
def recorded() -> dict[str, np.ndarray]:
    with np.load(FIXTURES) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("name", list(REC.CASES))
def test_mujoco_backend_equals_recorded_readings(name, recorded):
    from hexapod_gym.backends.mujoco_backend import MujocoBackend
    from hexapod_gym.terrain.registry import make_terrain

    cfg, terrain = REC.config_for(name)
    with MujocoBackend(cfg, terrain=make_terrain(terrain), seed=5) as b:
        got = REC.run_case(b)
    for key, arr in got.items():
        want = recorded[f"{name}/{key}"]
        assert arr.dtype == want.dtype and arr.shape == want.shape, key
        bad = np.flatnonzero(~((arr == want) | (np.isnan(arr) & np.isnan(want)))
                             .reshape(len(arr), -1).all(axis=1))
        assert bad.size == 0, (f"{name}: {key} differs from the recording from period "
                               f"{bad[0]} on (max |diff| {np.max(np.abs(arr - want)):.3g})")
