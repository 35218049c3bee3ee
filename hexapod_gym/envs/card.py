"""The env card's tables from the code that defines them (``docs/ENV_CARD.md``).

The observation table comes from the layout :class:`~hexapod_gym.episode.observation.
ObservationBuilder` builds (:func:`~hexapod_gym.episode.observation.observation_table`), the
reward table from the reward terms and their default weights
(:func:`~hexapod_gym.episode.rewards.reward_table`), the info table from the keys the task
reports (:func:`~hexapod_gym.episode.tasks.info_table`). In the card each sits between the markers
``<!-- generated: NAME ... -->`` and ``<!-- end generated: NAME -->``; this rewrites what is
between them, or checks it:

    python -m hexapod_gym.envs.card [--check] [CARD]

(CARD: default the checkout's ``docs/ENV_CARD.md``; ``--check`` exits 1 naming the tables that
differ, writing nothing.)
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable
from pathlib import Path

from hexapod_gym.episode.observation import observation_table
from hexapod_gym.episode.rewards import reward_table
from hexapod_gym.episode.tasks import info_table

#: The generated tables, by marker name.
TABLES: dict[str, Callable[[], str]] = {"observation": observation_table,
                                         "reward": reward_table, "info": info_table}
#: The command that regenerates them (written into the start marker).
COMMAND = "python -m hexapod_gym.envs.card"


def _pattern(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- generated: {name}\b[^>]*-->\n)(.*?)(<!-- end generated: {name} -->)",
                      re.DOTALL)


def render(card: str) -> tuple[str, list[str]]:
    """``card`` with every generated table rewritten, and the names of those that changed.
    ValueError naming a table whose markers are missing or repeated."""
    changed = []
    for name, make in TABLES.items():
        pattern = _pattern(name)
        found = pattern.findall(card)
        if len(found) != 1:
            raise ValueError(f"the card needs exactly one '<!-- generated: {name} ... -->' ... "
                             f"'<!-- end generated: {name} -->' pair, found {len(found)}")
        table = make()
        if found[0][1] != table:
            changed.append(name)
        card = pattern.sub(lambda m, t=table: m.group(1) + t + m.group(3), card)
    return card, changed


def default_card() -> Path:
    """The checkout's ``docs/ENV_CARD.md`` (FileNotFoundError from an installed wheel)."""
    from hexapod_gym.resources import source_root

    root = source_root()
    if root is None:
        raise FileNotFoundError("no source checkout: give the card's path")
    return root / "docs" / "ENV_CARD.md"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Regenerate (or --check) the env card's "
                                 "observation and reward tables from the code.")
    ap.add_argument("card", nargs="?", type=Path, default=None,
                    help="the card (default: the checkout's docs/ENV_CARD.md)")
    ap.add_argument("--check", action="store_true",
                    help="write nothing; exit 1 if a table differs from the code's")
    args = ap.parse_args(argv)
    path = args.card or default_card()
    text, changed = render(path.read_text())
    if args.check:
        if changed:
            print(f"{path}: the {', '.join(changed)} table(s) differ from the code; run {COMMAND}")
            return 1
        print(f"{path}: the tables match the code")
        return 0
    path.write_text(text)
    print(f"{path}: {'rewrote ' + ', '.join(changed) if changed else 'unchanged'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
