"""Regenerate ``baselines/results/`` -- every paper-reproduction report -- in one command.

    python -m baselines.report            # rewrite baselines/results/
    python -m baselines.report --check    # regenerate into a temporary directory and compare

runs ``python -m baselines.nnarx.report`` (messai2005 Tables 2-7) and
``python -m baselines.dynamic_nn.report`` (patan2007 Table 2) with their defaults, from the
committed paper-mode weights, in paper mode: Markdown, JSON and PNG figures. ``--check`` exits
non-zero and names every file that differs from the committed one (byte for byte, except the
Markdown's wall-time line, :func:`baselines.common.reporting.mask_wall_time`), is missing, or
is committed but no longer generated.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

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
    return {p.name: p for p in sorted(directory.iterdir())
            if p.is_file() and p.name.startswith(tuple(f"{r}." for r in reports)
                                                 + tuple(f"{r}_" for r in reports))}


def differences(committed_dir: str | Path, regenerated_dir: str | Path,
                reports: tuple[str, ...] = REPORT_PREFIXES) -> list[str]:
    """Every difference between the committed ``reports`` and a regeneration, one line
    each."""
    committed = report_files(Path(committed_dir), reports)
    fresh = report_files(Path(regenerated_dir), reports)
    out = [f"{name}: committed but no longer generated" for name in committed.keys() - fresh]
    out += [f"{name}: generated but not committed" for name in fresh.keys() - committed]
    for name in sorted(committed.keys() & fresh.keys()):
        a, b = committed[name].read_bytes(), fresh[name].read_bytes()
        if name.endswith(".md"):
            a, b = (mask_wall_time(x.decode()).encode() for x in (a, b))
        if a != b:
            out.append(f"{name}: differs from the regeneration")
    return sorted(out)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="regenerate into a temporary directory and compare with "
                             f"{RESULTS_DIR}")
    args = parser.parse_args(argv)
    if not args.check:
        wall = regenerate(RESULTS_DIR)
        print(f"regenerated {RESULTS_DIR} in {wall:.0f} s")
        return
    with tempfile.TemporaryDirectory() as tmp:
        wall = regenerate(tmp)
        diffs = differences(RESULTS_DIR, tmp)
    print(f"regeneration took {wall:.0f} s")
    if diffs:
        print("committed reports differ from a regeneration:\n  " + "\n  ".join(diffs))
        sys.exit(1)
    print(f"{RESULTS_DIR}: equal to a regeneration")


if __name__ == "__main__":
    main()
