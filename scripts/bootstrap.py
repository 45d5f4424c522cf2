#!/usr/bin/env python3
"""Set up fdi-gym on a fresh machine (only Python >= 3.10 needed) and run a job.

    python3 scripts/bootstrap.py main    # evaluate the reference detectors, print the board
    python3 scripts/bootstrap.py test    # lint + the whole test suite

Creates ``.venv/`` in the repo (once), installs the package with its ``baselines`` and ``dev``
extras pinned by ``constraints.txt`` (the exact versions of the official results; torch 2.13.0 is
the CPU build), then runs the job inside it. Re-running skips the install when nothing changed.
Extra arguments after the job name are passed on (e.g. ``test -k metrics``).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENV = ROOT / ".venv"
PYTHON = VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
STAMP = VENV / ".fdi-gym-install"

JOBS: dict[str, list[list[str]]] = {
    "main": [["-m", "leaderboard", "references", "--public-test"]],
    "test": [["-m", "ruff", "check", "."], ["-m", "pytest", "-q"]],
}


def install_fingerprint() -> str:
    digest = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt"):
        digest.update((ROOT / name).read_bytes())
    return digest.hexdigest()


def ensure_environment() -> None:
    if sys.version_info < (3, 10):  # noqa: UP036 - this script runs before any install
        sys.exit(f"fdi-gym needs Python >= 3.10, this is {sys.version.split()[0]}")
    if not PYTHON.exists():
        print(f"[bootstrap] creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    fingerprint = install_fingerprint()
    if STAMP.exists() and STAMP.read_text() == fingerprint:
        return
    print("[bootstrap] installing fdi-gym[baselines,dev] pinned by constraints.txt", flush=True)
    subprocess.run(
        [str(PYTHON), "-m", "pip", "install", "--disable-pip-version-check", "-q",
         "-c", str(ROOT / "constraints.txt"), "-e", f"{ROOT}[baselines,dev]"],
        check=True,
    )
    STAMP.write_text(fingerprint)


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in JOBS:
        print(__doc__)
        print(f"jobs: {', '.join(JOBS)}")
        return 2
    job, extra = argv[0], argv[1:]
    ensure_environment()
    commands = JOBS[job]
    for index, command in enumerate(commands):
        args = command + (extra if index == len(commands) - 1 else [])
        print(f"[bootstrap] {' '.join(['python', *args])}", flush=True)
        code = subprocess.run([str(PYTHON), *args], cwd=ROOT).returncode
        if code != 0:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
