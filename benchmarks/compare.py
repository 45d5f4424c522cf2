"""Compare two ``python -m benchmarks --json`` runs side by side (e.g. main and a branch, run
back to back on the same machine)::

    python -m benchmarks.compare before.json after.json --labels main branch

Prints a Markdown table: each side's value and its ratio to CartPole in its own run, and the
change of the value.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def load(path: Path) -> dict[str, dict[str, Any]]:
    """The rows of a ``--json`` file by measurement."""
    return {row["measurement"]: row for row in json.loads(path.read_text(encoding="utf-8"))}


def cell(row: dict[str, Any]) -> str:
    value, unit = row["value"], row["unit"]
    text = (
        f"{value:.1f} s"
        if unit == "s"
        else (f"{value:.0f} MiB" if unit == "MiB" else f"{value:,.0f}")
    )
    return text if row.get("ratio") is None else f"{text} ({row['ratio']:.2f}x)"


def table(
    before: dict[str, dict[str, Any]], after: dict[str, dict[str, Any]], labels: tuple[str, str]
) -> str:
    lines = [f"| measurement | {labels[0]} | {labels[1]} | change |", "|---|---|---|---|"]
    for name, row in before.items():
        if name not in after:
            continue
        change = after[name]["value"] / row["value"] - 1.0 if row["value"] else float("nan")
        lines.append(f"| {name} | {cell(row)} | {cell(after[name])} | {change:+.0%} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--labels", nargs=2, default=("before", "after"))
    args = parser.parse_args(argv)
    print(table(load(args.before), load(args.after), tuple(args.labels)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
