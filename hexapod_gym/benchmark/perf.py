"""The benchmark report's performance section: simulated seconds per wall second layer by layer
(:mod:`hexapod_gym.perf.env_speed`), the batched vector env of :data:`BATCH_N` robots in each
engine (:func:`batched_rows`, as :mod:`hexapod_gym.perf.throughput`), with a trained policy,
the controller's cost per servo tick, and the scaling from 1 to 2 processes (episodes run by the
benchmark's job runner). PPO training throughput takes minutes: ``hexapod-gym
training-speed``, not part of the report."""

from __future__ import annotations

import io
import math
import time
from collections.abc import Callable
from contextlib import redirect_stdout
from typing import Any

from hexapod_gym._tables import markdown_table
from hexapod_gym.benchmark.runner import Job, run_jobs
from hexapod_gym.benchmark.suites import Variant
from hexapod_gym.perf import env_speed
from hexapod_gym.policies import PolicySpec

CONTROL_PERIOD_S = 0.01
#: Robots of the batched-env rows (the throughput issue's N = 16).
BATCH_N = 16


def batched_rows(seconds: float, n: int = BATCH_N) -> dict[str, dict[str, float]]:
    """The batched vector env of ``n`` robots, zero action, per engine (MuJoCo where it
    imports), on one core: summed sim s per wall s and per CPU s over the robots, for about
    ``seconds`` simulated in all (at least 20 control periods per robot)."""
    from hexapod_gym.perf import throughput
    from hexapod_gym.perf.timing import one_core

    cls = throughput.vector_env_class()
    if cls is None:
        return {}
    steps = max(throughput.MIN_BATCH_STEPS, round(seconds / CONTROL_PERIOD_S) // n)
    engines = [("sim", f"batched env, N = {n}, zero action")]
    if env_speed.mujoco_available():
        engines.append(("mujoco", f"MuJoCo: batched env, N = {n}, zero action"))
    out = {}
    with one_core():
        for backend, name in engines:
            wall, cpu = throughput.batched_env(cls, n, steps, CONTROL_PERIOD_S, backend)
            out[name] = {"sim_s_per_wall_s": float(wall), "sim_s_per_cpu_s": float(cpu)}
    return out


def measure(seconds: float = 5.0, repeats: int = 2,
            trained: list[PolicySpec] | None = None,
            progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Speed rows (sim s per wall s and per CPU s, one core), controller cost, process scaling.
    ``progress`` gets a line at the start of each phase."""
    say = progress or (lambda line: None)
    phases = 3 if trained else 2
    say(f"measuring performance 1/{phases}: the layers from bare PyBullet to the env "
        f"({repeats} x {seconds:g} s each) ...")
    with redirect_stdout(io.StringIO()):
        best = env_speed.measure(["--seconds", f"{seconds:g}", "--repeats", str(repeats)])
    rows = {name: {"sim_s_per_wall_s": float(v[0]), "sim_s_per_cpu_s": float(v[1])}
            for name, v in best.items()}
    rows.update(batched_rows(seconds))
    # The controller's cost per servo tick: backend + controller minus the backend replaying
    # the same goals, in CPU time per 10 ms control period.
    with_ctrl = rows["SimBackend + PostureController"]["sim_s_per_cpu_s"]
    replay = rows["SimBackend, goal replay"]["sim_s_per_cpu_s"]
    controller_us = 1e6 * CONTROL_PERIOD_S * (1.0 / with_ctrl - 1.0 / replay)
    walk = Variant("walk_table_e1", "perf", {"task": "walk_table_e1",
                                             "episode_seconds": seconds}, 0)
    if trained:
        say(f"measuring performance 2/{phases}: trained policies in the env ...")
    for spec in trained or []:
        res = run_jobs([Job(spec, walk)], workers=1, progress=False)[0]["row"]
        rows[f"env residual + trained policy {spec.label}"] = {
            "sim_s_per_wall_s": res["sim_s_per_wall_s"], "sim_s_per_cpu_s": float("nan")}
    scaling = {}
    classical = PolicySpec("classical", "classical")
    jobs = [Job(classical, Variant("walk_table_e1", f"perf{i}", walk.env_kwargs, i))
            for i in range(4)]
    say(f"measuring performance {phases}/{phases}: 4 walks in 1 and 2 processes ...")
    for workers in (1, 2):
        t0 = time.perf_counter()
        run_jobs(jobs, workers=workers, progress=False)
        wall = time.perf_counter() - t0
        scaling[workers] = len(jobs) * seconds / wall
    return {"rows": rows, "controller_us_per_tick": controller_us, "scaling": scaling,
            "seconds": seconds, "repeats": repeats}


def markdown(perf: dict[str, Any]) -> str:
    """The performance section as Markdown."""
    bare = perf["rows"]["bare PyBullet, walking replay"]["sim_s_per_cpu_s"]
    lines = [
        (f"Simulated seconds per second on one core (best of {perf['repeats']} x "
        f"{perf['seconds']:g} s; the Table E.1 walk unless noted; "
        "`python -m hexapod_gym.perf.env_speed` has the definitions)."),
        "",
    ]
    rows = []
    for name, r in perf["rows"].items():
        cpu = r["sim_s_per_cpu_s"]
        ratio = f"{bare / cpu:.2f}x" if math.isfinite(cpu) else "-"
        cpu_s = f"{cpu:.2f}" if math.isfinite(cpu) else "-"
        rows.append([name, f"{r['sim_s_per_wall_s']:.2f}", cpu_s, ratio])
    lines.append(markdown_table(["what", "sim s / wall s", "sim s / CPU s",
                                 "cost vs bare walking replay (CPU)"], rows))
    lines += [
        "",
        (f"Classical controller: {perf['controller_us_per_tick']:.0f} us of CPU per 10 ms servo "
        "tick (backend + controller minus backend replaying the same goals)."),
        "",
    ]
    one = perf["scaling"][1]
    lines.append(markdown_table(
        ["processes", "sim s / wall s (4 x classical Table E.1 walks)", "speed-up"],
        [(w, f"{v:.2f}", f"{v / one:.2f}x") for w, v in perf["scaling"].items()]))
    return "\n".join(lines)
