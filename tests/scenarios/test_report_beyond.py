"""The reproduction report's --beyond section: the dissertation's criteria re-judged with §8.3's
recommendations (general distribution, phase gaits, force sources), against the default runs."""

import pytest

from hexapod_gym.scenarios import report
from hexapod_gym.scenarios.runner import plan_runs, run_many


def test_beyond_groups_cover_the_recommendations_and_are_valid_requests():
    groups = report.beyond_requests(quick=True)
    assert {"tripod, general distribution", "force source estimated_load"} <= set(groups)
    assert any("ripple" in g for g in groups) and any("wave" in g for g in groups)
    for g, reqs in groups.items():
        assert reqs and all(r.mode in ("compensated", "uncompensated") for r in reqs)
        if g.startswith("force source"):
            assert {r.options["force_source"] for r in reqs} == {g.split()[-1]}


def test_beyond_markdown_judges_each_group_against_the_default_runs():
    opts = {"hold_s": 1.0, "lead_s": 0.5, "max_offset": 0.01}
    default = run_many(plan_runs("height_step", "both", 0, opts), jobs=1, progress=False)
    est = run_many(plan_runs("height_step", "both", 0, {**opts, "force_source": "estimated_load"}),
                   jobs=1, progress=False)
    assert est[0].variant.endswith("forces_estimated_load")
    assert est[0].metrics != default[0].metrics  # another run, not a relabelled copy
    md = report.beyond_markdown({"force source estimated_load": est}, default)
    line = next(l for l in md.splitlines() if l.startswith("| force source estimated_load"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    n_pass, n_fail = (int(x) for x in cells[2].split("/"))
    kept, total = (int(x) for x in cells[3].split("/"))
    assert n_pass + n_fail == total > 0 and 0 <= kept <= total
    assert "### force source estimated_load" in md


def test_report_options_reach_every_run_and_are_checked(capsys):
    """``--opt``: one scenario option for every run of the report (issue 29's criteria on a
    candidate plant); without it the requests are the report's own; a bad name or value is a
    usage error before any run."""
    scales = '{"standing_k_p": 0.25, "standing_k_i": 1.5}'
    plain = report.report_requests(0, True)
    scaled = report.report_requests(0, True, None, {"force_loop_scales": scales})
    assert len(scaled) == len(plain)
    assert all(r.options["force_loop_scales"] == scales for r in scaled)
    assert all("force_loop_scales" not in r.options for r in plain)
    assert [{k: v for k, v in r.options.items() if k != "force_loop_scales"} for r in scaled] \
        == [r.options for r in plain]
    for argv, says in ((["--quick", "--opt", "force_loop_scales={\"k\": 1}"], "force-loop gain"),
                       (["--quick", "--opt", "nope=1"], "nope"),
                       (["--quick", "--opt", "noequals"], "NAME=VALUE"),
                       (["--quick", "--beyond", "--opt", f"force_loop_scales={scales}"],
                        "without --beyond")):
        with pytest.raises(SystemExit):
            report.main(argv)
        assert says in capsys.readouterr().err
