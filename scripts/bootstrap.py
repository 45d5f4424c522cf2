#!/usr/bin/env python3
"""Set up fdi-gym on a fresh machine (only Python >= 3.10 needed) and run a job.

    python3 scripts/bootstrap.py main    # evaluate the reference detectors, print the board
    python3 scripts/bootstrap.py test    # ruff check and format, mypy, the whole suite

Creates ``.venv/`` in the repo (once), installs the package with its ``baselines``, ``dev`` and
``distributed`` (Ray: the Ray backend's tests run in CI) extras pinned by ``constraints.txt``
(the exact versions of the official results), then runs the job inside it. Re-running skips
the install when nothing changed. Extra arguments after the job name are passed on (e.g.
``test -k metrics``).

``test`` without extra arguments (what CI runs) then runs the committed-results checks
(``pytest -m committed_results``: the reproduction reports against a regeneration) a second
time with ``OPENBLAS_CORETYPE=Sandybridge``: OpenBLAS picks its kernel by CPU, so results that
pass through it differ in their last bits between machines; the checks compare floats to a
stated tolerance (``baselines/common/regeneration.py``) and this run shows that they pass on
another kernel than the default. It is not run when ``OPENBLAS_CORETYPE`` is already set (a
machine may need its own setting; the suite ran under it), nor on a CPU without AVX or not
x86-64 (no Sandybridge kernel), each said in one line.

torch: the pinned ``torch==X`` also matches the local-version builds ``X+cu130`` and ``X+cpu``,
and pip takes the highest, i.e. a CUDA build of several GB when the index offers one. On a
machine without an NVIDIA driver the bootstrap first asks pip (dry run, the user's own pip
configuration: find-links, extra index) whether ``X+cpu`` is reachable, and if so pins it; if
not it says so in one line and installs the default build.
"""

from __future__ import annotations

import hashlib
import os
import platform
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
    "test": [
        ["-m", "ruff", "check", "."],
        ["-m", "ruff", "format", "--check", "."],
        # fdi_gym and leaderboard to zero errors; baselines against its committed baseline.
        ["-m", "mypy", "fdi_gym", "leaderboard"],
        ["scripts/mypy_baseline.py", "check"],
        ["-m", "pytest", "-q"],
    ],
}


#: The test job's second run of the committed-results checks: their pytest command and the
#: OpenBLAS kernel it forces (an older kernel every x86-64 CPU with AVX runs, whose last bits
#: differ from the default kernels'; measured in issue 20).
COMMITTED_RESULTS_CHECKS = ["-m", "pytest", "-q", "-m", "committed_results"]
BLAS_CHECK_CORETYPE = "Sandybridge"


TORCH_CPU_CONSTRAINT = VENV / "torch-cpu-constraint.txt"
#: The extras every bootstrapped environment has (CI runs the tests of all of them).
EXTRAS = "baselines,dev,distributed"


def install_fingerprint(extra: bytes = b"") -> str:
    digest = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt"):
        digest.update((ROOT / name).read_bytes())
    digest.update(extra)
    return digest.hexdigest()


def pinned_torch() -> str | None:
    """The torch version ``constraints.txt`` pins (``None`` if it pins none)."""
    for line in (ROOT / "constraints.txt").read_text().splitlines():
        name, sep, version = line.split("#", 1)[0].strip().partition("==")
        if sep and name.strip().lower() == "torch":
            return version.strip()
    return None


def has_cuda_gpu() -> bool:
    """An NVIDIA driver is loaded (the CUDA build of torch would be used)."""
    return Path("/proc/driver/nvidia/gpus").is_dir() and any(
        Path("/proc/driver/nvidia/gpus").iterdir()
    )


def cpu_torch_constraint() -> str | None:
    """``torch==X+cpu`` if this machine has no CUDA GPU and pip can reach that build, else
    ``None`` (with one line saying why the default build is used)."""
    version = pinned_torch()
    if version is None or "+" in version or sys.platform != "linux":
        return None  # macOS and Windows wheels on PyPI are CPU builds already
    if has_cuda_gpu():
        print(
            "[bootstrap] NVIDIA GPU found: installing the default (CUDA) build of torch", flush=True
        )
        return None
    wanted = f"torch=={version}+cpu"
    probe = subprocess.run(
        [
            str(PYTHON),
            "-m",
            "pip",
            "install",
            "--disable-pip-version-check",
            "--dry-run",
            "--no-deps",
            "--quiet",
            wanted,
        ],
        capture_output=True,
        text=True,
    )
    if probe.returncode == 0:
        print(f"[bootstrap] no CUDA GPU: pinning the CPU build {wanted}", flush=True)
        return wanted
    print(
        f"[bootstrap] no CUDA GPU, but {wanted} is not reachable (add a local wheel to pip's "
        "find-links or --extra-index-url https://download.pytorch.org/whl/cpu to pip.conf); "
        "installing the default build (CUDA, about 3.4 GB on Linux; a detector process needs "
        "more than 3 GiB of address space to import it: keep --memory-mb at its default 4096 "
        "or above for torch detectors)",
        flush=True,
    )
    return None


def ensure_environment() -> None:
    if sys.version_info < (3, 10):  # noqa: UP036 - this script runs before any install
        sys.exit(f"fdi-gym needs Python >= 3.10, this is {sys.version.split()[0]}")
    if not PYTHON.exists():
        print(f"[bootstrap] creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    if STAMP.exists() and STAMP.read_text() == install_fingerprint(_stamped_torch()):
        return
    constraints = ["-c", str(ROOT / "constraints.txt")]
    torch_cpu = cpu_torch_constraint()
    if torch_cpu is not None:
        TORCH_CPU_CONSTRAINT.write_text(torch_cpu + "\n")
        constraints += ["-c", str(TORCH_CPU_CONSTRAINT)]
    else:
        TORCH_CPU_CONSTRAINT.unlink(missing_ok=True)
    print(f"[bootstrap] installing fdi-gym[{EXTRAS}] pinned by constraints.txt", flush=True)
    subprocess.run(
        [
            str(PYTHON),
            "-m",
            "pip",
            "install",
            "--disable-pip-version-check",
            "-q",
            *constraints,
            "-e",
            f"{ROOT}[{EXTRAS}]",
        ],
        check=True,
    )
    STAMP.write_text(install_fingerprint(_stamped_torch()))


def _stamped_torch() -> bytes:
    """What the install chose for torch (part of the stamp, so a changed choice reinstalls)."""
    return TORCH_CPU_CONSTRAINT.read_bytes() if TORCH_CPU_CONSTRAINT.exists() else b""


def cpu_has_avx() -> bool:
    """Whether this CPU has AVX (what OpenBLAS's Sandybridge kernel needs); ``True`` where
    the flags cannot be read (not Linux)."""
    try:
        cpuinfo = Path("/proc/cpuinfo").read_text()
    except OSError:
        return True
    return any(
        line.startswith("flags") and "avx" in line.split(":", 1)[-1].split()
        for line in cpuinfo.splitlines()
    )


def blas_kernel_run() -> dict[str, str] | None:
    """The environment of the second committed-results run (``OPENBLAS_CORETYPE`` forced to
    :data:`BLAS_CHECK_CORETYPE`), or ``None`` with one line saying why it is not run here."""
    if "OPENBLAS_CORETYPE" in os.environ:
        print(
            f"[bootstrap] OPENBLAS_CORETYPE={os.environ['OPENBLAS_CORETYPE']} is set here: "
            "not overriding it (the suite ran the committed-results checks under it)",
            flush=True,
        )
        return None
    if platform.machine().lower() not in ("x86_64", "amd64"):
        print(
            f"[bootstrap] {platform.machine()} is not x86-64: no {BLAS_CHECK_CORETYPE} "
            "kernel to run the committed-results checks on",
            flush=True,
        )
        return None
    if not cpu_has_avx():
        print(
            f"[bootstrap] this CPU has no AVX: OpenBLAS's {BLAS_CHECK_CORETYPE} kernel "
            "cannot run here; the committed-results checks ran on the default kernel only",
            flush=True,
        )
        return None
    return {**os.environ, "OPENBLAS_CORETYPE": BLAS_CHECK_CORETYPE}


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
    if job == "test" and not extra:
        env = blas_kernel_run()
        if env is not None:
            print(
                f"[bootstrap] OPENBLAS_CORETYPE={BLAS_CHECK_CORETYPE} "
                f"{' '.join(['python', *COMMITTED_RESULTS_CHECKS])}",
                flush=True,
            )
            return subprocess.run(
                [str(PYTHON), *COMMITTED_RESULTS_CHECKS], cwd=ROOT, env=env
            ).returncode
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
