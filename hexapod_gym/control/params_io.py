"""Parameter sets as plain data: :class:`~hexapod_gym.control.params.PostureParams` to and from
JSON-ready dicts, and the ``params.json`` file of a tuned classical controller.

A params file holds one parameter set per controller mode::

    {"format": 1, "sets": {"standing": {...PostureParams fields...}, "walking": {...}}}

Infinite limits (the standing set's unlimited force setpoints, §6.1.3) are written as the
strings ``"inf"`` / ``"-inf"`` so the file stays strict JSON. Loading rebuilds the frozen
dataclasses, so every value passes the same checks (``__post_init__``) as the hand-written sets;
a missing or unknown field is a ValueError naming its path.
"""

from __future__ import annotations

import dataclasses
import json
import math
import typing
from pathlib import Path
from typing import Any

from hexapod_gym.control import params as P

#: Version of the params file layout.
FORMAT = 1
#: Name of the parameter file in a tuned policy folder.
PARAMS_FILE = "params.json"
MODES = ("standing", "walking")
#: Name of a trained model folder's deployment settings (optional, beside its ``model.zip``):
#: ``{"residual_modes": [...]}``, the controller modes its residual acts in.
DEPLOY_FILE = "deploy.json"


def _encode(v: Any) -> Any:
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, tuple):
        return [_encode(x) for x in v]
    return v


def params_to_dict(params: P.PostureParams) -> dict[str, Any]:
    """Nested dict of every field of ``params`` (JSON-ready: inf as "inf")."""
    def walk(obj: Any) -> Any:
        if dataclasses.is_dataclass(obj):
            return {f.name: walk(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        return _encode(obj)
    return walk(params)


def _decode(cls: type, data: Any, path: str) -> Any:
    if not isinstance(data, dict):
        raise ValueError(  # noqa: TRY004 - a bad file is a ValueError naming its key
            f"{path}: expected an object of {cls.__name__} fields, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {unknown} of {cls.__name__}")
    missing = sorted(f.name for f in dataclasses.fields(cls)
                     if f.name not in data and f.default is dataclasses.MISSING
                     and f.default_factory is dataclasses.MISSING)
    if missing:
        raise ValueError(f"{path}: missing field(s) {missing} of {cls.__name__}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        hint = hints[name]
        sub = f"{path}.{name}"
        if dataclasses.is_dataclass(hint):
            kwargs[name] = _decode(hint, value, sub)
        elif value in ("inf", "-inf"):
            kwargs[name] = float(value)
        elif hint is bool or hint is str or name == "mode" or isinstance(value, str):
            kwargs[name] = value  # names (gait, distribution method): the dataclass checks them
        elif isinstance(value, list):  # a tuple of numbers (e.g. the VMC's integral gains)
            if not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                       or v in ("inf", "-inf") for v in value):
                raise ValueError(f"{sub}: expected a list of numbers, got {value!r}")
            kwargs[name] = tuple(float(v) for v in value)
        elif hint is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"{sub}: expected an integer, got {value!r}")
            kwargs[name] = value
        elif value is None:
            kwargs[name] = None
        else:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{sub}: expected a number, got {value!r}")
            kwargs[name] = float(value)
    try:
        return cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {exc}") from None


def params_from_dict(data: dict[str, Any], path: str = "params") -> P.PostureParams:
    """The :class:`PostureParams` of a dict written by :func:`params_to_dict`."""
    return _decode(P.PostureParams, data, path)


def write_params_file(path: Path, sets: dict[str, P.PostureParams]) -> Path:
    """Write ``{mode: PostureParams}`` (both modes) to ``path`` (JSON)."""
    bad = sorted(set(sets) ^ set(MODES))
    if bad:
        raise ValueError(f"a params file holds exactly the modes {MODES}; got {sorted(sets)}")
    for mode, p in sets.items():
        if p.mode != mode:
            raise ValueError(f"sets[{mode!r}] is a {p.mode!r} parameter set")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"format": FORMAT,
                                "sets": {m: params_to_dict(sets[m]) for m in MODES}},
                               indent=1) + "\n")
    return path


def read_params_file(path: Path) -> dict[str, P.PostureParams]:
    """``{mode: PostureParams}`` of a params file; ValueError naming what is wrong."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT or "sets" not in data:
        raise ValueError(f"{path}: not a params file (format {FORMAT} with 'sets')")
    sets = data["sets"]
    if not isinstance(sets, dict) or sorted(sets) != sorted(MODES):
        raise ValueError(f"{path}: 'sets' must hold exactly {MODES}")
    out = {m: params_from_dict(sets[m], f"{path.name}:sets.{m}") for m in MODES}
    for m, p in out.items():
        if p.mode != m:
            raise ValueError(f"{path}: sets.{m}.mode is {p.mode!r}")
    return out


def tuned_policy_dir(name: str | Path) -> Path | None:
    """The folder of a tuned classical policy named ``name``: a folder holding ``params.json``
    given by path, or the name of one under ``baselines/`` (:func:`resources.baselines_dir`,
    the checkout's or the installed package data). None when there is none."""
    from hexapod_gym import resources

    candidates = [Path(name)]
    try:
        candidates.append(resources.baselines_dir() / str(name))
    except FileNotFoundError:  # pragma: no cover - no data at all
        pass
    for c in candidates:
        folder = c.parent if c.name == PARAMS_FILE else c
        if folder.is_dir() and (folder / PARAMS_FILE).is_file():
            return folder
    return None


def named_params(name: str | Path, mode: str) -> P.PostureParams:
    """The parameter set a name stands for in controller ``mode`` ("standing" / "walking"):
    the dissertation's set for "standing" / "walking" (Tables 7.1-7.4, the name must then be
    ``mode`` itself or the other mode's set is meant), else the ``mode`` set of a tuned policy
    (:func:`tuned_policy_dir`: a folder holding ``params.json``, the file itself, or a name
    under ``baselines/`` such as "classical_tuned"). ValueError naming what is missing."""
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if str(name) not in MODES:
        folder = tuned_policy_dir(name)
        if folder is None:
            raise ValueError(f"controller parameters {str(name)!r}: not 'standing'/'walking' "
                             f"and no params.json at that path or under baselines/")
        return read_params_file(folder / PARAMS_FILE)[mode]
    return P.params_for(str(name))  # type: ignore[arg-type]


def read_residual_modes(folder: Path) -> tuple[str, ...]:
    """The ``residual_modes`` of ``folder``'s ``deploy.json``, in :data:`MODES` order (all modes
    when there is none); a file that is not JSON, has other keys, or names no mode or an unknown
    one is a ValueError naming it."""
    path = Path(folder) / DEPLOY_FILE
    if not path.is_file():
        return MODES
    try:
        data = json.loads(path.read_text())
    except ValueError as exc:
        raise ValueError(f"{path}: not JSON ({exc})") from None
    if not isinstance(data, dict) or set(data) - {"residual_modes"}:
        raise ValueError(f"{path}: expected an object with the one key 'residual_modes', "
                         f"got {data!r}")
    modes = data.get("residual_modes")
    try:
        check_residual_modes(modes if isinstance(modes, list) else [])
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return tuple(m for m in MODES if m in modes)


def check_residual_modes(modes: typing.Sequence[str]) -> None:
    """A ValueError unless ``modes`` names at least one of :data:`MODES`, each once, and
    nothing else."""
    if not modes or any(m not in MODES for m in modes) or len(set(modes)) != len(modes):
        raise ValueError(f"residual_modes must be a non-empty list of distinct modes from "
                         f"{list(MODES)}, got {list(modes)!r}")


def write_residual_modes(folder: Path, modes: typing.Sequence[str] | None) -> None:
    """Write ``folder``'s ``deploy.json`` with the residual's controller ``modes`` (None: all
    modes, so the file is removed if there is one); an empty or unknown mode is a ValueError."""
    path = Path(folder) / DEPLOY_FILE
    if modes is None:
        path.unlink(missing_ok=True)
        return
    check_residual_modes(modes)
    path.write_text(json.dumps({"residual_modes": [m for m in MODES if m in modes]}) + "\n")
