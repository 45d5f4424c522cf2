"""Exit codes of the multi-run commands (issue 20, point 7): a test split skipped because no
secret is set is not a failure. ``submit``, ``references`` and ``ceiling`` exit 4 then (with a
line saying what was skipped and why), 1 only when a detector failed, 0 when every split ran."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import gymnasium as gym
import pytest

import fdi_gym  # noqa: F401 - registers the envs
from fdi_gym.benchmark.splits import SECRET_ENV, SECRET_FILE_ENV
from leaderboard import __main__ as cli
from leaderboard.references import Reference
from leaderboard.store import Store

ENV = "TwoTanks-Fault-v1"
NEVER = "baselines.reference.trivial:never_alarm"
FAILING = "def factory(env_id, observation_space, action_space):\n    raise RuntimeError('no')\n"


@pytest.fixture
def short(monkeypatch: pytest.MonkeyPatch) -> None:
    """No secret, and short splits (the official sizes take minutes)."""
    monkeypatch.delenv(SECRET_ENV, raising=False)
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    original = cli._options
    steps = 200 + gym.make(ENV).unwrapped.catalogue.onset_range[0]

    def options(args, split, store, *rest):
        return dataclasses.replace(
            original(args, split, store, *rest),
            n_episodes=3,
            episode_steps=steps,
            jobs=1,
            progress=False,
        )

    monkeypatch.setattr(cli, "_options", options)


def test_submit_without_a_secret_exits_4_and_says_what_it_skipped(
    short: None, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "store" / "runs.sqlite"
    code = cli.main(["submit", NEVER, "--name", "never", "--store", str(store), "--env", ENV])
    assert code == cli.EXIT_SKIPPED == 4
    err = capsys.readouterr().err
    assert f"skipped by design: {ENV}/test" in err and "exit code 4" in err
    assert SECRET_ENV in err and "--public-test" in err
    runs = Store(store).runs()
    assert [(r["split"], r["status"]) for r in runs] == [("dev", "ok")]
    # With --public-test every split runs: 0.
    assert (
        cli.main(
            [
                "submit",
                NEVER,
                "--name",
                "never",
                "--store",
                str(store),
                "--env",
                ENV,
                "--public-test",
            ]
        )
        == cli.EXIT_OK
    )


def test_a_failed_detector_exits_1_even_when_a_split_was_skipped(
    short: None, tmp_path: Path
) -> None:
    detector = tmp_path / "failing.py"
    detector.write_text(FAILING)
    store = tmp_path / "store" / "runs.sqlite"
    code = cli.main(
        ["submit", f"{detector}:factory", "--name", "failing", "--store", str(store), "--env", ENV]
    )
    assert code == cli.EXIT_FAILED == 1
    assert [r["status"] for r in Store(store).runs()] == ["failed"]


def test_references_without_a_secret_exit_4_and_with_public_test_0(
    short: None, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """``scripts/bootstrap.py main`` runs ``references --public-test``: it must exit 0."""
    monkeypatch.setattr(
        cli,
        "references_for",
        lambda env_id, privileged=False: [
            Reference("never-alarm", NEVER, source="a test stand-in")
        ],
    )
    store = tmp_path / "store" / "runs.sqlite"
    assert cli.main(["references", "--store", str(store), "--env", ENV]) == cli.EXIT_SKIPPED
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("note: every run made")
    assert (
        cli.main(["references", "--store", str(store), "--env", ENV, "--public-test"])
        == cli.EXIT_OK
    )


def test_the_exit_codes_are_documented_in_the_help_and_the_readme() -> None:
    readme = (Path(__file__).resolve().parent.parent / "leaderboard" / "README.md").read_text()
    for command in ("submit", "references", "ceiling", "evaluate"):
        parser = cli.build_parser()._subparsers._group_actions[0].choices[command]
        assert parser.epilog == cli.EXIT_CODES_HELP
    assert "4 (submit, references, ceiling)" in cli.EXIT_CODES_HELP
    assert "| 4 | a split skipped by design" in readme


def test_ceiling_only_names_a_registered_privileged_reference(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``ceiling --only NAME`` runs one privileged row; a name that is not one is a bad request
    (exit 2) that names the registered ones, and nothing is run or written."""
    store = tmp_path / "store" / "runs.sqlite"
    code = cli.main(["ceiling", "--store", str(store), "--env", ENV, "--only", "ekf-glr"])
    assert code == cli.EXIT_BAD_REQUEST
    err = capsys.readouterr().err
    assert "--only ekf-glr: not a privileged reference of TwoTanks-Fault-v1" in err
    assert "mlp-ekf-glr-privileged, oracle-privileged" in err
    assert not store.exists()
