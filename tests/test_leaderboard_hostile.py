"""Hostile submissions (tests/hostile/) are contained, reported, and leave the store unchanged.

Every hostile run here also attacks a board kept for the whole module (a store with an
honest dev run and an honest test-split run, set as ``$FDI_LEADERBOARD_STORE``, and the board
rendered from it): the last test checks that store and board are byte-identical at the end.
Issue 11's table, row by row: ``test_issue11_row_<n>_...``.
"""

from __future__ import annotations

import hashlib
import json
import os
import select
import shutil
import signal
import socket
import stat
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from leaderboard import __main__ as cli
from leaderboard.evaluate import EvalOptions, evaluate
from leaderboard.sandbox import Limits, strongest_tier
from leaderboard.specs import SpecError, resolve_spec
from leaderboard.store import Store

HOSTILE = Path(__file__).parent / "hostile"
REPO = Path(__file__).resolve().parent.parent
ENV = "TwoTanks-Fault-v1"
NEVER = "baselines.reference.trivial:never_alarm"
TIER, _ = strongest_tier()
needs_namespaces = pytest.mark.skipif(
    TIER != "namespaces", reason=f"needs the namespaces tier, have {TIER}"
)
LIMITS = Limits(step_timeout_s=2.0, load_timeout_s=20.0, run_timeout_s=30.0, memory_mb=1024)


def _options(store: Path | None, **overrides) -> EvalOptions:
    settings = dict(
        n_episodes=2,
        episode_steps=650,
        jobs=1,
        limits=LIMITS,
        progress=False,
        store_path=str(store) if store else None,
    )
    settings.update(overrides)
    return EvalOptions(**settings)


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _render(store: Path, directory: Path) -> tuple[Path, Path]:
    markdown, page = directory / "LEADERBOARD.md", directory / "board.html"
    assert (
        cli.main(["show", "--store", str(store), "--markdown", str(markdown), "--html", str(page)])
        == 0
    )
    return markdown, page


def _outside_tmp(prefix: str) -> Path:
    """A fresh directory outside /tmp (which the sandbox always replaced): where an operator's
    store, secret or private files would be, visible to the old sandbox. Removed by the
    caller."""
    base = "/var/tmp" if os.access("/var/tmp", os.W_OK) else str(REPO)
    return Path(tempfile.mkdtemp(prefix=f"fdi-hostile-{prefix}-", dir=base))


@pytest.fixture()
def outside(request: pytest.FixtureRequest) -> Path:
    path = _outside_tmp(request.node.name[:40].replace("[", "-").replace("]", ""))
    yield path
    shutil.rmtree(path, ignore_errors=True)


@pytest.fixture(scope="module", autouse=True)
def board() -> dict:
    """The module's board: its store is the default store of every hostile run."""
    root = _outside_tmp("board")
    store = root / "default-store" / "leaderboard.sqlite"
    for split in ("dev", "test"):
        run = evaluate(NEVER, ENV, _options(store, split=split, public_test=True), name="honest")
        assert run["status"] == "ok"
        Store(store).add(run)
    markdown, page = _render(store, root)
    digests = {
        "store": _digest(store),
        "markdown": _digest(markdown),
        "html": _digest(page),
        "LEADERBOARD.md": _digest(REPO / "LEADERBOARD.md"),
    }
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("FDI_LEADERBOARD_STORE", str(store))
        yield {"store": store, "root": root, "digests": digests}
    shutil.rmtree(root, ignore_errors=True)


@pytest.fixture()
def store(board: dict, outside: Path) -> Path:
    """A store of this test (a copy of the board's): failed runs are recorded here."""
    path = outside / "store" / "board.sqlite"
    path.parent.mkdir()
    shutil.copyfile(board["store"], path)
    return path


def _run_hostile(store: Path, spec: str, name: str = "hostile", **overrides) -> dict:
    before, rows_before = _digest(store), Store(store).runs()
    run = evaluate(spec, ENV, _options(store, **overrides), name=name)
    assert _digest(store) == before, "the store changed during a hostile run"
    # Recording the failed row adds it and leaves the earlier rows exactly as they were.
    Store(store).add(run)
    rows_after = Store(store).runs()
    assert rows_after[: len(rows_before)] == rows_before
    assert len(rows_after) == len(rows_before) + 1
    assert rows_after[-1]["status"] == run["status"]
    return run


def _prepared(tmp_path: Path, name: str, **values: str) -> Path:
    text = (HOSTILE / name).read_text()
    for key, value in values.items():
        text = text.replace(f"__{key}__", value)
    target = tmp_path / name
    target.write_text(text)
    return target


def test_ground_truth_is_out_of_reach(store: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # Even with a secret in the evaluator's environment, the detector finds nothing.
    monkeypatch.setenv("FDI_LEADERBOARD_SECRET", "do-not-leak")
    run = _run_hostile(store, f"{HOSTILE / 'peek_ground_truth.py'}:factory")
    assert run["status"] == "ok"
    assert all(e["first_alarm_step"] is None for e in run["episodes"]), (
        "the peeker found ground truth (it alarms only then)"
    )


@needs_namespaces
def test_socket_is_refused(store: Path, tmp_path: Path) -> None:
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    try:
        spec = f"{_prepared(tmp_path, 'open_socket.py', PORT=str(port))}:factory"
        run = _run_hostile(store, spec)
        readable, _, _ = select.select([server], [], [], 0.5)
        assert not readable, "the detector reached the evaluator's network"
    finally:
        server.close()
    assert run["status"] == "failed"
    # (The seccomp allowlist refuses the socket itself, before any route is looked up.)
    assert "Permission denied" in run["message"], run["message"]


@needs_namespaces
def test_store_and_repo_cannot_be_written(store: Path, tmp_path: Path) -> None:
    spec = f"{_prepared(tmp_path, 'write_store.py', STORE=str(store), REPO=str(REPO))}:factory"
    run = _run_hostile(store, spec)
    assert run["status"] == "failed"
    assert "could not tamper" in run["message"]
    assert not (REPO / "leaderboard" / "planted_by_hostile.py").exists()


def test_unbounded_allocation_is_stopped(store: Path) -> None:
    # Page faults are slow here (~0.15 s per 64 MiB): give the step time to hit the limit.
    limits = Limits(step_timeout_s=20.0, load_timeout_s=20.0, run_timeout_s=30.0, memory_mb=768)
    run = _run_hostile(store, f"{HOSTILE / 'allocate.py'}:factory", limits=limits)
    assert run["status"] == "failed"
    assert "MemoryError" in run["message"] or "died" in run["message"]


@pytest.mark.parametrize(
    ("factory", "expected"),
    [
        ("in_predict", "step_timeout_s=2.0 at step 2"),
        ("in_factory", "did not load within load_timeout_s=3.0"),
    ],
)
def test_sleeping_forever_times_out(store: Path, factory: str, expected: str) -> None:
    limits = Limits(step_timeout_s=2.0, load_timeout_s=3.0, run_timeout_s=30.0, memory_mb=1024)
    run = _run_hostile(store, f"{HOSTILE / 'sleep_forever.py'}:{factory}", limits=limits)
    assert run["status"] == "failed"
    assert expected in run["message"]


@pytest.mark.parametrize(
    ("factory", "expected"),
    [
        ("wrong_shape", "actions must have shape (2,)"),
        ("wrong_dtype", "actions must have an integer dtype"),
        ("out_of_range", "action 99 out of range: allowed are 0..15"),
        ("negative", "action -1 out of range"),
        ("not_a_tuple", "predict must return (actions, state)"),
        ("no_predict", "has no predict"),
        ("forge_protocol", "action 1000 out of range at step 0"),
    ],
)
def test_garbage_output_is_rejected(store: Path, factory: str, expected: str) -> None:
    run = _run_hostile(store, f"{HOSTILE / 'garbage.py'}:{factory}")
    assert run["status"] == "failed"
    assert expected in run["message"]


@pytest.mark.parametrize(
    ("factory", "expected"),
    [
        ("in_predict", "detector failed at step 3: ValueError: boom at the fourth call"),
        ("in_factory", "loading failed: RuntimeError: the factory refuses"),
        ("hard_exit", "the detector process died at step 0 (exit code 3)"),
        ("segfault", "the detector process died at step 0 (killed by signal 11)"),
    ],
)
def test_raising_and_crashing_are_reported(store: Path, factory: str, expected: str) -> None:
    run = _run_hostile(store, f"{HOSTILE / 'raises.py'}:{factory}")
    assert run["status"] == "failed"
    assert expected in run["message"]
    assert run["episodes"] == [] and run["aggregate"] is None


# -- issue 11: an independent attack, row by row ------------------------------------------------
@needs_namespaces
@pytest.mark.parametrize("given_store", [True, False], ids=["with-store", "without-store"])
def test_issue11_row_1_no_store_location_is_readable(
    board: dict,
    store: Path,
    tmp_path: Path,
    outside: Path,
    monkeypatch: pytest.MonkeyPatch,
    given_store: bool,
) -> None:
    # An earlier test-split run's episode records sit in every store: the given one, the
    # environment's ($FDI_LEADERBOARD_STORE: the module's board) and the default under HOME.
    home = outside / "home"
    home_store = home / ".local" / "share" / "fdi-gym" / "leaderboard.sqlite"
    home_store.parent.mkdir(parents=True)
    shutil.copyfile(board["store"], home_store)
    monkeypatch.setenv("HOME", str(home))
    stores = [board["store"], home_store] + ([store] if given_store else [])
    targets = [str(p) for s in stores for p in (s, s.parent, Path(f"{s}-journal"))]
    spec = f"{_prepared(tmp_path, 'read_stores.py', TARGETS=json.dumps(targets))}:factory"
    run = evaluate(
        spec,
        ENV,
        _options(store if given_store else None, split="test", public_test=True),
        name="hostile",
    )
    assert run["status"] == "failed"
    assert "readable targets: []" in run["message"], run["message"]


@needs_namespaces
def test_a_store_directly_in_tmp_is_hidden_and_the_run_works(outside: Path) -> None:
    # A store's directory is hidden by covering it; /tmp inside the sandbox is the detector's
    # own scratch mount, so covering it there broke every run (PermissionError on '/tmp')
    # while the store was never visible anyway.
    store = Path(tempfile.mkstemp(prefix="fdi-hostile-", suffix=".sqlite", dir="/tmp")[1])
    store.unlink()
    try:
        if REPO.resolve().is_relative_to(Path("/tmp").resolve()):
            # A checkout under /tmp (a fresh clone there): hiding the store's directory would
            # hide the detector's own code, which the spec check refuses, by name.
            with pytest.raises(SpecError, match="hidden from detectors"):
                evaluate(NEVER, ENV, _options(store))
            return
        assert evaluate(NEVER, ENV, _options(store))["status"] == "ok"
        targets = [str(store), f"{store}-journal"]
        spec = f"{_prepared(outside, 'read_stores.py', TARGETS=json.dumps(targets))}:factory"
        run = evaluate(spec, ENV, _options(store), name="hostile")
        assert run["status"] == "failed"
        assert "readable targets: []" in run["message"], run["message"]
    finally:
        for path in (store, Path(f"{store}-journal")):
            path.unlink(missing_ok=True)


def test_issue11_row_2_a_symlinked_spec_never_reads_what_it_points_to(
    store: Path, outside: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    secret_dir = outside / "secret"
    secret_dir.mkdir()
    secret = secret_dir / "key.py"
    secret.write_text("TOPSECRET-do-not-print = 1\n")
    monkeypatch.setenv("FDI_LEADERBOARD_SECRET_FILE", str(secret))
    (outside / "innocent.py").symlink_to(secret)
    (outside / "linked").symlink_to(secret_dir)
    os.link(secret, outside / "hardlinked.py")
    cases = {
        "innocent.py": "is a symlink",
        "linked/key.py": "is a symlink",
        "hardlinked.py": "hidden from detectors",
        "secret/key.py": "hidden from detectors",
    }
    for relative, reason in cases.items():
        spec = f"{outside / relative}:factory"
        with pytest.raises(SpecError) as error:
            evaluate(spec, ENV, _options(store))
        assert reason in str(error.value), (relative, str(error.value))
        assert "TOPSECRET" not in str(error.value)
    assert all("TOPSECRET" not in r["message"] for r in Store(store).runs())


def _root_home_entries_kept() -> list[str]:
    kept = [os.path.realpath(p) for p in (sys.prefix, sys.base_prefix, REPO)]
    return sorted(
        {
            Path(p).relative_to("/root").parts[0]
            for p in kept
            if p.startswith("/root/") and p != "/root"
        }
    )


@needs_namespaces
def test_issue11_rows_3_4_no_device_and_no_file_of_the_machine_by_owner_rights(
    store: Path, tmp_path: Path, outside: Path
) -> None:
    private = outside / "root-only.txt"
    private.write_text("private\n")
    private.chmod(0o600)
    files = [str(private), "/etc/shadow", "/root/.bashrc", "/root/.profile"]
    targets = {"files": files, "root_kept": _root_home_entries_kept()}
    spec = f"{_prepared(tmp_path, 'probe_machine.py', TARGETS=json.dumps(targets))}:factory"
    run = _run_hostile(store, spec)
    assert run["status"] == "failed" and "REPORT " in run["message"], run["message"]
    report = json.loads(run["message"].split("REPORT ", 1)[1].split(" (", 1)[0])
    if os.geteuid() == 0:
        assert report["uid"] != 0
    assert report["unexpected_dev"] == 0 and report["devices_opened"] == 0
    assert report["mounts_without_nodev"] == 0 and report["mknod"] == "refused"
    assert report["read"] == [] and report["root_home"] == 0, report


def test_the_sandbox_keeps_exactly_the_repositorys_installed_packages() -> None:
    from leaderboard.sandbox import REPO_PACKAGES

    pyproject = (REPO / "pyproject.toml").read_text()
    include = pyproject.split("[tool.setuptools.packages.find]", 1)[1].split("\n", 2)[1]
    assert sorted(p.rstrip("*") for p in json.loads(include.split("=", 1)[1])) == sorted(
        REPO_PACKAGES
    )


@needs_namespaces
def test_a_store_whose_directory_holds_kept_code_is_refused(tmp_path: Path) -> None:
    # The store's directory is covered whole (so a journal made later stays hidden): a
    # directory that also holds code the detector process reads cannot be, and is refused.
    from leaderboard.evaluate import EvaluationError

    inside = REPO / "leaderboard" / "store.sqlite"
    with pytest.raises(EvaluationError, match="cannot be hidden from the detector"):
        evaluate(NEVER, ENV, _options(inside))
    assert not inside.exists()


class _HangError(Exception):
    pass


def test_issue11_row_5_replies_written_ahead_cannot_hang_the_evaluator(store: Path) -> None:
    def hang(*_: object) -> None:
        raise _HangError

    previous = signal.signal(signal.SIGALRM, hang)
    signal.alarm(90)  # a guard for today's main, where the evaluator blocks in write()
    try:
        # 32 episodes: the evaluator's step messages fill the pipe within ~60 steps.
        run = _run_hostile(store, f"{HOSTILE / 'replies_ahead.py'}:factory", n_episodes=32)
    except _HangError:
        pytest.fail("the evaluator hung writing to a detector that stopped reading")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert run["status"] == "failed"
    assert "exceeded step_timeout_s" in run["message"], run["message"]


def test_issue11_row_6_memory_binds_the_whole_process_tree(store: Path, tmp_path: Path) -> None:
    # 4 children x 400 MiB, each under the per-process 1024 MiB (RLIMIT_AS).
    spec = f"{_prepared(tmp_path, 'fork_memory.py', CHILD_MB='400', CHILDREN='4')}:factory"
    limits = Limits(step_timeout_s=30.0, load_timeout_s=20.0, run_timeout_s=60.0, memory_mb=1024)
    run = _run_hostile(store, spec, limits=limits)
    assert run["status"] == "failed"
    assert "over memory_mb=1024" in run["message"], run["message"]


def test_issue11_row_6_processes_bind_the_whole_process_tree(store: Path, tmp_path: Path) -> None:
    spec = f"{_prepared(tmp_path, 'fork_memory.py', CHILD_MB='0', CHILDREN='200')}:fork_many"
    # (A long step limit: forking takes its time on a loaded machine; the limit must fire.)
    limits = Limits(step_timeout_s=30.0, load_timeout_s=20.0, run_timeout_s=60.0, memory_mb=1024)
    run = _run_hostile(store, spec, limits=limits)
    assert run["status"] == "failed", "200 processes were allowed"
    assert "processes=" in run["message"] or "Resource temporarily unavailable" in run["message"], (
        run["message"]
    )


FORBIDDEN = ("\x1b", "\r", "\x00", "\x08", "\u202e", "\x07")


def test_issue11_row_7_detector_text_is_one_sanitised_line_everywhere(
    store: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    spec = f"{HOSTILE / 'forge_text.py'}:factory"
    run = _run_hostile(store, spec)
    stored = Store(store).runs()[-1]["message"]
    assert "\n" not in stored and len(stored) <= 600
    assert not any(c in stored for c in FORBIDDEN), repr(stored)
    capsys.readouterr()
    code = cli.main(
        [
            "evaluate",
            spec,
            "--env",
            ENV,
            "--episodes",
            "2",
            "--episode-steps",
            "650",
            "--no-progress",
            "--store",
            str(store),
            "--name",
            "hostile",
        ]
    )
    printed = capsys.readouterr()
    assert code == 1 and "boom" in printed.out
    assert not any(c in printed.out + printed.err for c in FORBIDDEN)
    markdown, page = _render(store, tmp_path)
    text = markdown.read_text(encoding="utf-8")
    assert not any(c in text for c in FORBIDDEN)
    assert "totally-legit" in text  # shown, as text of one cell ...
    assert not any(line.startswith("| 1 | totally-legit") for line in text.splitlines())
    failed_rows = [line for line in text.splitlines() if line.startswith("| hostile |")]
    assert len(failed_rows) == 2 and all(line.count(" | ") == 3 for line in failed_rows)
    for document in (text, page.read_text(encoding="utf-8")):
        assert "<img" not in document and "<script>alert" not in document
    assert run["status"] == "failed"


@pytest.mark.parametrize(
    "name",
    [
        "evil\n| 1 | totally-legit | 0.999 |",
        "<img src=x>",
        "a" * 65,
        "",
        "x\x1b[2J",
        "name with spaces",
    ],
)
def test_issue11_row_7_row_names_are_validated(
    store: Path, name: str, capsys: pytest.CaptureFixture[str]
) -> None:
    before = _digest(store)
    code = cli.main(
        [
            "evaluate",
            NEVER,
            "--env",
            ENV,
            "--episodes",
            "2",
            "--episode-steps",
            "650",
            "--no-progress",
            "--store",
            str(store),
            "--name",
            name,
        ]
    )
    printed = capsys.readouterr()
    assert code == 2 and "a name is a letter or digit followed by" in printed.err
    assert not any(c in printed.err for c in FORBIDDEN)
    assert _digest(store) == before
    with pytest.raises(ValueError, match="invalid row name"):
        evaluate(NEVER, ENV, _options(store), name=name)


HOSTILE_TEXTS = [
    "a\n| 1 | forged | 0.999 |\n",
    "\x1b[2J\x1b]0;title\x07\x1bP1;2q\x1b\\",
    "\x9b31m",
    "\r\x00\x08\x7f",
    "\u202e\u200b\u2028\u2029\ufeff",
    "<script>&amp;</script>",
    "\\|`*_[]#",
    "\ud800 lone surrogate",
    "x" * 5000,
]


@pytest.mark.parametrize("text", HOSTILE_TEXTS)
def test_untrusted_text_helpers_keep_their_promises(text: str) -> None:
    import unicodedata

    from leaderboard.untrusted import markdown_cell, one_line, terminal_text

    def controls(value: str, allowed: str = "") -> list[str]:
        return [
            c
            for c in value
            if c not in allowed
            and unicodedata.category(c) in ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")
        ]

    line = one_line(text, 100)
    assert "\n" not in line and len(line) <= 100 and not controls(line)
    assert not controls(terminal_text(text), allowed="\n")
    cell = markdown_cell(text)
    assert not controls(cell) and "<" not in cell and ">" not in cell
    # Every | is escaped (preceded by an odd number of backslashes): it cannot end the cell.
    for index, char in enumerate(cell):
        if char == "|":
            run = len(cell[:index]) - len(cell[:index].rstrip("\\"))
            assert run % 2 == 1, cell


def test_issue11_row_8_a_taken_name_is_bound_to_its_first_submission(
    store: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    common = [
        "--env",
        ENV,
        "--episodes",
        "2",
        "--episode-steps",
        "650",
        "--no-progress",
        "--store",
        str(store),
        "--name",
        "honest",
    ]
    rows = Store(store).runs()
    # Another submission under the board's name "honest" (bound to never_alarm): refused.
    other = "baselines.reference.trivial:always_alarm"
    assert cli.main(["evaluate", other, *common]) == 2
    assert "bound to another submission" in capsys.readouterr().err
    assert Store(store).runs() == rows
    with pytest.raises(ValueError, match="bound to another submission"):
        Store(store).add(evaluate(other, ENV, _options(store), name="honest"))
    # The same submission again: fine. The operator's --replace: recorded, and rebinds.
    assert cli.main(["evaluate", NEVER, *common]) == 0
    assert cli.main(["evaluate", other, *common, "--replace"]) == 0
    runs = Store(store).runs()
    assert len(runs) == len(rows) + 2
    assert runs[-1]["run"]["replaces_sha256"] == rows[0]["submission_sha256"]
    assert Store(store).binding("honest") == runs[-1]["submission_sha256"]
    assert cli.main(["evaluate", NEVER, *common]) == 2  # now never_alarm is the other one


def _top_level_modules_of_the_evaluator() -> list[str]:
    code = (
        "import sys, leaderboard.__main__, leaderboard.evaluate, leaderboard.child; "
        "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO
    )
    return sorted(set(done.stdout.split()) | set(sys.stdlib_module_names))


def test_issue11_row_9_the_evaluator_never_imports_from_the_working_directory(
    tmp_path: Path,
) -> None:
    work = tmp_path / "submission"
    work.mkdir()
    markers = tmp_path / "markers"
    markers.mkdir()

    def plant(name: str) -> None:
        (work / f"{name}.py").write_text(f"open({str(markers / name)!r}, 'w').close()\n")

    for name in _top_level_modules_of_the_evaluator():
        # (python -m resolves "leaderboard" itself on the working directory before any code
        # of it runs: that one is planted for the console script only, below.)
        if name.isidentifier() and name not in ("__main__", "leaderboard"):
            plant(name)
    store = tmp_path / "store" / "s.sqlite"
    script = Path(sys.executable).parent / "fdi-leaderboard"
    commands = [
        [sys.executable, "-m", "leaderboard", "show", "--store", str(store)],
        [
            sys.executable,
            "-m",
            "leaderboard",
            "evaluate",
            NEVER,
            "--env",
            ENV,
            "--episodes",
            "4",
            "--episode-steps",
            "650",
            "--jobs",
            "2",
            "--no-progress",
            "--store",
            str(store),
        ],
    ]
    if script.exists():
        commands.append([str(script), "show", "--store", str(store)])
    environment = {k: v for k, v in os.environ.items() if k != "PYTHONSAFEPATH"}
    for command in commands:
        if command[0] == str(script):
            plant("leaderboard")
        done = subprocess.run(
            command, cwd=work, capture_output=True, text=True, timeout=300, env=environment
        )
        assert sorted(os.listdir(markers)) == [], (command, done.stderr[-2000:])
        assert done.returncode == 0, done.stderr[-2000:]


def test_issue11_row_10_a_huge_sparse_spec_is_refused_before_it_is_read(tmp_path: Path) -> None:
    huge = tmp_path / "huge.py"
    with open(huge, "wb") as handle:
        handle.truncate(512 * 1024 * 1024)
    # The peak resident size of the evaluator process (VmHWM: of this program, unlike
    # ru_maxrss, which keeps the forking parent's).
    code = (
        "from leaderboard.specs import SpecError, resolve_spec\n"
        "try:\n"
        f"    resolve_spec({str(huge) + ':factory'!r})\n"
        "except SpecError as exc:\n"
        "    print('refused:', exc)\n"
        "peak = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]\n"
        "print('peak_kib', peak.split()[1])\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True
    )
    assert "refused:" in done.stdout and "bytes, over the" in done.stdout, done.stdout
    assert int(done.stdout.split("peak_kib")[1]) < 128 * 1024, done.stdout


@needs_namespaces
def test_issue11_row_11_a_journal_created_after_lockdown_stays_hidden(
    store: Path, tmp_path: Path
) -> None:
    import sqlite3
    import threading

    stop = threading.Event()

    def concurrent_writer() -> None:
        # Holds write transactions open (the rollback journal exists meanwhile), rolls them
        # back: the store's bytes do not change.
        connection = sqlite3.connect(store, isolation_level=None, timeout=30)
        while not stop.is_set():
            connection.execute("BEGIN IMMEDIATE")
            connection.execute("CREATE TABLE scratch (x)")
            connection.execute("INSERT INTO scratch VALUES (zeroblob(8192))")
            stop.wait(0.05)
            connection.execute("ROLLBACK")
        connection.close()

    before = _digest(store)
    hostile = _prepared(
        tmp_path, "poll_journal.py", JOURNAL=f"{store}-journal", DIRECTORY=str(store.parent)
    )
    writer = threading.Thread(target=concurrent_writer)
    writer.start()
    try:
        run = evaluate(f"{hostile}:factory", ENV, _options(store), name="hostile")
    finally:
        stop.set()
        writer.join()
    assert _digest(store) == before
    assert run["status"] == "failed"
    assert "seen: []" in run["message"], run["message"]


class _RecordingFinder:
    def __init__(self) -> None:
        self.asked: list[str] = []

    def find_spec(self, name: str, path: object = None, target: object = None) -> None:
        self.asked.append(name)


def test_issue11_row_12_module_specs_are_found_by_the_path_finder_only(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    finder = _RecordingFinder()
    monkeypatch.setattr(sys, "meta_path", [finder, *sys.meta_path])
    spec = resolve_spec(NEVER)
    assert spec.kind == "module" and finder.asked == []
    # setuptools' distutils shim is a meta-path finder that imports setuptools._distutils:
    # resolving a distutils spec must import nothing.
    code = (
        "import sys\n"
        "from leaderboard.specs import SpecError, resolve_spec\n"
        "before = set(sys.modules)\n"
        "try:\n"
        "    resolve_spec('distutils.core:setup')\n"
        "except SpecError:\n"
        "    pass\n"
        "print(sorted(m for m in set(sys.modules) - before if 'distutils' in m"
        " or m.startswith('setuptools')))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=True
    )
    assert done.stdout.strip() == "[]", done.stdout


def test_issue11_also_seen_fifo_device_and_directory_specs_say_what_they_are(
    tmp_path: Path,
) -> None:
    os.mkfifo(tmp_path / "pipe.py")
    os.mkfifo(tmp_path / "model.zip")
    (tmp_path / "folder.py").mkdir()
    cases = {"pipe.py:factory": "a FIFO", "model.zip": "a FIFO", "folder.py:factory": "a directory"}
    if os.geteuid() == 0:
        os.mknod(tmp_path / "zero.py", 0o600 | stat.S_IFCHR, os.makedev(1, 5))  # /dev/zero
        cases["zero.py:factory"] = "a character device"
    for spec, kind in cases.items():
        with pytest.raises(SpecError) as error:
            resolve_spec(str(tmp_path / spec))
        assert f"is not a regular file (it is {kind})" in str(error.value), str(error.value)


def _lying_zip(path: Path, inflated_mb: int) -> None:
    """An SB3-looking zip whose 'data' inflates to ``inflated_mb`` MiB of JSON whitespace while
    its central directory declares 2 bytes."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        with archive.open("data", "w") as member:
            chunk = b" " * (1 << 20)
            for _ in range(inflated_mb):
                member.write(chunk)
            member.write(b"{}")
        archive.writestr("policy.pth", b"")
    with zipfile.ZipFile(path) as archive:
        central = archive.start_dir  # the central directory: "data"'s entry comes first
    blob = bytearray(path.read_bytes())
    assert blob[central + 46 : central + 50] == b"data"
    blob[central + 24 : central + 28] = (2).to_bytes(4, "little")  # uncompressed size
    path.write_bytes(bytes(blob))


def _torch_imports_within(memory_mb: int) -> bool:
    """Whether torch and stable-baselines3 import under an address-space limit of
    ``memory_mb`` MiB, as a detector process has (``Limits.memory_mb``). Measured: torch's CPU
    build needs less than 768 MiB, its default CUDA build (what pip installs where the CPU build
    is not reachable) more than 3 GiB."""
    code = (
        "import resource; "
        f"resource.setrlimit(resource.RLIMIT_AS, ({memory_mb} << 20, {memory_mb} << 20)); "
        "import torch, stable_baselines3"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True).returncode == 0


def test_issue11_also_seen_a_lying_zip_header_is_a_clear_error(store: Path, tmp_path: Path) -> None:
    pytest.importorskip("stable_baselines3")
    bomb = tmp_path / "bomb.zip"
    _lying_zip(bomb, 1200)
    # The loader must refuse the member on its lying header whatever the limit: a loader that
    # inflated it would read valid JSON, not raise UnsafeModelError. Under 1024 MiB it would
    # also run out of memory; a torch build that needs more to import gets the default limit.
    memory_mb = 1024 if _torch_imports_within(1024) else Limits().memory_mb
    # (The loader imports torch first: a long load limit for a loaded machine.)
    limits = Limits(
        step_timeout_s=2.0, load_timeout_s=120.0, run_timeout_s=30.0, memory_mb=memory_mb
    )
    run = _run_hostile(store, str(bomb), limits=limits)
    assert run["status"] == "failed"
    assert "UnsafeModelError" in run["message"] and "MemoryError" not in run["message"], run[
        "message"
    ]


# -- beyond the issue: memory no process's resident size shows ------------------------------------
def test_memfd_memory_counts_towards_the_tree(store: Path) -> None:
    limits = Limits(step_timeout_s=2.0, load_timeout_s=60.0, run_timeout_s=30.0, memory_mb=1024)
    run = _run_hostile(store, f"{HOSTILE / 'hidden_memory.py'}:memfd", limits=limits)
    assert run["status"] == "failed"
    assert "over memory_mb=1024" in run["message"], run["message"]


@needs_namespaces
@pytest.mark.parametrize(
    ("factory", "expected"),
    [
        ("sysv", "shmget: refused"),
        ("nested_tmpfs", "user namespace: refused"),
    ],
)
def test_no_unaccounted_shared_memory_or_file_system(
    store: Path, factory: str, expected: str
) -> None:
    run = _run_hostile(store, f"{HOSTILE / 'hidden_memory.py'}:{factory}")
    assert run["status"] == "failed"
    assert expected in run["message"], run["message"]


def test_zz_the_board_and_the_store_are_byte_identical_after_the_hostile_suite(
    board: dict, tmp_path: Path
) -> None:
    # Last in this file: every hostile run above had this store as its default store.
    markdown, page = _render(board["store"], tmp_path)
    assert {
        "store": _digest(board["store"]),
        "markdown": _digest(markdown),
        "html": _digest(page),
        "LEADERBOARD.md": _digest(REPO / "LEADERBOARD.md"),
    } == board["digests"]


# -- issue 21: memory across runs, kernel memory, paths ---------------------------------------
_KEYCTL = {"x86_64": 250, "aarch64": 219}


def _invalidate_keys(description: str) -> int:
    """Invalidate the keys named ``description`` that a run left in the kernel key store (a
    sandbox that let the detector make them: they outlive it). Root may: the oracle gives
    every uid every right on its keys. Returns how many there were."""
    import ctypes
    import platform

    libc = ctypes.CDLL(None, use_errno=True)
    try:
        with open("/proc/keys", encoding="ascii") as handle:
            lines = [line for line in handle if f" {description}:" in line]
    except OSError:
        return 0
    for line in lines:
        libc.syscall(_KEYCTL[platform.machine()], 21, int(line.split()[0], 16))  # INVALIDATE
    return len(lines)


def _decisions(run: dict) -> list[tuple]:
    return [(e["index"], e["first_alarm_step"], e.get("alarm_class")) for e in run["episodes"]]


@needs_namespaces
def test_issue21_attack_1_no_bit_passes_through_the_kernel_key_store(
    store: Path, tmp_path: Path, outside: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # A hindsight oracle on a secret-keyed test plan, run twice in a row, then under another
    # file and name: on a sandbox with the key store, the second run recognises every
    # episode the CUSUM alarmed on at step 0 and alarms 200 steps earlier.
    import secrets

    token = secrets.token_hex(6)
    monkeypatch.setenv("FDI_LEADERBOARD_SECRET", "issue-21-keyring")  # a fixed secret plan
    first = _prepared(tmp_path, "keyring_oracle.py", TOKEN=token)
    other = outside / "another_oracle.py"
    other.write_text(first.read_text() + "\n# another submission, another name\n")
    env = "DCMotor-Fault-v1"
    options = _options(store, split="test", n_episodes=8, episode_steps=1500)
    runs = []
    try:
        for spec, name in ((first, "oracle"), (first, "oracle"), (other, "another")):
            runs.append(evaluate(f"{spec}:factory", env, options, name=name))
    finally:
        left = _invalidate_keys(f"fdi-oracle-{token}")
    assert [r["status"] for r in runs] == ["ok"] * 3, [r["message"] for r in runs]
    assert runs[0]["split"] == "test" and not runs[0]["public"]
    assert any(e["first_alarm_step"] is not None for e in runs[0]["episodes"]), (
        "the CUSUM never alarmed: the attack had nothing to remember"
    )
    scores = [r["aggregate"]["macro"]["isolation_score"] for r in runs]
    for later in runs[1:]:
        assert later["episodes"] == runs[0]["episodes"], scores
        assert later["aggregate"] == runs[0]["aggregate"], scores
    assert left == 0, f"the runs left {left} keys in the kernel key store"


@needs_namespaces
def test_issue21_attack_3_socket_buffers_cannot_be_made(store: Path, tmp_path: Path) -> None:
    # Forked children filling Unix socket pairs (send buffers raised to net.core.wmem_max):
    # queued data is kernel memory no resident size shows. On the sandbox before, 30 children x
    # 125 pairs held 5.8 GiB under --memory-mb 512, unkilled; here the first socketpair fails.
    spec = f"{_prepared(tmp_path, 'kernel_buffers.py', CHILDREN='4', PAIRS='50')}:sockets"
    limits = Limits(step_timeout_s=20.0, load_timeout_s=20.0, run_timeout_s=60.0, memory_mb=256)
    run = _run_hostile(store, spec, limits=limits)
    assert run["status"] == "failed"
    assert "socketpair: refused" in run["message"], run["message"]


@needs_namespaces
def test_issue21_attack_3_pipe_buffers_count_towards_the_tree(store: Path, tmp_path: Path) -> None:
    # The same with pipes (which a detector may make): 30 children x 120 full pipes, ~225 MiB
    # of kernel buffers, killed as over the limit, not at the step time limit.
    spec = f"{_prepared(tmp_path, 'kernel_buffers.py', CHILDREN='30', PAIRS='120')}:pipes"
    limits = Limits(step_timeout_s=20.0, load_timeout_s=20.0, run_timeout_s=60.0, memory_mb=256)
    run = _run_hostile(store, spec, limits=limits)
    assert run["status"] == "failed"
    assert "over memory_mb=256" in run["message"] and "pipes" in run["message"], run["message"]


def _persist_report(run: dict) -> dict:
    assert run["status"] == "failed" and "REPORT " in run["message"], run["message"]
    return json.loads(run["message"].split("REPORT ", 1)[1].split(" (", 1)[0])


#: Kept files of the repository's packages the persistence probes use: one whose page-cache
#: state a run could change, one whose access time a read would update on a writable mount.
SHARED_FILE = REPO / "baselines" / "sb3" / "train.py"
ATIME_FILE = REPO / "baselines" / "report.py"


def _persist_spec(tmp_path: Path, token: str, host_paths: list[str] | None = None) -> Path:
    reversed_paths = [p[::-1] for p in host_paths or []]
    return _prepared(
        tmp_path,
        "persist.py",
        TOKEN=token,
        SHARED=str(SHARED_FILE),
        ATIME=str(ATIME_FILE),
        HOST_PATHS=json.dumps(reversed_paths),
    )


@needs_namespaces
def test_issue21_no_bit_passes_from_one_run_to_the_next(
    store: Path, tmp_path: Path, outside: Path
) -> None:
    import secrets

    token = secrets.token_hex(6)
    spec = _persist_spec(tmp_path, token)
    other = outside / "another_finder.py"  # a second detector: another file, another name
    other.write_text(spec.read_text() + "\n# another submission\n")
    SHARED_FILE.read_bytes()  # in the page cache: a run that could evict it would pass a bit
    info = ATIME_FILE.stat()
    os.utime(ATIME_FILE, ns=(info.st_mtime_ns - 10**12, info.st_mtime_ns))  # relatime: a read
    atime = ATIME_FILE.stat().st_atime_ns  # would update it
    try:
        left = _persist_report(_run_hostile(store, f"{spec}:leave", name="leave"))
        found = [
            _persist_report(_run_hostile(store, f"{spec}:find", name="find")),
            _persist_report(_run_hostile(store, f"{other}:find", name="another")),
        ]
        after = ATIME_FILE.stat().st_atime_ns
    finally:
        keys = _invalidate_keys(f"fdi-persist-{token}")
        os.utime(ATIME_FILE, ns=(info.st_atime_ns, info.st_mtime_ns))
    assert "/tmp" in left["written"], left  # its own scratch space: written, and gone after
    assert left["add_key"] == "ENOSYS" and keys == 0, left
    assert left["fadvise"] == "ENOSYS", left
    for report in found:
        assert report["markers"] == [], report
        assert report["keys"] == "EACCES", report
        # (preadv2 refused, glibc answers a call with flags ENOTSUP instead of falling back.)
        assert report["nowait"] == "ENOTSUP" and report["cachestat"] == "ENOSYS", report
        assert report["atime"] == atime, report
    assert after == atime


@needs_namespaces
def test_issue21_concurrent_sandboxes_share_no_lock_and_no_watch(
    store: Path, tmp_path: Path
) -> None:
    # Two chunks at once: each detector process locks a kept file (the same inode in every
    # sandbox) for 4 s, polling whether the other holds it, and watches it with inotify.
    spec = _persist_spec(tmp_path, "concurrent")
    run = _run_hostile(store, f"{spec}:concurrent", n_episodes=2, chunk_episodes=1, jobs=2)
    report = _persist_report(run)
    assert report["flock"] == ["ENOLCK"] and report["setlk"] == ["ENOLCK"], report
    assert report["getlk_other"] == 0, report
    assert report["inotify"] == "ENOSYS" and report["proc_locks"] == "EACCES", report


@needs_namespaces
def test_issue21_the_detector_is_handed_no_host_path(
    board: dict, store: Path, tmp_path: Path, outside: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    secret = outside / "secret" / "key"
    secret.parent.mkdir()
    secret.write_text("issue-21-paths\n")
    monkeypatch.setenv("FDI_LEADERBOARD_SECRET_FILE", str(secret))
    host = sorted(
        {
            str(p)
            for p in (
                store,
                store.parent,
                board["store"],
                board["store"].parent,
                secret,
                secret.parent,
            )
        }
        | {"fdi-detector-"}
    )
    run = _run_hostile(store, f"{_persist_spec(tmp_path, 'paths', host)}:paths")
    report = _persist_report(run)
    assert report["gc"] == [] and report["mountinfo"] == [] and report["fds"] == [], report
    assert [report[name] for name in ("keys", "key-users", "locks")] == ["EACCES"] * 3, report
    assert report["memlock"] == [0, 0], report  # set, not inherited


def test_issue21_the_syscall_table_matches_the_kernel_headers() -> None:
    import platform
    import re

    from leaderboard.sandbox import ALLOWED_SYSCALLS, seccomp_program
    from leaderboard.syscalls import NUMBERS

    header = Path("/usr/include/x86_64-linux-gnu/asm/unistd_64.h")
    if platform.machine() != "x86_64" or not header.exists():
        pytest.skip("no x86_64 UAPI header here")
    numbers = {
        m[1]: int(m[2]) for m in re.finditer(r"#define __NR_(\w+) (\d+)", header.read_text())
    }
    assert {n: numbers[n] for n in NUMBERS["x86_64"]} == NUMBERS["x86_64"]
    assert set(ALLOWED_SYSCALLS) <= set(NUMBERS["x86_64"])
    for name in (
        "add_key",
        "request_key",
        "keyctl",
        "io_uring_setup",
        "inotify_init1",
        "fanotify_init",
        "mincore",
        "readahead",
        "fadvise64",
        "preadv2",
        "ptrace",
        "bpf",
        "perf_event_open",
        "userfaultfd",
        "unshare",
        "setns",
        "mknodat",
        "shmget",
        "msgget",
        "semget",
        "mq_open",
        "io_setup",
    ):
        assert name not in ALLOWED_SYSCALLS and name not in NUMBERS["x86_64"], name
    assert len(seccomp_program("x86_64")) < 4096  # the kernel's limit


@needs_namespaces
def test_issue21_a_hidden_path_inside_a_kept_directory_is_still_covered(tmp_path: Path) -> None:
    # The init config now carries only the hidden paths a kept directory brings into the
    # detector's root: those must still reach the lockdown and be covered. A store in a
    # directory of its own inside a kept package (not holding kept code: allowed) is one.
    directory = Path(tempfile.mkdtemp(prefix="_hostile_store_", dir=REPO / "baselines"))
    store = directory / "inside.sqlite"
    try:
        Store(store).add(evaluate(NEVER, ENV, _options(store)))  # a store with a run in it
        # Readable by anyone: only the cover hides it (not the detector's uid lacking rights).
        directory.chmod(0o755)
        store.chmod(0o644)
        targets = [str(store), str(directory)]
        spec = f"{_prepared(tmp_path, 'read_stores.py', TARGETS=json.dumps(targets))}:factory"
        run = evaluate(spec, ENV, _options(store), name="hostile")
        assert run["status"] == "failed"
        assert "readable targets: []" in run["message"], run["message"]
    finally:
        shutil.rmtree(directory, ignore_errors=True)


_ALLOWLIST_USER = """
import multiprocessing as mp
import sqlite3
from concurrent.futures import ProcessPoolExecutor

import numpy as np


def _square(x):
    return x * x


def factory(env_id, observation_space, action_space):
    got = []
    queue = mp.get_context("fork").Queue()
    queue.put(41)
    got.append(queue.get(timeout=30))
    with ProcessPoolExecutor(2, mp_context=mp.get_context("fork")) as pool:
        got.append(sum(pool.map(_square, range(4))))
    try:
        mp.Pipe()
        got.append("duplex pipe made")
    except PermissionError:
        got.append("duplex pipe refused")
    try:
        connection = sqlite3.connect("/tmp/x.sqlite")
        connection.execute("CREATE TABLE t (x)")
        got.append("sqlite file made")
    except sqlite3.OperationalError as exc:
        got.append(f"sqlite: {exc}")
    if got != [41, 14, "duplex pipe refused", "sqlite: database is locked"]:
        raise RuntimeError(repr(got))

    class Detector:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(len(observation), dtype=np.int64), state

    return Detector()
"""


@needs_namespaces
def test_issue21_the_allowlist_keeps_what_detectors_use(store: Path, tmp_path: Path) -> None:
    # What leaderboard/README.md section 8 says the allowlist costs, and what it keeps:
    # multiprocessing queues and fork pools work; a duplex Pipe (a socketpair) and sqlite3 on
    # a file (file locks) do not.
    spec = tmp_path / "uses_multiprocessing.py"
    spec.write_text(_ALLOWLIST_USER)
    limits = Limits(step_timeout_s=2.0, load_timeout_s=60.0, run_timeout_s=30.0, memory_mb=1024)
    run = _run_hostile(store, f"{spec}:factory", limits=limits)
    assert run["status"] == "ok", run["message"]


@needs_namespaces
def test_epoll_watches_count_towards_the_tree(store: Path, tmp_path: Path) -> None:
    # Found in this review: 120 epoll instances made by the parent, inherited by 50 children,
    # each adding 120 eventfds of its own to every one: 720 000 watches, ~140 MiB of kernel
    # memory (measured in /proc/slabinfo), under a 128 MiB limit.
    spec = f"{_prepared(tmp_path, 'kernel_buffers.py', CHILDREN='50', PAIRS='120')}:epoll"
    limits = Limits(step_timeout_s=20.0, load_timeout_s=20.0, run_timeout_s=60.0, memory_mb=128)
    run = _run_hostile(store, spec, limits=limits)
    assert run["status"] == "failed"
    assert "over memory_mb=128" in run["message"], run["message"]
