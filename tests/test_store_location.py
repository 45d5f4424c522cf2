"""The store-location trap (issue 20, point 6): a store's whole folder is hidden from
detectors, so a store next to the detector or the checkout refuses every evaluation. The
refusal names the folder and says what to do; the docs' examples never fall into it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import fdi_gym  # noqa: F401 - registers the envs
from leaderboard.evaluate import resolve_submission
from leaderboard.specs import SpecError

REPO = Path(__file__).resolve().parent.parent
ENV = "TwoTanks-Fault-v1"
DETECTOR = """import numpy as np

class Never:
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return np.zeros(len(observation), dtype=np.int64), state

def factory(env_id, observation_space, action_space):
    return Never()
"""
ADVICE = "put the store in a folder of its own, e.g. ~/.local/share/fdi-gym/"


def _leaderboard(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    """``python -m leaderboard ARGS`` run from ``cwd`` with this checkout's code."""
    environment = {
        k: v for k, v in os.environ.items() if k not in ("FDI_LEADERBOARD_STORE", "PYTHONSAFEPATH")
    }
    environment.update(env, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-m", "leaderboard", *args],
        cwd=cwd,
        text=True,
        capture_output=True,
        env=environment,
        timeout=300,
    )


def test_a_store_from_the_environment_next_to_the_checkout_says_what_to_do(tmp_path: Path) -> None:
    """``FDI_LEADERBOARD_STORE=/tmp/x/store.sqlite`` and the checkout in ``/tmp/x/clone``."""
    clone = tmp_path / "x" / "clone"
    clone.mkdir(parents=True)
    (clone / "det.py").write_text(DETECTOR)
    store = tmp_path / "x" / "store.sqlite"
    result = _leaderboard(
        ["evaluate", "det.py:factory", "--env", ENV, "--episodes", "1", "--episode-steps", "700"],
        clone,
        FDI_LEADERBOARD_STORE=str(store),
    )
    assert result.returncode == 2, result.stderr
    message = " ".join(result.stderr.split())
    assert f"it is in {tmp_path / 'x'}, the folder of the run store {store}" in message
    assert "($FDI_LEADERBOARD_STORE)" in message and ADVICE in message
    assert "FDI_LEADERBOARD_STORE=NEW_FOLDER/runs.sqlite" in message
    assert not store.exists()  # refused before anything was written


def test_the_reference_modules_in_the_stores_folder_get_the_advice() -> None:
    """``--store S`` run from the checkout (what the docs used to show): the store's folder is
    the checkout, which holds the reference modules."""
    with pytest.raises(SpecError) as error:
        resolve_submission("baselines.reference.trivial:never_alarm", REPO / "S")
    message = str(error.value)
    assert f"it is in {REPO}, the folder of the run store {REPO / 'S'} (--store)" in message
    assert ADVICE in message and "--store NEW_FOLDER/runs.sqlite" in message


def test_a_bare_store_name_in_the_detectors_folder_is_refused_with_the_advice(
    tmp_path: Path,
) -> None:
    """``--store runs.sqlite`` in the detector's folder is refused, not silently moved: the
    store's folder is hidden whole (its journal appears there during a run), and putting the
    file elsewhere than where it was named would surprise ``show --store runs.sqlite``."""
    (tmp_path / "det.py").write_text(DETECTOR)
    result = _leaderboard(
        [
            "evaluate",
            "det.py:factory",
            "--env",
            ENV,
            "--episodes",
            "1",
            "--episode-steps",
            "700",
            "--store",
            "runs.sqlite",
        ],
        tmp_path,
    )
    assert result.returncode == 2, result.stderr
    message = " ".join(result.stderr.split())
    assert "detector file 'det.py' lies in a location hidden from detectors" in message
    assert "the folder of the run store runs.sqlite (--store)" in message and ADVICE in message
    assert not (tmp_path / "runs.sqlite").exists()
    # The advice works: the same command with the store in a folder of its own runs.
    result = _leaderboard(
        [
            "evaluate",
            "det.py:factory",
            "--env",
            ENV,
            "--episodes",
            "1",
            "--episode-steps",
            "700",
            "--store",
            "store/runs.sqlite",
            "--tier",
            "process",
            "--no-progress",
        ],
        tmp_path,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "store" / "runs.sqlite").exists()


#: ``--store VALUE`` placeholders of the docs that name an existing store to read.
PLACEHOLDERS = {"PATH", "STORE", "STORE.sqlite"}


def test_the_docs_store_examples_keep_the_store_in_a_folder_of_its_own() -> None:
    pages = [
        REPO / "README.md",
        REPO / "leaderboard" / "README.md",
        REPO / "benchmarks" / "README.md",
        *sorted((REPO / "docs").glob("*.md")),
    ]
    bare = []
    for page in pages:
        for value in re.findall(r'--store[ =]+("[^"]*"|[^\s`|\]]+)', page.read_text()):
            if value not in PLACEHOLDERS and "/" not in value:
                bare.append(f"{page.relative_to(REPO)}: --store {value}")
    assert bare == []
