#!/usr/bin/env python3
"""mypy over ``baselines/``, held to a committed baseline of its known errors.

    python scripts/mypy_baseline.py check     # CI: fails on a new error or a stale entry
    python scripts/mypy_baseline.py update    # rewrite the baseline from the current errors

``fdi_gym`` and ``leaderboard`` are checked to zero errors (``mypy fdi_gym leaderboard``, the
``[tool.mypy]`` settings in ``pyproject.toml``). ``baselines`` is not typed to that standard yet,
so its known errors are listed in ``mypy-baseline.txt``: one line per error, as mypy prints it
without its line and column numbers (which move with every edit), sorted. ``check`` fails when
mypy reports an error the baseline does not list (a new one), and when the baseline lists an
error mypy no longer reports (fixed: run ``update`` so that the baseline only shrinks).
"""

from __future__ import annotations

import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = ROOT / "mypy-baseline.txt"
PACKAGE = "baselines"
MYPY = [
    "-m",
    "mypy",
    PACKAGE,
    "--show-error-codes",
    "--no-error-summary",
    "--no-pretty",
    "--hide-error-context",
    "--no-color-output",
]
_POSITION = re.compile(r"^(?P<path>[^:]+):\d+(?::\d+)?: (?P<rest>error: .*)$")
# Some messages name another line ("already defined on line 45"): that moves too.
_LINE_REFERENCE = re.compile(r"\bline \d+\b")


def normalise(line: str) -> str | None:
    """``path: error: message  [code]`` for one of mypy's error lines, else ``None``."""
    match = _POSITION.match(line.strip())
    if match is None:
        return None
    return f"{match['path']}: {_LINE_REFERENCE.sub('line N', match['rest'])}"


def current_errors() -> Counter[str]:
    run = subprocess.run(
        [sys.executable, *MYPY], cwd=ROOT, capture_output=True, text=True, check=False
    )
    # mypy exits 0 (no errors) or 1 (errors); 2 is a crash or a bad invocation.
    if run.returncode not in (0, 1):
        sys.exit(f"mypy failed (exit {run.returncode}):\n{run.stdout}{run.stderr}")
    return Counter(e for e in map(normalise, run.stdout.splitlines()) if e is not None)


def read_baseline() -> Counter[str]:
    if not BASELINE.exists():
        return Counter()
    return Counter(line for line in BASELINE.read_text().splitlines() if line.strip())


def main(argv: list[str]) -> int:
    if argv not in (["check"], ["update"]):
        print(__doc__)
        return 2
    errors = current_errors()
    if argv == ["update"]:
        BASELINE.write_text("".join(f"{e}\n" for e in sorted(errors.elements())))
        print(f"{BASELINE.name}: {sum(errors.values())} known errors of mypy {PACKAGE}")
        return 0
    known = read_baseline()
    new, fixed = errors - known, known - errors
    for error in sorted(new.elements()):
        print(f"new: {error}")
    for error in sorted(fixed.elements()):
        print(f"fixed (remove it from the baseline): {error}")
    if new or fixed:
        print(
            f"mypy {PACKAGE}: {sum(new.values())} new errors, {sum(fixed.values())} fixed ones "
            f"still in {BASELINE.name}; fix the new ones, then run "
            "`python scripts/mypy_baseline.py update`"
        )
        return 1
    print(f"mypy {PACKAGE}: the {sum(known.values())} known errors of {BASELINE.name}, no new one")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
