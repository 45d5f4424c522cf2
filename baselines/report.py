"""Regenerate ``baselines/results/`` -- every paper-reproduction report -- in one command.

    python -m baselines.report            # rewrite baselines/results/
    python -m baselines.report --check    # regenerate into a temporary directory and compare
    python -m baselines.report --readme README.md   # the headline counts into the README

runs ``python -m baselines.nnarx.report`` (messai2005 Tables 2-7) and
``python -m baselines.dynamic_nn.report`` (patan2007 Table 2) with their defaults, from the
committed paper-mode weights, in paper mode: Markdown, JSON and PNG figures. ``--check`` exits
non-zero and names every file that differs from the committed one, is missing, or is committed
but no longer generated. "Differs" is :mod:`baselines.common.regeneration`'s rule: the floats
of the Markdown and JSON to a stated tolerance (BLAS gives other last bits on another CPU),
everything else exactly, the figures byte for byte; the Markdown's wall-time line is masked
(:func:`baselines.common.reporting.mask_wall_time`).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from baselines.common.regeneration import (
    FLOAT_ABS_TOL,
    FLOAT_REL_TOL,
    TEXT_SUFFIXES,
    compare_text,
)
from baselines.common.reporting import mask_wall_time
from baselines.dynamic_nn import report as dynamic_nn_report
from baselines.nnarx import report as nnarx_report

RESULTS_DIR = Path(__file__).resolve().parent / "results"
#: The file-name prefixes of the generated reports in ``RESULTS_DIR``.
REPORT_PREFIXES = ("nnarx", "dynamic_nn")


def regenerate(out_dir: str | Path, reports: tuple[str, ...] = REPORT_PREFIXES) -> float:
    """Write the ``reports`` (default both) into ``out_dir``; returns the wall time (s)."""
    unknown = set(reports) - set(REPORT_PREFIXES)
    if unknown:
        raise ValueError(f"unknown reports {sorted(unknown)}; known: {REPORT_PREFIXES}")
    began = time.perf_counter()
    if "nnarx" in reports:
        nnarx_report.main(["--out-dir", str(out_dir), "--progress", "false"])
    if "dynamic_nn" in reports:
        dynamic_nn_report.main(["--out-dir", str(out_dir)])
    return time.perf_counter() - began


def report_files(directory: Path, reports: tuple[str, ...] = REPORT_PREFIXES) -> dict[str, Path]:
    """The files of the ``reports`` in ``directory`` (by name)."""
    return {
        p.name: p
        for p in sorted(directory.iterdir())
        if p.is_file()
        and p.name.startswith(tuple(f"{r}." for r in reports) + tuple(f"{r}_" for r in reports))
    }


def compare(
    committed_dir: str | Path,
    regenerated_dir: str | Path,
    reports: tuple[str, ...] = REPORT_PREFIXES,
) -> tuple[list[str], int]:
    """Compare the committed ``reports`` with a regeneration.

    Returns:
        Every difference, one line each (sorted; empty if they agree), and the number of
        float values that differ only within the tolerance (not a difference).
    """
    committed = report_files(Path(committed_dir), reports)
    fresh = report_files(Path(regenerated_dir), reports)
    out = [f"{name}: committed but no longer generated" for name in committed.keys() - fresh]
    out += [f"{name}: generated but not committed" for name in fresh.keys() - committed]
    within = 0
    for name in sorted(committed.keys() & fresh.keys()):
        a, b = committed[name].read_bytes(), fresh[name].read_bytes()
        if not name.endswith(TEXT_SUFFIXES):
            if a != b:
                out.append(
                    f"{name}: differs from the regeneration (binary, compared byte for byte)"
                )
            continue
        text_a, text_b = a.decode(), b.decode()
        if name.endswith(".md"):
            text_a, text_b = mask_wall_time(text_a), mask_wall_time(text_b)
        result = compare_text(text_a, text_b)
        within += result.floats_within_tolerance
        if result.problems:
            out.append(f"{name}: differs from the regeneration: " + "; ".join(result.problems))
    return sorted(out), within


def differences(
    committed_dir: str | Path,
    regenerated_dir: str | Path,
    reports: tuple[str, ...] = REPORT_PREFIXES,
) -> list[str]:
    """Every difference between the committed ``reports`` and a regeneration, one line each
    (:func:`compare`'s first value)."""
    return compare(committed_dir, regenerated_dir, reports)[0]


#: The README block :func:`summary_markdown` fills (``--readme``).
SUMMARY_BEGIN = "<!-- reports-summary:begin (python -m baselines.report --readme README.md) -->"
SUMMARY_END = "<!-- reports-summary:end -->"
VERDICTS = ("reproduced", "explained", "not reproduced")


def _count_row(label: str, verdicts: list[str]) -> str:
    counts = [sum(v == verdict for v in verdicts) for verdict in VERDICTS]
    return f"| {label} | {len(verdicts)} | " + " | ".join(map(str, counts)) + " |"


def summary_markdown(results_dir: str | Path = RESULTS_DIR) -> str:
    """The reports' headlines counted per paper table, from the committed results JSON (the
    README block): how many of each paper's cells are reproduced, explained or not
    reproduced, by the rules each report states."""
    directory = Path(results_dir)
    nnarx = json.loads((directory / "nnarx.json").read_text())["headline"]
    patan = json.loads((directory / "dynamic_nn.json").read_text())["headline"]
    lines = ["| paper cells | cells | " + " | ".join(VERDICTS) + " |", "|---|---|---|---|---|"]
    tables: dict[str, list[str]] = {}
    for row in nnarx["rows"]:
        label = f"messai2005 Table {row['table']} ({row['fault']})"
        tables.setdefault(label, []).extend(cell["verdict"] for cell in row["cells"])
    lines += [_count_row(label, verdicts) for label, verdicts in tables.items()]
    lines.append(_count_row("**messai2005, all**", [v for vs in tables.values() for v in vs]))
    quantities: dict[str, list[str]] = {}
    for row in patan["rows"]:
        for quantity, verdict in row["verdicts"].items():
            quantities.setdefault(f"patan2007 Table 2 {quantity}", []).append(verdict)
    quantities["patan2007 density constants (w, T_q)"] = [d["verdict"] for d in patan["density"]]
    lines += [_count_row(label, verdicts) for label, verdicts in quantities.items()]
    lines.append(_count_row("**patan2007, all**", [v for vs in quantities.values() for v in vs]))
    return "\n".join(lines)


def replace_summary(text: str, summary: str) -> str:
    """``text`` with the block between :data:`SUMMARY_BEGIN` and :data:`SUMMARY_END` replaced
    by ``summary``; a text without both markers is refused."""
    if SUMMARY_BEGIN not in text or SUMMARY_END not in text:
        raise ValueError(f"the README has no block {SUMMARY_BEGIN} ... {SUMMARY_END}")
    head, rest = text.split(SUMMARY_BEGIN, 1)
    return (
        head + SUMMARY_BEGIN + "\n" + summary + "\n" + SUMMARY_END + rest.split(SUMMARY_END, 1)[1]
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--check",
        action="store_true",
        help=f"regenerate into a temporary directory and compare with {RESULTS_DIR}",
    )
    parser.add_argument(
        "--readme",
        type=Path,
        default=None,
        help="only rewrite the reports' summary block of this README from the "
        "committed results JSON (no regeneration)",
    )
    args = parser.parse_args(argv)
    if args.readme is not None:
        args.readme.write_text(replace_summary(args.readme.read_text(), summary_markdown()))
        print(f"wrote the reports' summary into {args.readme}")
        return
    if not args.check:
        wall = regenerate(RESULTS_DIR)
        print(f"regenerated {RESULTS_DIR} in {wall:.0f} s")
        return
    with tempfile.TemporaryDirectory() as tmp:
        wall = regenerate(tmp)
        diffs, within = compare(RESULTS_DIR, tmp)
    print(f"regeneration took {wall:.0f} s")
    if diffs:
        print("committed reports differ from a regeneration:\n  " + "\n  ".join(diffs))
        sys.exit(1)
    print(
        f"{RESULTS_DIR}: equal to a regeneration ({within} float values differ within the "
        f"tolerance, rel {FLOAT_REL_TOL:g} / abs {FLOAT_ABS_TOL:g}: "
        "baselines/common/regeneration.py)"
    )


if __name__ == "__main__":
    main()
