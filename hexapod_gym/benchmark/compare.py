"""Compare two result sets number by number: ``python -m hexapod_gym.benchmark.compare A B``.

A and B are benchmark folders (``runs.json``), scenario-report folders (``report.json`` and
``report_files/*.json``) or those files themselves. Rows are matched by their key (benchmark:
scenario, variant, policy; report: scenario, metric; per-run scenario files: name, variant,
mode) and every numeric field is compared exactly (NaN equals NaN), except wall-clock timings
(:data:`TIMING_KEYS`), which no two runs share. ``--rename old=new`` maps scenario names of A
to B's (a renamed experiment). Exit code 0 when everything compared is identical, 1 otherwise;
the differing fields are listed.

This is how a refactor proves it changed no behaviour (the developers' guide: "the benchmark's
numbers before and after are identical").
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

#: Fields that measure the machine, not the robot.
TIMING_KEYS = frozenset({
    "wall_s", "sim_s_per_wall_s", "loop_period_median_ms", "loop_period_p90_ms",
    "loop_period_max_ms",
})

Key = tuple[str, ...]


def _load(path: Path) -> dict[str, Any]:
    return json.loads(path.read_text())


def result_files(root: Path) -> dict[str, Path]:
    """The comparable files under ``root`` (a folder or a single JSON file), by relative name."""
    if root.is_file():
        return {root.name: root}
    out = {}
    for name in ("runs.json", "report.json"):
        if (root / name).is_file():
            out[name] = root / name
    files = root / "report_files"
    if files.is_dir():
        for f in sorted(files.glob("*.json")):
            out[f"report_files/{f.name}"] = f
    if not out:
        raise FileNotFoundError(f"{root}: no runs.json, report.json or report_files/*.json")
    return out


def keyed_rows(data: Any, rename: dict[str, str]) -> dict[Key, dict[str, Any]]:
    """Rows of a runs.json (list), report.json (dict with rows) or per-scenario result file."""
    def scen(name: str) -> str:
        return rename.get(name, name)

    if isinstance(data, list) and data and "policy" in data[0]:  # benchmark runs.json
        return {(scen(r["scenario"]), r["variant"], r["policy"]): r for r in data}
    if isinstance(data, list):  # report_files/<scenario>.json: one entry per run
        return {(scen(r["name"]), r["variant"], r["mode"], str(r["seed"])): r for r in data}
    if "rows" in data:  # scenario report.json
        return {(scen(r["scenario"]), r["metric"]): r for r in data["rows"]}
    return {("",): data}


def _flatten(value: Any, prefix: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(value, dict):
        for k, v in value.items():
            yield from _flatten(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from _flatten(v, f"{prefix}[{i}]")
    else:
        yield prefix, value


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def compare_rows(a: dict[Key, dict], b: dict[Key, dict],
                 ignore: tuple[str, ...] = (), rename: dict[str, str] | None = None) -> list[str]:
    """Differences between two keyed row sets, one line each; fields starting with one of
    ``ignore`` are left out; ``rename`` maps A's scenario names (in the ``scenario`` and
    ``name`` fields) to B's."""
    rename = rename or {}
    out = []
    for key in sorted(set(a) | set(b), key=str):
        if key not in a or key not in b:
            out.append(f"{'/'.join(key)}: only in {'A' if key in a else 'B'}")
            continue
        fa = {k: v for k, v in _flatten(a[key]) if k.split(".")[-1].split("[")[0] not in TIMING_KEYS}
        fb = {k: v for k, v in _flatten(b[key]) if k.split(".")[-1].split("[")[0] not in TIMING_KEYS}
        for field in sorted(set(fa) | set(fb)):
            if field in ("options.command", "command") or field.startswith(ignore):
                continue
            va, vb = fa.get(field, "<missing>"), fb.get(field, "<missing>")
            if field in ("scenario", "name") and isinstance(va, str):
                va = rename.get(va, va)
            if not _same(va, vb):
                out.append(f"{'/'.join(key)}: {field}: {va!r} != {vb!r}")
    return out


def compare(a_root: Path, b_root: Path, rename: dict[str, str] | None = None,
            ignore: tuple[str, ...] = ()) -> list[str]:
    """Every difference between the result sets at ``a_root`` and ``b_root`` (fields starting
    with a prefix in ``ignore`` left out)."""
    rename = rename or {}
    fa, fb = result_files(a_root), result_files(b_root)
    def renamed(name: str) -> str:
        stem = Path(name).stem
        return name if stem not in rename else name.replace(f"{stem}.json", f"{rename[stem]}.json")

    out = []
    matched = set()
    for name in sorted(fa):
        bname = renamed(name)
        if bname not in fb:
            out.append(f"{name}: only in A")
            continue
        matched.add(bname)
        diffs = compare_rows(keyed_rows(_load(fa[name]), rename), keyed_rows(_load(fb[bname]), {}),
                             ignore, rename)
        out += [f"{name}: {d}" for d in diffs]
    out += [f"{name}: only in B" for name in sorted(set(fb) - matched)]
    return out


#: The figures ``--summary`` tabulates per scenario and policy (means over the runs).
SUMMARY_FIELDS = ("max_abs_roll_deg", "max_abs_pitch_deg", "rms_roll_deg", "rms_pitch_deg",
                  "fell")


def summary(a: Path, b: Path, fields: tuple[str, ...] = SUMMARY_FIELDS) -> str:
    """A Markdown table of the benchmark folders' (``runs.json``) means per scenario and
    policy, before (A) -> after (B), of the (scenario, policy) groups whose figures moved: the
    before/after table a change that moves numbers on purpose reports."""
    from hexapod_gym._tables import markdown_table

    def groups(root: Path) -> dict[tuple[str, str], dict[str, float]]:
        runs = _load(root / "runs.json" if root.is_dir() else root)
        acc: dict[tuple[str, str], list[dict]] = {}
        for r in runs:
            acc.setdefault((r["scenario"], r["policy"]), []).append(r)
        return {k: {f: sum(float(r[f]) for r in v) / len(v) for f in fields}
                for k, v in acc.items()}

    ga, gb = groups(a), groups(b)
    rows = []
    for key in ga:
        if key not in gb or ga[key] == gb[key]:
            continue
        rows.append([*key, *(f"{ga[key][f]:.2f} -> {gb[key][f]:.2f}" for f in fields)])
    if not rows:
        return "no figure moved"
    return markdown_table(["scenario", "policy", *fields], rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hexapod_gym.benchmark.compare",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path, help="results before (folder or JSON file)")
    ap.add_argument("b", type=Path, help="results after")
    ap.add_argument("--rename", nargs="*", default=[], metavar="OLD=NEW",
                    help="scenario names of A that B calls differently")
    ap.add_argument("--ignore", nargs="*", default=[], metavar="PREFIX",
                    help="leave out fields whose name starts with PREFIX (a metric whose "
                         "definition changed on purpose)")
    ap.add_argument("--summary", action="store_true",
                    help="benchmark folders: print the before -> after means per scenario and "
                         "policy of the groups that moved, then compare as usual")
    args = ap.parse_args(argv)
    rename = {}
    for item in args.rename:
        old, sep, new = item.partition("=")
        if not sep or not old or not new:
            ap.error(f"--rename takes OLD=NEW, got {item!r}")
        rename[old] = new
    if args.summary:
        print(summary(args.a, args.b))
    try:
        diffs = compare(args.a, args.b, rename, tuple(args.ignore))
    except FileNotFoundError as exc:
        ap.error(str(exc))
    files = result_files(args.a)
    if diffs:
        print("\n".join(diffs))
        print(f"{len(diffs)} difference(s) in {len(files)} file(s)")
        return 1
    left_out = f", fields starting {' '.join(args.ignore)} left out" if args.ignore else ""
    print(f"identical: {len(files)} file(s) ({', '.join(files)}), timings excluded{left_out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
