"""Layering of hexapod_gym, checked on the source: PyBullet stays behind the sim backend, and
imports point only to the same or a lower floor, with no cycles between packages.

Every module under hexapod_gym/ is parsed with ast; every import counts, at any depth (also
the function-local ones), because a lazy import is still a dependency.
"""

import ast
import subprocess
import sys
from collections import defaultdict
from pathlib import Path

import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1] / "hexapod_gym"

#: The floors: a module may import from its own floor or below. Keys are the first component
#: under hexapod_gym/ (a subpackage or a top-level module); "__init__" is hexapod_gym/__init__.py.
FLOORS = {
    "_version": 0, "resources": 0,  # the version string; where the package data lies
    "_tables": 0,  # Markdown tables (tabulate)
    "_command": 0,  # the shape of a CLI command (add_arguments, run)
    "_log": 0,  # the package's logging: library code logs, front-ends show it
    "_cluster": 0,  # --ray-address: the option, the cluster-extra check, jobs as Ray tasks
    "robot": 0,  # incl. rotations
    "terrain": 1,
    "core": 1,  # the compiled array core: numba kernels over (N, ...) state arrays (numpy, robot)
    "backends": 2, "real": 2,  # real: drivers, config, emulators, hil, real backend, safety
    "gpu": 2,  # Warp kernels of the array core (numpy and robot only; warp imported lazily)
    "control": 3,
    "metrics": 4, "episode": 4,
    "envs": 5, "scenarios": 5,
    "rl": 6,
    "policies": 6,  # what a policy name means, for the env, the benchmark and the robot
    "rollout": 7, "identification": 7, "benchmark": 7, "perf": 7, "tools": 7,
    "tuning": 7,  # Optuna tuning of the classical gains (issue 19)
    "cli": 8, "__init__": 8,
}

#: The imports between two areas of one floor that are allowed, (from, to): why.
SAME_FLOOR_ALLOWED = {
    ("_cluster", "_command"): "the check that an optional extra (ray) is installed",
    ("_command", "_log"): "a command shows the library's progress records",
    ("robot", "_tables"): "the URDF report's Markdown tables",
    ("robot", "resources"): "where the URDF lies (installed wheel or checkout)",
    ("real", "backends"): "the real robot is a ServoBackend; the HIL rig drives the simulator",
    ("episode", "metrics"): "an episode's tasks score and characterise what they ran",
    ("benchmark", "perf"): "the benchmark's speed section runs the perf measurements",
    ("identification", "rollout"): "identify --backend real records through the rollout",
    ("identification", "tuning"): "the plant search's Optuna storage and sampler",
    ("perf", "tools"): "the sim-speed measurement steps the scripted shuffle",
    ("cli", "__init__"): "the command line prints the package's version",
}
#: The only modules that may import PyBullet: the sim backend, its terrain builder, the perf
#: module that times bare PyBullet stepping and the profiler that wraps the engine's calls.
PYBULLET_ALLOWED = ("backends/sim*.py", "perf/bare_pybullet.py", "perf/profile.py")
#: The only modules that may import MuJoCo (the optional second engine), and the profiler.
MUJOCO_ALLOWED = ("backends/mujoco*.py", "perf/profile.py")
#: The engines' top-level packages.
ENGINES = ("pybullet", "mujoco")
#: Modules that load no engine when imported (transitively): an engine loads when a backend
#: is made (backends.engines.make_sim_backend), not before.
ENGINE_FREE = (
    "hexapod_gym", "hexapod_gym.backends.config", "hexapod_gym.backends.engines",
    "hexapod_gym.control", "hexapod_gym.metrics", "hexapod_gym.episode",
    "hexapod_gym.episode.experiments", "hexapod_gym.episode.backends", "hexapod_gym.envs",
    "hexapod_gym.scenarios", "hexapod_gym.policies", "hexapod_gym.rl", "hexapod_gym.tuning",
    "hexapod_gym.identification", "hexapod_gym.benchmark", "hexapod_gym.rollout",
    "hexapod_gym.cli",
)


def _modules() -> list[Path]:
    return sorted(PACKAGE_ROOT.rglob("*.py"))


def _rel(path: Path) -> str:
    return path.relative_to(PACKAGE_ROOT).as_posix()


def _module_name(path: Path) -> str:
    parts = ["hexapod_gym", *path.relative_to(PACKAGE_ROOT).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path, module: str | None = None) -> list[tuple[int, str]]:
    """(line, absolute dotted name) of every import in the file, at any depth. ``from a import
    b`` yields ``a.b`` (b may be a submodule); relative imports are resolved against
    ``module`` (default: the file's own dotted name)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    here = (module or _module_name(path)).split(".")
    if path.name != "__init__.py":
        here = here[:-1]  # the package a plain module lives in
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = here[:len(here) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            out += [(node.lineno, f"{base}.{a.name}" if a.name != "*" else base)
                    for a in node.names]
    return out


def _area(path: Path) -> str:
    parts = path.relative_to(PACKAGE_ROOT).parts
    return Path(parts[0]).stem if len(parts) == 1 else parts[0]


def _target_area(dotted: str) -> str | None:
    """The layer key a dotted hexapod_gym name belongs to (None: not hexapod_gym)."""
    parts = dotted.split(".")
    if parts[0] != "hexapod_gym":
        return None
    if len(parts) == 1:
        return "__init__"
    head = parts[1]
    if (PACKAGE_ROOT / head).is_dir() or (PACKAGE_ROOT / f"{head}.py").is_file():
        return head
    return "__init__"  # a name defined in hexapod_gym/__init__.py (from hexapod_gym import X)


def _edges() -> list[tuple[str, str, str, int, str]]:
    """(from area, to area, file, line, imported name) of every cross-area import."""
    out = []
    for path in _modules():
        src = _area(path)
        for line, name in _imports(path):
            dst = _target_area(name)
            if dst is not None and dst != src:
                out.append((src, dst, _rel(path), line, name))
    return out


EDGES = _edges()
AREAS = sorted({_area(p) for p in _modules()})


def test_every_area_has_a_floor():
    missing = sorted({a for a in AREAS if a not in FLOORS}
                     | {e[1] for e in EDGES if e[1] not in FLOORS})
    assert not missing, f"add these to the layer table FLOORS: {missing}"


def test_only_the_sim_backend_imports_pybullet():
    bad = []
    for path in _modules():
        rel = _rel(path)
        if any(Path(rel).match(pattern) for pattern in PYBULLET_ALLOWED):
            continue
        bad += [f"{rel}:{line} imports {name}" for line, name in _imports(path)
                if name.split(".")[0] == "pybullet"]
    assert not bad, "PyBullet outside the sim backend:\n" + "\n".join(bad)


def test_only_the_mujoco_backend_imports_mujoco():
    bad = []
    for path in _modules():
        rel = _rel(path)
        if any(Path(rel).match(pattern) for pattern in MUJOCO_ALLOWED):
            continue
        bad += [f"{rel}:{line} imports {name}" for line, name in _imports(path)
                if name.split(".")[0] == "mujoco"]
    assert not bad, "MuJoCo outside backends/mujoco*.py:\n" + "\n".join(bad)


def _engine_aliases() -> dict[str, set[str]]:
    """{dotted module: names it binds to an engine module} over the modules allowed to import
    an engine (``import pybullet as p`` binds ``p``)."""
    out: dict[str, set[str]] = {}
    for path in _modules():
        tree = ast.parse(path.read_text(), filename=str(path))
        names = {a.asname or a.name for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for a in node.names if a.name.split(".")[0] in ENGINES}
        if names:
            out[_module_name(path)] = names
    return out


def test_no_module_takes_an_engine_through_another_module():
    """An engine module is imported where it is used (and only where the tables above allow),
    never taken from a backend that imported it: neither ``from hexapod_gym.backends.sim
    import p`` nor ``mujoco_backend.mujoco``."""
    aliases = _engine_aliases()
    bad = []
    for path in _modules():
        tree = ast.parse(path.read_text(), filename=str(path))
        bound: dict[str, str] = {}  # local name -> the hexapod_gym module it names
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                for a in node.names:
                    if a.name in aliases.get(node.module, ()):
                        bad.append(f"{_rel(path)}:{node.lineno} takes {a.name} from "
                                   f"{node.module}")
                    if f"{node.module}.{a.name}" in aliases:
                        bound[a.asname or a.name] = f"{node.module}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in aliases and a.asname:
                        bound[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in bound and node.attr in aliases[bound[node.value.id]]):
                bad.append(f"{_rel(path)}:{node.lineno} takes {node.attr} from "
                           f"{bound[node.value.id]}")
    assert not bad, "an engine taken through another module:\n" + "\n".join(bad)


def test_importing_the_engine_neutral_modules_loads_no_engine():
    """Each of ENGINE_FREE, imported in turn in a fresh interpreter, leaves PyBullet and MuJoCo
    unloaded; the first that loads one is named."""
    code = (
        "import importlib, sys\n"
        f"for m in {ENGINE_FREE!r}:\n"
        "    importlib.import_module(m)\n"
        f"    bad = [e for e in {ENGINES!r} if e in sys.modules]\n"
        "    assert not bad, f'importing {m} loads {bad}'\n"
    )
    r = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr.strip().splitlines()[-1]


def test_the_import_parser_sees_lazy_and_relative_imports(tmp_path):
    """The checks above are only as good as _imports: a function-local import and a relative
    one must both be found."""
    probe = tmp_path / "probe.py"
    probe.write_text("def f():\n    import pybullet\n    from ..robot import geometry\n"
                     "    from . import tasks\n")
    names = [n for _, n in _imports(probe, "hexapod_gym.envs.probe")]
    assert names == ["pybullet", "hexapod_gym.robot.geometry", "hexapod_gym.envs.tasks"]
    assert _target_area("hexapod_gym.robot.rotations.rpy_from_wxyz") == "robot"
    assert _target_area("hexapod_gym.ENV_ID") == "__init__"
    assert _target_area("hexapod_gym") == "__init__"


@pytest.mark.parametrize("area", AREAS)
def test_imports_point_to_the_same_or_a_lower_floor(area):
    up = [f"{f}:{line} imports {name} ({dst}, floor {FLOORS.get(dst)} > {FLOORS.get(src)})"
          for src, dst, f, line, name in EDGES
          if src == area and FLOORS.get(dst, 99) > FLOORS.get(src, -1)]
    assert not up, f"{area} imports from a higher floor:\n" + "\n".join(up)


def test_same_floor_imports_are_the_listed_ones():
    """An import between two areas of one floor is one of SAME_FLOOR_ALLOWED (a new one is
    added there with its reason), and every listed pair is still used (no stale entries)."""
    sideways = {(src, dst) for src, dst, *_ in EDGES if FLOORS.get(src) == FLOORS.get(dst)}
    new = [f"{f}:{line} imports {name} ({src} -> {dst})" for src, dst, f, line, name in EDGES
           if FLOORS.get(src) == FLOORS.get(dst) and (src, dst) not in SAME_FLOOR_ALLOWED]
    assert not new, "same-floor imports not in SAME_FLOOR_ALLOWED:\n" + "\n".join(new)
    stale = sorted(set(SAME_FLOOR_ALLOWED) - sideways)
    assert not stale, f"SAME_FLOOR_ALLOWED lists pairs no module imports any more: {stale}"


def _cycles() -> list[list[str]]:
    """Strongly connected components of more than one area (Tarjan)."""
    graph = defaultdict(set)
    for src, dst, *_ in EDGES:
        graph[src].add(dst)
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(set(graph) | {d for s in graph.values() for d in s}):
        if v not in index:
            visit(v)
    return out


@pytest.mark.parametrize("area", AREAS)
def test_no_import_cycle_between_packages(area):
    cycles = [c for c in _cycles() if area in c]
    detail = [f"{f}:{line} imports {name}" for src, dst, f, line, name in EDGES
              for c in cycles if src in c and dst in c and src == area]
    assert not cycles, f"{area} is in an import cycle {cycles}:\n" + "\n".join(detail)


ABOVE_THE_INTERFACE = [
    "hexapod_gym.robot.geometry",
    "hexapod_gym.robot.kinematics",
    "hexapod_gym.robot.servo_map",
    "hexapod_gym.robot.ax12",
    "hexapod_gym.robot.rotations",
    "hexapod_gym.backends.base",
    "hexapod_gym.backends.sensors",
    "hexapod_gym.terrain.base",
    "hexapod_gym.terrain.blocks",
    "hexapod_gym.terrain.rocks",
    "hexapod_gym.terrain.balance_board",
    "hexapod_gym.control",
    "hexapod_gym.control.posture_controller",
    "hexapod_gym.metrics",
]


def test_controller_side_modules_do_not_import_pybullet():
    code = (
        "import importlib, sys\n"
        f"for m in {ABOVE_THE_INTERFACE!r}: importlib.import_module(m)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] == 'pybullet']\n"
        "assert not bad, bad\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
