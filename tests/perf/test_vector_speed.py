"""The vector env speed tool runs and reports every row."""

import numpy as np

from hexapod_gym.perf import bare_pybullet, vector_speed


def test_vector_speed_rows(capsys):
    rows = vector_speed.measure([2], seconds=0.05, repeats=1)
    assert [r["row"] for r in rows] == ["single env", "vector 2, scalar controllers",
                                        "vector 2, batch controller"]
    assert rows[0]["ratio_cpu"] == 1.0
    assert all(r["sim_s_per_cpu_s"] > 0 and np.isfinite(r["sim_s_per_wall_s"]) for r in rows)
    assert vector_speed.main(["--ns", "1", "--seconds", "0.03", "--repeats", "1"]) == 0
    assert "x single (CPU)" in capsys.readouterr().out


def test_robots_per_world_reports_both_layouts():
    r = bare_pybullet.robots_per_world(2, 0.05)
    assert r["worlds"].shape == (2,) and r["one_world"].shape == (2,)
    assert isinstance(r["identical"], bool)


def test_controller_cost_compares_scalar_and_batched():
    rows = vector_speed.controller_cost([1, 3], steps=5, repeats=1)
    assert [r["robots"] for r in rows] == [1, 3]
    assert all(r["scalar_us"] > 0 and r["batch_us"] > 0 for r in rows)
