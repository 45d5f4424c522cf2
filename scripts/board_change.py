"""The change of every board row between two releases, from the README's generated summaries.

    python scripts/board_change.py OLD_REV [NEW_REV]

Reads the block that ``python -m leaderboard show --readme README.md`` writes (between the
``board-summary`` markers) from ``README.md`` at git revision ``OLD_REV`` and at ``NEW_REV``
(default: the work tree), and prints a Markdown table: per row and env, the old and the new
isolation score with their intervals. The two boards come from different secret splits when
the secret changed between them, so a difference also carries the split's sampling error
(about one standard error, see leaderboard/README.md "Splits").
"""

from __future__ import annotations

import argparse
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- board-summary:begin", "<!-- board-summary:end -->"


def readme(rev: str | None) -> str:
    if rev is None:
        return (ROOT / "README.md").read_text(encoding="utf-8")
    return subprocess.run(
        ["git", "show", f"{rev}:README.md"], cwd=ROOT, check=True, capture_output=True, text=True
    ).stdout


def summary(text: str) -> tuple[list[str], dict[str, list[str]]]:
    """``(env ids, {row name: cells})`` of the summary table in ``text``."""
    block = text[text.index(BEGIN) : text.index(END)].splitlines()
    start = next(i for i, line in enumerate(block) if line.startswith("|"))
    # The first table of the block (the ranked one; a papers'-settings table may follow).
    lines = []
    for line in block[start:]:
        if not line.startswith("|"):
            break
        lines.append(line)
    envs = [cell.strip().strip("`") for cell in lines[0].strip("|").split("|")[1:]]
    rows = {}
    for line in lines[2:]:
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    return envs, rows


def score(cell: str) -> str:
    """The score and interval of a cell, without the rank."""
    return re.sub(r"\s*\([^)]*\)\s*$", "", cell) if cell else "-"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", help="git revision of the old board's README.md")
    parser.add_argument(
        "new", nargs="?", default=None, help="git revision of the new one (default: the work tree)"
    )
    args = parser.parse_args(argv)
    old_envs, old = summary(readme(args.old))
    new_envs, new = summary(readme(args.new))
    envs = [e for e in new_envs if e in old_envs] + [e for e in new_envs if e not in old_envs]
    print("| row | env | old board | new board |")
    print("|---|---|---|---|")
    for name in list(new) + [n for n in old if n not in new]:
        for env in envs:
            before = (
                score(old[name][old_envs.index(env)]) if name in old and env in old_envs else "-"
            )
            after = score(new[name][new_envs.index(env)]) if name in new else "-"
            if before == after == "-":
                continue
            print(f"| {name} | {env} | {before} | {after} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
