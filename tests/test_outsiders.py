"""Issue 31: the package and the test suite as outsiders meet them - video frame rates, usage
errors before any work, honest intervals, installing a CPU torch, the packaged configs from a
wheel, the env checker headless, help without the engine's banner, progress in logs, help on
every option, the wheel's metadata, warnings from tune, links inside the repository."""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hexapod_gym
from hexapod_gym import cli, resources
from hexapod_gym.backends.config import SimConfig

ROOT = Path(__file__).resolve().parents[1]
FAST = {"sim_config": SimConfig(settle_s=0.1)}


def _readme_section(title: str) -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index(f"\n## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


# ---------------------------------------------------------------- 1. video frame rate

def test_action_repeat_video_lasts_as_long_as_the_simulated_time(tmp_path):
    """RecordVideo writes at metadata["render_fps"]; under ActionRepeat(5) a frame is 50 ms of
    simulated time, so the wrapper reports 20 fps and 1 s of simulation is 1 s of video."""
    from gymnasium.wrappers import RecordVideo
    from moviepy import VideoFileClip

    from hexapod_gym.rl.wrappers import ActionRepeat

    env = gym.make(hexapod_gym.ENV_ID, render_mode="rgb_array", episode_seconds=1.0,
                   render_width=64, render_height=48, **FAST)
    assert env.metadata["render_fps"] == 100  # one frame per 10 ms control period
    env = ActionRepeat(env, repeat=5)
    assert env.metadata["render_fps"] == 20
    env = RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda i: True,
                      disable_logger=True)
    assert env.frames_per_sec == 20
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(6, np.float32))
        done = term or trunc
    env.close()
    sim_s = info["time_s"]
    (video,) = (tmp_path / "videos").glob("*.mp4")
    with VideoFileClip(str(video)) as clip:
        assert clip.duration == pytest.approx(sim_s, abs=0.1), (clip.duration, sim_s)


def test_vector_env_and_control_period_set_the_frame_rate():
    from hexapod_gym.envs.vector import PhantomXVectorEnv

    venv = PhantomXVectorEnv(1, action_repeat=5, render_mode="rgb_array", **FAST)
    assert venv.metadata["render_fps"] == 20
    venv.close()
    env = gym.make(hexapod_gym.ENV_ID, sim_config=SimConfig(settle_s=0.1, control_period_s=0.02))
    assert env.metadata["render_fps"] == 50  # a frame per control period, whatever its length
    assert type(env.unwrapped).metadata["render_fps"] == 100  # the class default is untouched
    env.close()


# ---------------------------------------------------------------- 2. usage errors, no traceback

def _usage_error(capsys, argv: list[str], message: str) -> str:
    with pytest.raises(SystemExit) as exc:
        cli.main(argv)
    assert exc.value.code == 2, argv
    err = capsys.readouterr().err
    assert "Traceback" not in err
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"hexapod-gym {argv[0]}: error:") and message in last, err
    return last


def test_train_bad_config_env_checkpoint_and_out_are_usage_errors(capsys, tmp_path):
    _usage_error(capsys, ["train", "--config", "/nope.yml"], "--config /nope.yml: no such file")
    _usage_error(capsys, ["train", "--config", "td3"], "packaged: ppo, ppo_posture")
    _usage_error(capsys, ["train", "--env", "Nope-v0"], "no entry for env 'Nope-v0'")
    _usage_error(capsys, ["train", "--resume", str(tmp_path / "none.zip")], "no such checkpoint")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    _usage_error(capsys, ["train", "--out", str(blocker / "run")], "cannot write there")


def test_train_resolves_packaged_config_names():
    from hexapod_gym.rl.cli import config_path

    assert config_path("ppo_posture_tuned", "ppo") == \
        resources.training_config_path("ppo_posture_tuned")
    assert config_path("sac.yml", "sac") == resources.training_config_path("sac")
    assert config_path(None, "sac") == resources.training_config_path("sac")
    assert config_path(ROOT / "train" / "ppo.yml", "ppo") == ROOT / "train" / "ppo.yml"


@pytest.mark.parametrize("argv", [
    ["benchmark", "--only", "height_step", "--no-perf"],
    ["evaluate", "--terrain-seeds", "20000", "--no-table-e1", "--no-regressions",
     "--randomized-plants", "0"],
    ["ladder", "--levels", "0", "--seeds-per-level", "1"],
    ["tune", "--no-run", "--storage", "sqlite:///{tmp}/study.db"],
    pytest.param(["sim2sim", "--quick", "--single", "--names", "height_step"],
                 marks=pytest.mark.skipif(
                     __import__("importlib").util.find_spec("mujoco") is None,
                     reason="sim2sim checks for the mujoco extra first")),
])
def test_unwritable_out_is_a_usage_error_before_any_run(argv, capsys, tmp_path, monkeypatch):
    from hexapod_gym.benchmark import runner

    monkeypatch.setattr(runner, "run_jobs", _no_jobs)
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    _usage_error(capsys, [*argv, "--out", str(blocker / "out")], "cannot write there")


def _no_jobs(*args, **kwargs):
    raise AssertionError("a job ran before the bad input was reported")


def _one_line_missing_extra(capsys, argv: list[str], extra: str) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"error: hexapod-gym {argv[0]} needs the {extra} extra: "
                   f"pip install 'hexapod_gym[{extra}]'\n")


def test_ray_address_without_ray_is_one_line_before_any_job(capsys, monkeypatch, tmp_path):
    import hexapod_gym.benchmark.cli as bench
    from hexapod_gym.tuning import study

    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    monkeypatch.setattr(bench, "run_jobs", _no_jobs)
    monkeypatch.setattr(study, "run_study", _no_jobs)
    _one_line_missing_extra(capsys, ["benchmark", "--ray-address", "auto", "--only",
                                     "height_step", "--out", str(tmp_path / "b")], "cluster")
    _one_line_missing_extra(capsys, ["tune", "--ray-address", "auto", "--n-trials", "1",
                                     "--storage", f"sqlite:///{tmp_path}/study.db",
                                     "--out", str(tmp_path / "t")], "cluster")


def test_benchmark_without_matplotlib_names_the_plot_extra_before_any_job(capsys, monkeypatch,
                                                                          tmp_path):
    import hexapod_gym.benchmark.cli as bench
    from hexapod_gym.benchmark import evaluate

    monkeypatch.setitem(sys.modules, "matplotlib", None)
    monkeypatch.setattr(bench, "run_jobs", _no_jobs)
    monkeypatch.setattr(evaluate, "run_jobs", _no_jobs)
    _one_line_missing_extra(capsys, ["benchmark", "--only", "height_step",
                                     "--out", str(tmp_path / "b")], "plot")
    _one_line_missing_extra(capsys, ["evaluate", "--terrain-seeds", "20000",
                                     "--out", str(tmp_path / "e")], "plot")


def test_sim2sim_and_mujoco_backend_without_mujoco_name_the_extra_first(capsys, monkeypatch,
                                                                        tmp_path):
    import hexapod_gym.benchmark.cli as bench
    from hexapod_gym.benchmark import sim2sim

    monkeypatch.setitem(sys.modules, "mujoco", None)
    monkeypatch.setattr(sim2sim, "run_many", _no_jobs)  # the PyBullet half must not run
    monkeypatch.setattr(bench, "run_jobs", _no_jobs)
    _one_line_missing_extra(capsys, ["sim2sim", "--quick", "--out", str(tmp_path / "s")],
                            "mujoco")
    _one_line_missing_extra(capsys, ["benchmark", "--backend", "mujoco", "--only",
                                     "height_step", "--out", str(tmp_path / "b")], "mujoco")


# ---------------------------------------------------------------- 3. intervals over few fields

def _rows(values: dict[str, list[float]]) -> list[dict]:
    """Results of a fake evaluation: per policy, RMS roll on fields f0, f1, ..."""
    out = []
    for policy, vals in values.items():
        for i, v in enumerate(vals):
            out.append({"row": {"policy": policy, "scenario": "random_fields",
                                "variant": f"f{i}", "rms_roll_deg": v, "rms_pitch_deg": v,
                                "max_abs_roll_deg": 2 * v, "max_abs_pitch_deg": 2 * v,
                                "fell": 0.0, "walked_m": 1.0}})
    return out


def test_few_fields_give_no_interval_and_no_goal_verdict():
    from hexapod_gym.benchmark import evaluate
    from hexapod_gym.benchmark.stats import MIN_INTERVAL_N, bootstrap_mean

    assert MIN_INTERVAL_N == 5
    two = bootstrap_mean([-0.5, -0.4])
    assert not two.interval_meaningful and two.percent_cell() == "-45.0 % (n = 2, no CI)"
    assert bootstrap_mean([-0.5, -0.4, -0.45, -0.42, -0.48]).interval_meaningful

    results = _rows({"classical": [1.0, 1.0], "better": [0.5, 0.6]})
    comparison = evaluate.compare_policy(results, "better", "classical")
    ok, why = evaluate.goal_met(comparison)
    assert ok is None and why[0].startswith("too few fields: random_fields has 2 paired run")
    md = "\n".join(evaluate.comparison_markdown("better", "classical", comparison))
    assert "[-50.0, -40.0]" not in md  # the interval that was just the two values
    assert "-45.0 % (n = 2, no CI)" in md and "Goal met: **too few fields**" in md

    results += _rows({"better#1": [0.55, 0.65]})
    md = "\n".join(evaluate.seed_group_markdown("better", ["better", "better#1"], "classical",
                                                results))
    assert "(2 field(s), no CI)" in md and "**too few fields**" in md

    enough = _rows({"classical": [1.0] * 6, "better": [0.5, 0.6, 0.55, 0.5, 0.6, 0.55]})
    ok, why = evaluate.goal_met(evaluate.compare_policy(enough, "better", "classical"))
    assert ok is True and why == []


# ---------------------------------------------------------------- 4. a CPU torch

def test_readme_gives_commands_for_a_cpu_torch():
    install = _readme_section("Install")
    assert "pip install torch --index-url https://download.pytorch.org/whl/cpu" in install
    assert "pip install torch==2.13.0" in install  # the PyPI-only fallback ...
    assert "CUDA build" in install  # ... and what it gets on Linux, said plainly


def test_make_setup_tries_the_cpu_index_first_and_falls_back_quickly():
    res = subprocess.run(["make", "-n", "-B", "-C", str(ROOT), ".venv/.installed"],
                         capture_output=True, text=True, check=True, timeout=60)
    script = res.stdout.replace("\\\n", " ")
    torch_line = next(line for line in script.splitlines()
                      if "pip install" in line and "torch==" in line)
    first, sep, fallback = torch_line.partition("||")
    assert sep, torch_line
    assert "--index-url https://download.pytorch.org/whl/cpu" in first
    assert "'torch==2.13.0+cpu'" in first  # no silent CUDA build from another index
    timeout = re.search(r"--timeout (\d+)", first)
    assert timeout and int(timeout.group(1)) <= 10 and "--retries 0" in first
    assert fallback.split()[-1] == "torch==2.13.0" and "--index-url" not in fallback


# ---------------------------------------------------------------- 5. the packaged configs

def test_where_prints_the_packaged_configs_and_policies(capsys):
    assert cli.main(["where", "--config", "ppo"]) == 0
    assert capsys.readouterr().out == f"{resources.training_config_path('ppo')}\n"
    assert cli.main(["where", "--policy", "classical_tuned"]) == 0
    assert capsys.readouterr().out == f"{resources.baselines_dir() / 'classical_tuned'}\n"
    assert cli.main(["where"]) == 0
    out = capsys.readouterr().out
    for name in resources.training_config_names():
        assert str(resources.training_config_path(name)) in out
    for name in ("ppo_residual", "ppo_residual_tuned", "classical_tuned"):
        assert str(resources.baselines_dir() / name) in out


def test_where_finds_the_wheels_copy(tmp_path, monkeypatch, capsys):
    pkg = tmp_path / "site-packages" / "hexapod_gym"
    (pkg / "_data" / "train").mkdir(parents=True)
    (pkg / "_data" / "train" / "ppo.yml").write_text("PhantomXPosture-v0: {}\n")
    monkeypatch.setattr(resources, "package_dir", lambda: pkg)
    assert cli.main(["where", "--config", "ppo"]) == 0
    assert capsys.readouterr().out == f"{pkg / '_data' / 'train' / 'ppo.yml'}\n"


def test_readme_rl_zoo3_line_works_from_a_wheel():
    line = next(x for x in (ROOT / "README.md").read_text().splitlines()
                if x.startswith("python -m rl_zoo3.train"))
    assert "--gym-packages hexapod_gym" in line
    assert '-conf "$(hexapod-gym where --config ppo)"' in line and "train/ppo.yml" not in line


# ---------------------------------------------------------------- 6. the env checker headless

def test_check_env_passes_headless(monkeypatch):
    from gymnasium.utils.env_checker import check_env

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = gym.make(hexapod_gym.ENV_ID, episode_seconds=0.2, **FAST)
    assert env.metadata["render_modes"] == ["rgb_array"]  # what works here
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # check_env's own advice (e.g. on float32 bounds)
        check_env(env.unwrapped)  # makes the env in every listed render mode
    env.close()
    with pytest.raises(RuntimeError, match="needs a display"):
        gym.make(hexapod_gym.ENV_ID, render_mode="human", **FAST)


def test_render_modes_list_human_where_a_window_can_open(monkeypatch):
    from hexapod_gym.envs.phantomx_posture import render_modes_here

    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":0")
    assert render_modes_here("sim") == ["human", "rgb_array"]
    assert render_modes_here("mujoco") == ["rgb_array"]  # human is PyBullet's GUI window
    assert render_modes_here("real") == [] and render_modes_here("emulated") == []
    monkeypatch.delenv("DISPLAY")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert render_modes_here("sim") == ["rgb_array"]


# ---------------------------------------------------------------- 7. smaller ones

def test_help_does_not_import_the_engine():
    """PyBullet prints its build banner when imported; --help needs no engine."""
    procs = {c: subprocess.Popen([sys.executable, "-m", "hexapod_gym.cli", c, "--help"],
                                 stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for c in cli.COMMANDS}
    for command, proc in procs.items():
        out, _ = proc.communicate(timeout=120)
        assert proc.returncode == 0, (command, out)
        assert out.startswith(f"usage: hexapod-gym {command}"), (command, out[:300])
        assert "pybullet build time" not in out, command


def test_a_module_deferred_for_help_still_works_when_used():
    mod = cli._Deferred("json")  # any module: the stand-in imports it on first use
    assert mod.dumps([1]) == "[1]" and mod.loads("2") == 2


@pytest.mark.parametrize("tty", [False, True])
def test_progress_draws_a_bar_only_on_a_terminal(tty, capsys, monkeypatch):
    from hexapod_gym.benchmark import runner

    monkeypatch.setattr(sys.stderr, "isatty", lambda: tty)
    bar = runner._progress_bar(40, True, "evaluate")
    for i in range(40):
        bar({"row": {"scenario": "random_fields", "variant": f"f{i}", "policy": "classical"}})
    bar(None)
    err = capsys.readouterr().err
    if tty:
        assert "evaluate:" in err and "\r" in err  # tqdm's bar, named after the command
    else:
        lines = err.strip().splitlines()
        assert len(lines) == 10 and "\r" not in err  # a line every 10 %, nothing redrawn
        assert lines[0].startswith("evaluate: 4/40 runs (10 %)")
        assert lines[-1].startswith("evaluate: 40/40 runs (100 %)")


def test_evaluate_and_ladder_name_their_own_progress(monkeypatch, tmp_path):
    from hexapod_gym.benchmark import evaluate, ladder

    labels = []

    def record(*args, **kwargs):
        labels.append(kwargs.get("label"))
        raise KeyboardInterrupt  # stop there

    for module, argv in ((evaluate, ["--terrain-seeds", "20000", "--no-table-e1",
                                     "--no-regressions", "--randomized-plants", "0"]),
                         (ladder, ["--levels", "0", "--seeds-per-level", "1"])):
        monkeypatch.setattr(module, "run_jobs", record)
        with pytest.raises(KeyboardInterrupt):
            module.main([*argv, "--out", str(tmp_path / module.__name__)])
    assert labels == ["evaluate", "ladder"]


def test_train_prints_progress_lines_without_a_terminal(monkeypatch, tmp_path, capsys):
    from hexapod_gym.rl import training

    seen = {}

    class Model:
        num_timesteps = 8

    def fake_train(cfg, out, **kwargs):
        seen.update(kwargs)
        return Model()

    monkeypatch.setattr(training, "train", fake_train)
    monkeypatch.setattr(sys.stderr, "isatty", lambda: False)
    assert cli.main(["train", "--timesteps", "8", "--out", str(tmp_path / "run")]) == 0
    assert seen["progress_bar"] is False
    assert [type(c) for c in seen["callbacks"]] == [training.ProgressLines]


def _options_without_help(parser: argparse.ArgumentParser, prefix: str) -> list[str]:
    missing = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                missing += _options_without_help(sub, f"{prefix} {name}")
        elif not isinstance(action, (argparse._HelpAction, argparse._VersionAction)) \
                and not action.help:
            missing.append(f"{prefix} {'/'.join(action.option_strings) or action.dest}")
    return missing


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_every_option_has_help(command):
    _, parsers = cli.build_parser(command)
    assert _options_without_help(parsers[command], command) == []


def test_wheel_metadata_names_authors_and_classifiers_and_no_invented_urls():
    tomllib = pytest.importorskip("tomllib", reason="Python >= 3.11")
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    citation = (ROOT / "CITATION.cff").read_text()
    assert project["authors"] and all(a["name"] in citation for a in project["authors"])
    assert any(c.startswith("Programming Language :: Python :: 3") for c in project["classifiers"])
    assert not any(c.startswith("License ::") for c in project["classifiers"])  # PEP 639
    named = re.findall(r"https?://\S+", citation + (ROOT / "README.md").read_text())
    for url in project.get("urls", {}).values():
        assert any(url in n for n in named), f"{url} is named in neither CITATION.cff nor README"


def test_tune_slice_plots_of_a_single_trial_do_not_warn(tmp_path):
    optuna = pytest.importorskip("optuna", reason="the tune extra")
    from optuna.distributions import FloatDistribution

    from hexapod_gym.tuning import sensitivity, space

    study = optuna.create_study()
    study.add_trial(optuna.trial.create_trial(
        params=space.classical_values(), value=1.0,
        distributions={k.name: FloatDistribution(k.low, k.high, log=k.log)
                       for k in space.knobs()},
        user_attrs={"feasible": True, "classical": True}))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's singular-limits warning was one
        paths = sensitivity.slice_plots(study, tmp_path)
    assert paths and all(p.stat().st_size > 0 for p in paths)


#: The README and the guides it links (their links resolve from their own folder). docs/ holds
#: these guides and docs/reports/; whatever a command writes, or what records measurements, is a
#: report under docs/reports/, indexed (with its command) by docs/results.md.
GUIDES = ("README.md", "docs/ENV_CARD.md", "docs/results.md", "docs/training.md",
          "docs/running_on_the_robot.md", "docs/tools.md", "docs/array_core.md",
          "docs/gpu_path.md")
REPORTS = ROOT / "docs" / "reports"
#: The header of docs/results.md's index of the reports.
REPORT_INDEX = "| report | what it is | command that regenerates it |"


def _relative_links(text: str) -> list[str]:
    """The targets of a Markdown page's links and images inside the repository (no anchors)."""
    return [target for target in re.findall(r"\]\(([^)#]+)", text)
            if not target.startswith(("http://", "https://"))]


@pytest.mark.parametrize("page", GUIDES)
def test_readme_links_stay_inside_the_repository(page):
    path = ROOT / page
    text = path.read_text()
    assert "../shared" not in text
    for target in _relative_links(text):
        assert (path.parent / target).resolve().exists(), f"{page}: {target}"


@pytest.mark.parametrize("page", sorted(str(p.relative_to(ROOT))
                                        for p in (ROOT / "docs").rglob("*.md")))
def test_every_docs_page_links_what_is_there(page):
    """The reports' pages too: a moved page's links to its figures and to other pages resolve."""
    path = ROOT / page
    missing = [t for t in _relative_links(path.read_text())
               if not (path.parent / t).resolve().exists()]
    assert missing == [], f"{page} links what is not there: {missing}"


def test_docs_holds_the_guides_and_the_reports_only():
    here = {p.name for p in (ROOT / "docs").iterdir() if not p.name.startswith(".")}
    guides = {g.removeprefix("docs/") for g in GUIDES if g.startswith("docs/")}
    assert here - guides - {REPORTS.name} == set(), \
        "not a guide: generated reports go under docs/reports/, linked from docs/results.md"
    assert guides - here == set(), "a guide of GUIDES is gone"


def test_the_results_page_indexes_every_report_with_its_command():
    """Each page under docs/reports/ is linked from the index table of docs/results.md, which
    names the command that regenerates it; a file that is not a page is linked there too or
    lies beside a page that is (a report's JSON, CSV, plots and logs)."""
    results = ROOT / "docs" / "results.md"
    text = results.read_text()
    start = text.index(REPORT_INDEX)
    rows = text[start:text.index("\n\n", start)].splitlines()[2:]
    linked = set()
    for row in rows:
        cells = row.strip("|").split(" | ")
        assert len(cells) == 3 and cells[2].strip(), f"a report row without its command: {row}"
        linked |= {(results.parent / t).resolve() for t in _relative_links(row)}
    files = [p for p in REPORTS.rglob("*") if p.is_file() and not p.name.startswith(".")]
    assert files, "no reports under docs/reports/"
    unlisted = [str(p.relative_to(REPORTS)) for p in sorted(files)
                if p.resolve() not in linked
                and (p.suffix == ".md" or not any(q.resolve() in linked
                                                  for q in p.parent.glob("*.md")))]
    assert unlisted == [], f"reports not in the index of docs/results.md: {unlisted}"


def test_a_sim_time_log_has_no_wall_clock_stamp(tmp_path):
    """The rollout's /hexapod/meta message was stamped with wall time (1.8e9 s) in a log whose
    other messages carry simulated time, so Foxglove showed a log 57 years long."""
    from mcap.reader import make_reader

    from hexapod_gym.rollout.run import main as rollout_main

    log = tmp_path / "sim.mcap"
    assert rollout_main(["--backend", "sim", "--seconds", "0.1", "--log", str(log)]) == 0
    with open(log, "rb") as f:
        times = {}
        for _schema, channel, message in make_reader(f).iter_messages():
            times.setdefault(channel.topic, []).append(message.log_time / 1e9)
    span = max(max(v) for v in times.values()) - min(min(v) for v in times.values())
    assert span < 10.0, {k: (min(v), max(v)) for k, v in times.items()}
    assert times["/hexapod/meta"] == [0.0]


def test_statistics_come_from_scipy_and_keep_their_numbers():
    """The bootstrap interval and the IQM are SciPy's (scipy.stats.bootstrap, trim_mean), not
    a hand-written resampler; they give the hand-written loop's numbers (the same seeded
    resamples) to the last bit of summation order."""
    import inspect

    from hexapod_gym.benchmark import stats as st

    src = inspect.getsource(st.bootstrap_mean) + inspect.getsource(st.iqm)
    assert "scipy_stats.bootstrap" in src and "scipy_stats.trim_mean" in src
    for seed in range(20):
        r = np.random.default_rng(seed)
        x = r.normal(size=int(r.integers(2, 40)))
        e = st.bootstrap_mean(x)
        idx = np.random.default_rng(0).integers(0, x.size, size=(st.N_RESAMPLES, x.size))
        lo, hi = np.quantile(x[idx].mean(axis=1), [0.025, 0.975])
        width = hi - lo
        assert abs(e.low - lo) <= 1e-12 * width and abs(e.high - hi) <= 1e-12 * width
        xs = np.sort(x)
        k = x.size // 4 if x.size >= 4 else 0
        assert st.iqm(x) == pytest.approx(xs[k:x.size - k].mean(), rel=1e-14, abs=1e-15)


def test_the_readme_layout_table_names_every_piece_of_the_package():
    """Each subpackage and top-level module of hexapod_gym appears in the README's layout
    table (its module column), and the table names nothing that is not there."""
    text = (ROOT / "README.md").read_text()
    start = text.index("| floor | piece | module | what it is |")
    rows = text[start:text.index("\n\n", start)].splitlines()[2:]
    named = set()
    for row in rows:
        cells = row.split(" | ")
        first = None
        for name in re.findall(r"`(hexapod_gym(?:\.\w+)*|\.\w+)`", cells[2]):
            if name.startswith("hexapod_gym."):
                first = name.split(".")[1]
                named.add(first)
            elif name.startswith(".") and first is not None and first.startswith("_"):
                named.add(name[1:])
    pkg = ROOT / "hexapod_gym"
    pieces = {p.stem if p.is_file() else p.name for p in pkg.iterdir()
              if (p.is_dir() and (p / "__init__.py").is_file())
              or (p.suffix == ".py" and p.name != "__init__.py")}
    assert pieces - named == set(), f"not in the README's layout table: {sorted(pieces - named)}"
    assert named - pieces == set(), f"the layout table names what is gone: {sorted(named - pieces)}"
