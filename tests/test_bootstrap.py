"""``scripts/bootstrap.py test``: the steps CI runs, the committed-results checks' second run
under another OpenBLAS kernel included (issue 20)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "bootstrap.py"


@pytest.fixture
def bootstrap(monkeypatch):
    """The bootstrap module with the install and every command replaced by a recorder: the
    list it returns gets ``(args, OPENBLAS_CORETYPE seen by the command)`` per command."""
    spec = importlib.util.spec_from_file_location("bootstrap_under_test", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    ran: list[tuple[list[str], str | None]] = []

    def run(command, cwd=None, env=None, **kwargs):
        coretype = (env if env is not None else os.environ).get("OPENBLAS_CORETYPE")
        ran.append((command[1:], coretype))
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(module, "ensure_environment", lambda: None)
    monkeypatch.setattr(module.subprocess, "run", run)
    module.ran = ran
    return module


def test_the_test_job_reruns_the_committed_results_checks_under_sandybridge(
    bootstrap, monkeypatch, capsys
):
    monkeypatch.delenv("OPENBLAS_CORETYPE", raising=False)
    monkeypatch.setattr(bootstrap, "cpu_has_avx", lambda: True)
    monkeypatch.setattr(bootstrap.platform, "machine", lambda: "x86_64")
    assert bootstrap.main(["test"]) == 0
    assert bootstrap.ran == [
        (["-m", "ruff", "check", "."], None),
        (["-m", "ruff", "format", "--check", "."], None),
        (["-m", "mypy", "fdi_gym", "leaderboard"], None),
        (["scripts/mypy_baseline.py", "check"], None),
        (["-m", "pytest", "-q"], None),
        (["-m", "pytest", "-q", "-m", "committed_results"], "Sandybridge"),
    ]
    assert (
        "OPENBLAS_CORETYPE=Sandybridge python -m pytest -q -m committed_results"
        in capsys.readouterr().out
    )


def test_a_set_coretype_is_never_overridden(bootstrap, monkeypatch, capsys):
    monkeypatch.setenv("OPENBLAS_CORETYPE", "Haswell")
    assert bootstrap.main(["test"]) == 0
    # ruff check and format, mypy and its baseline check, pytest
    assert [coretype for _, coretype in bootstrap.ran] == ["Haswell"] * 5
    assert "OPENBLAS_CORETYPE=Haswell is set here: not overriding it" in capsys.readouterr().out


def test_no_second_run_without_the_kernel_or_with_extra_arguments(bootstrap, monkeypatch, capsys):
    monkeypatch.delenv("OPENBLAS_CORETYPE", raising=False)
    monkeypatch.setattr(bootstrap.platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(bootstrap, "cpu_has_avx", lambda: False)
    assert bootstrap.main(["test"]) == 0
    assert len(bootstrap.ran) == 5  # ruff x2, mypy x2, pytest: no second run
    assert "this CPU has no AVX" in capsys.readouterr().out
    monkeypatch.setattr(bootstrap.platform, "machine", lambda: "aarch64")
    assert bootstrap.blas_kernel_run() is None
    assert "aarch64 is not x86-64" in capsys.readouterr().out
    # A selection of the suite (test -k ...) is not CI: the extra arguments go to pytest only.
    bootstrap.ran.clear()
    monkeypatch.setattr(bootstrap.platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(bootstrap, "cpu_has_avx", lambda: True)
    assert bootstrap.main(["test", "-k", "metrics"]) == 0
    assert bootstrap.ran[-1] == (["-m", "pytest", "-q", "-k", "metrics"], None)
    assert len(bootstrap.ran) == 5


def test_this_machine_reads_its_cpu_flags(bootstrap):
    flags = Path("/proc/cpuinfo")
    if not flags.exists():
        pytest.skip("no /proc/cpuinfo")
    has_avx = any(
        line.startswith("flags") and " avx " in f" {line.split(':', 1)[1]} "
        for line in flags.read_text().splitlines()
    )
    assert bootstrap.cpu_has_avx() == has_avx
