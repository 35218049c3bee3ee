"""hexapod-gym sim2sim: requests in both engines, metric agreement and its tolerances."""

from types import SimpleNamespace

import numpy as np
import pytest

from hexapod_gym.benchmark.sim2sim import (
    Agreement,
    agreement_markdown,
    agreements,
    extra_metrics,
    requests,
    summary_line,
)


def _result(name, mode, metrics, forces):
    return SimpleNamespace(name=name, variant="", mode=mode, metrics=metrics,
                           signals={"force_measured_n": forces})


def test_requests_run_every_scenario_in_both_engines():
    reqs = requests(quick=True, single=True, names=["height_step", "rocks"], mode="compensated")
    assert [(r.name, r.engine) for r in reqs] == [
        ("height_step", "pybullet"), ("height_step", "mujoco"),
        ("rocks", "pybullet"), ("rocks", "mujoco")]
    assert reqs[0].options == reqs[1].options
    with pytest.raises(ValueError, match="mode"):
        requests(mode="sideways")
    with pytest.raises(ValueError, match="repeats"):
        requests(repeats=0)


def test_an_option_reaches_every_run_in_both_engines():
    """--opt plant='{...}': the candidate plant runs in PyBullet and MuJoCo alike, and a
    misspelt option is refused before anything runs."""
    plant = '{"actuator__backlash_ticks": 12}'
    reqs = requests(quick=True, single=True, names=["height_step", "rocks"],
                    mode="compensated", options={"plant": plant})
    assert len(reqs) == 4 and {r.engine for r in reqs} == {"pybullet", "mujoco"}
    assert all(r.options["plant"] == plant for r in reqs)
    assert "plant" not in requests(quick=True, single=True, names=["rocks"],
                                   mode="compensated")[0].options
    with pytest.raises(ValueError, match="plnat"):
        requests(quick=True, single=True, names=["rocks"], options={"plnat": plant})


def test_repeats_move_the_run_seed_not_the_terrain():
    reqs = requests(seed=3, quick=True, single=True, names=["rocks"], mode="compensated",
                    repeats=2)
    assert [(r.seed, r.engine, r.options["rock_seed"]) for r in reqs] == [
        (3, "pybullet", 3), (4, "pybullet", 3), (3, "mujoco", 3), (4, "mujoco", 3)]


def test_see_saw_is_the_tripod_difference():
    t = np.arange(100) * 0.01
    a = 3.5 + np.sin(t)  # tripod A (RR, RF, LM) up while B goes down
    f = np.stack([a, 7 - a, a, 7 - a, a, 7 - a], axis=1)
    m = extra_metrics(_result("stand", "compensated", {}, f))
    assert m["seesaw_std_n"] == pytest.approx(np.std(6 * np.sin(t)))
    assert m["foot_force_std_n"] == pytest.approx(np.std(np.sin(t)))


def test_tolerances_follow_the_goal():
    tilt = Agreement("s", "", "compensated", "max_abs_roll_deg", 1.0, 1.29, "tilt")
    assert tilt.tolerance == pytest.approx(0.3) and tilt.ok  # 0.3 deg beats 20 % of 1 deg
    big = Agreement("s", "", "compensated", "max_abs_roll_deg", 5.0, 6.1, "tilt")
    assert big.tolerance == pytest.approx(1.0) and big.ok is False
    rise = Agreement("s", "", "compensated", "rise_time_median_s", 1.0, 0.85, "rise")
    assert rise.ok
    unc = Agreement("s", "", "uncompensated", "max_abs_roll_deg", 5.0, 9.0, "tilt")
    assert unc.ok is None and not unc.judged  # the goal is the classical controller's
    info = Agreement("s", "", "compensated", "rms_height_error_mm", 1.0, 9.0, None)
    assert info.ok is None


def test_agreements_pair_the_engines_runs():
    f = np.full((10, 6), 3.5)
    pb = _result("height_step", "compensated", {"max_abs_roll_deg": 1.0,
                                                "rise_time_median_s": 1.0}, f)
    mj = _result("height_step", "compensated", {"max_abs_roll_deg": 2.0,
                                                "rise_time_median_s": 1.1}, f)
    pb2 = _result("height_step", "compensated", {"max_abs_roll_deg": 1.0,
                                                 "rise_time_median_s": 1.0}, f)
    rows = agreements([pb, pb2, mj], ["pybullet", "pybullet", "mujoco"])  # repeats: means
    by = {a.metric: a for a in rows}
    assert by["max_abs_roll_deg"].diff == pytest.approx(1.0) and not by["max_abs_roll_deg"].ok
    assert by["rise_time_median_s"].ok
    assert "seesaw_std_n" in by
    assert "1/2" in summary_line(rows) and "max_abs_roll_deg" in summary_line(rows)
    assert "**off**" in agreement_markdown(rows)
    # the median of three repeats ignores one run's tail; the mean does not
    pb3 = _result("height_step", "compensated", {"max_abs_roll_deg": 7.0,
                                                 "rise_time_median_s": 1.0}, f)
    three = [pb, pb2, pb3, mj]
    engines = ["pybullet"] * 3 + ["mujoco"]
    mean = {a.metric: a for a in agreements(three, engines)}["max_abs_roll_deg"]
    median = {a.metric: a for a in agreements(three, engines, "median")}["max_abs_roll_deg"]
    assert mean.pybullet == pytest.approx(3.0) and median.pybullet == pytest.approx(1.0)
    with pytest.raises(ValueError, match="statistic"):
        agreements(three, engines, "mode")
