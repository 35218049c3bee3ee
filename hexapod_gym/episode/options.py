"""Scenario options: declared defaults, types and ranges, checked before any simulation.

Each scenario declares its options as :class:`Option` objects; :func:`resolve_options` merges
the caller's values over the defaults, coerces strings (from the command line) to the declared
type and raises ValueError naming the scenario and the option for an unknown name, a value of
the wrong type or one out of range.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}


@dataclass(frozen=True)
class Option:
    """One scenario option.

    default: the default value (None allowed when ``allow_none``).
    kind: float, int, bool or str.
    help: one line with the unit.
    check: predicate on the coerced value; ``check_text`` says what it requires.
    allow_none: None is a valid value (e.g. "derive from the seed").
    """

    default: Any
    kind: type
    help: str
    check: Callable[[Any], bool] | None = None
    check_text: str = ""
    allow_none: bool = False


def positive(x: float) -> bool:
    return math.isfinite(x) and x > 0


def non_negative(x: float) -> bool:
    return math.isfinite(x) and x >= 0


def finite(x: float) -> bool:
    return math.isfinite(x)


def _coerce(kind: type, value: Any) -> Any:
    if isinstance(value, str) and kind is not str:
        s = value.strip()
        if kind is bool:
            if s.lower() in _TRUE:
                return True
            if s.lower() in _FALSE:
                return False
            raise TypeError(f"expected a boolean, got {value!r}")
        return kind(s)
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TypeError(f"expected a number, got {value!r}")
        return float(value)
    if kind is int:
        if isinstance(value, bool) or not (
            isinstance(value, int) or (isinstance(value, float) and value.is_integer())
        ):
            raise TypeError(f"expected an integer, got {value!r}")
        return int(value)
    if kind is bool:
        if not isinstance(value, bool):
            raise TypeError(f"expected True or False, got {value!r}")
        return value
    if not isinstance(value, kind):
        raise TypeError(f"expected {kind.__name__}, got {value!r}")
    return value


def resolve_options(
    scenario: str, declared: Mapping[str, Option], given: Mapping[str, Any]
) -> dict[str, Any]:
    """Defaults of ``declared`` updated with ``given``, coerced and checked (ValueError)."""
    unknown = sorted(set(given) - set(declared))
    if unknown:
        raise ValueError(
            f"scenario {scenario!r} has no option(s) {unknown}; valid options: "
            f"{sorted(declared) or 'none'}"
        )
    out: dict[str, Any] = {}
    for name, opt in declared.items():
        value = given.get(name, opt.default)
        if value is None or (isinstance(value, str) and value.strip().lower() == "none"
                             and opt.kind is not str):
            if not opt.allow_none:
                raise ValueError(f"{scenario}: option {name!r} may not be None")
            out[name] = None
            continue
        try:
            v = _coerce(opt.kind, value)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{scenario}: option {name!r}: {exc}") from None
        if opt.check is not None and not opt.check(v):
            raise ValueError(
                f"{scenario}: option {name!r} = {v!r} is invalid"
                + (f" (must be {opt.check_text})" if opt.check_text else "")
            )
        out[name] = v
    return out


def parse_assignments(items: list[str]) -> dict[str, str]:
    """``["a=1", "b=x"]`` -> ``{"a": "1", "b": "x"}``; raises ValueError for an item
    without ``=`` or with an empty name."""
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"option {item!r} must be NAME=VALUE")
        out[name.strip()] = value
    return out
