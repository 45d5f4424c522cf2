"""A model of your own from ``python -m baselines.sb3.train`` is a leaderboard submission as it
is (issue 20, point 4): its zip says which window its policy reads (``fdi_gym.json``, parsed as
JSON and checked field by field, never unpickled), and the sandboxed detector keeps that window
from the one sample per step it is sent -- train, evaluate and submit through the real CLI."""

from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym  # noqa: F401 - registers the envs
from fdi_gym.detectors.sb3_safe import (
    MAX_HISTORY,
    METADATA_MEMBER,
    UnsafeModelError,
    add_observation_metadata,
    load_sb3_detector,
    read_observation_metadata,
)
from fdi_gym.detectors.windowed import WindowedDetector
from leaderboard.evaluate import EvalOptions, prepare, run_chunk
from leaderboard.sandbox import Limits
from leaderboard.store import Store

pytestmark = pytest.mark.extras
sb3 = pytest.importorskip("stable_baselines3")

REPO = Path(__file__).resolve().parent.parent
ENV = "TwoTanks-Fault-v1"
HISTORY = 32  # train.py's default: the case the issue met, (256,) against the env's (8,)
#: A tiny budget; every other setting is train.py's default (history, out dir, features).
TRAIN = [
    "--algo",
    "ppo",
    "--env-id",
    ENV,
    "--total-timesteps",
    "512",
    "--num-envs",
    "4",
    "--net-arch",
    "16",
    "16",
    "--n-steps",
    "64",
    "--batch-size",
    "64",
    "--n-epochs",
    "1",
    "--eval-every",
    "0",
    "--eval-episodes",
    "2",
    "--no-progress-bar",
]


def _python(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    """``python ARGS`` from ``cwd`` (not the checkout, as a user would) on this checkout."""
    environment = {
        k: v
        for k, v in os.environ.items()
        if k
        not in (
            "FDI_LEADERBOARD_STORE",
            "FDI_LEADERBOARD_SECRET",
            "FDI_LEADERBOARD_SECRET_FILE",
            "PYTHONSAFEPATH",
        )
    }
    environment["PYTHONPATH"] = str(REPO)
    return subprocess.run(
        [sys.executable, *args],
        cwd=cwd,
        text=True,
        capture_output=True,
        env=environment,
        timeout=900,
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``python -m baselines.sb3.train`` with its defaults but the budget, in a fresh folder."""
    work = tmp_path_factory.mktemp("user")
    result = _python(["-m", "baselines.sb3.train", *TRAIN], work)
    assert result.returncode == 0, result.stderr[-3000:]
    model = work / "runs" / "sb3" / "models" / "ppo_two_tanks.zip"  # the default --out-dir
    assert model.is_file(), sorted(str(p) for p in work.rglob("*"))
    assert (work / "runs" / "sb3" / "logs" / "ppo_two_tanks.json").is_file()
    return model


def test_the_trained_zip_says_its_window(trained: Path) -> None:
    metadata = read_observation_metadata(trained.read_bytes())
    assert metadata == {
        "format": "fdi-gym/sb3-observation",
        "version": 1,
        "history": HISTORY,
        "env_id": ENV,
    }
    # SB3's own loader ignores the member: the zip is still an ordinary SB3 model.
    assert sb3.PPO.load(trained, device="cpu").observation_space.shape == (HISTORY * 8,)


def test_the_sandboxed_detector_decides_what_sb3_decides_on_the_envs_window(trained: Path) -> None:
    """The decisions the evaluator receives from the sandboxed process equal SB3's own
    ``PPO.load(zip).predict`` on ``gym.make(ENV, history=32)``'s observations, step for step."""
    steps = 700
    prepared = prepare(
        str(trained),
        ENV,
        EvalOptions(
            n_episodes=3,
            episode_steps=steps,
            jobs=1,
            progress=False,
            limits=Limits(step_timeout_s=10, load_timeout_s=120),
        ),
    )
    (task,) = prepared.tasks
    result = run_chunk(task)
    assert result.error is None, result
    model = sb3.PPO.load(trained, device="cpu")
    env = gym.make(ENV, history=HISTORY)
    expected = np.zeros_like(result.actions)
    for row, (_, seed, scenario) in enumerate(task.episodes):
        observation, _ = env.reset(seed=seed, options={"scenario": scenario})
        for step in range(steps):
            expected[row, step] = model.predict(observation, deterministic=True)[0]
            observation, *_ = env.step(int(expected[row, step]))
    np.testing.assert_array_equal(result.actions, expected)


def test_train_evaluate_submit_through_the_cli(trained: Path, tmp_path: Path) -> None:
    run_json = tmp_path / "run.json"
    result = _python(
        [
            "-m",
            "leaderboard",
            "evaluate",
            str(trained),
            "--env",
            ENV,
            "--episodes",
            "2",
            "--episode-steps",
            "700",
            "--json",
            str(run_json),
            "--no-progress",
        ],
        tmp_path,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    run = json.loads(run_json.read_text())["run"]
    assert run["status"] == "ok" and run["submission_kind"] == "sb3"
    assert run["isolation_tier"] != "privileged"
    store = tmp_path / "store" / "runs.sqlite"
    result = _python(
        [
            "-m",
            "leaderboard",
            "submit",
            str(trained),
            "--name",
            "my-ppo",
            "--env",
            ENV,
            "--store",
            str(store),
            "--no-progress",
        ],
        tmp_path,
    )
    # No test secret here: the dev split is recorded, the test split skipped by design (4).
    assert result.returncode == 4, result.stderr[-3000:]
    (recorded,) = Store(store).runs()
    assert (recorded["name"], recorded["split"], recorded["status"], recorded["official"]) == (
        "my-ppo",
        "dev",
        "ok",
        True,
    )


def _with_member(blob: bytes, content: bytes) -> bytes:
    buffer = io.BytesIO(blob)
    with zipfile.ZipFile(buffer, "a") as archive:
        archive.writestr(METADATA_MEMBER, content)
    return buffer.getvalue()


@pytest.fixture(scope="module")
def plain(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """An SB3 PPO saved by SB3 alone on ``history=4`` windows (no metadata member)."""
    env = gym.make(ENV, history=4)
    model = sb3.PPO(
        "MlpPolicy",
        env,
        n_steps=32,
        batch_size=32,
        n_epochs=1,
        seed=0,
        policy_kwargs={"net_arch": [8]},
    )
    path = tmp_path_factory.mktemp("plain") / "plain.zip"
    model.save(path)
    return path.read_bytes()


@pytest.mark.parametrize(
    ("content", "complaint"),
    [
        (b"{not json", "is not JSON"),
        (b"\xff\xfe", "is not JSON"),
        (b"[1, 2]", "must be a JSON object"),
        (
            b'{"format": "fdi-gym/sb3-observation", "version": 1, "history": 4, "code": "x"}',
            "unknown fields ['code']",
        ),
        (b'{"format": "other", "version": 1, "history": 4}', "'format' must be"),
        (b'{"format": "fdi-gym/sb3-observation", "version": 2, "history": 4}', "'version' must"),
        (b'{"format": "fdi-gym/sb3-observation", "version": 1, "history": true}', "'history'"),
        (b'{"format": "fdi-gym/sb3-observation", "version": 1, "history": 4.0}', "'history'"),
        (b'{"format": "fdi-gym/sb3-observation", "version": 1, "history": 0}', "'history'"),
        (
            json.dumps(
                {"format": "fdi-gym/sb3-observation", "version": 1, "history": MAX_HISTORY + 1}
            ).encode(),
            "'history'",
        ),
        (
            b'{"format": "fdi-gym/sb3-observation", "version": 1, "history": 4, "env_id": "a b"}',
            "'env_id'",
        ),
        (b"[" * 100000, "bytes, over"),
        (b'{"history": ' + b"9" * 6000 + b"}", "is not JSON"),  # past Python's int-digit limit
        (b"[" * 30000 + b"]" * 30000, "is not JSON"),  # nesting deeper than the parser's stack
    ],
)
def test_a_bad_metadata_member_is_refused_naming_the_field(
    plain: bytes, content: bytes, complaint: str
) -> None:
    env = gym.make(ENV)
    with pytest.raises(UnsafeModelError) as error:
        load_sb3_detector(_with_member(plain, content), env.observation_space, env.action_space)
    assert complaint in str(error.value) and METADATA_MEMBER in str(error.value)


def test_metadata_that_does_not_fit_the_weights_is_refused(plain: bytes) -> None:
    env = gym.make(ENV)
    wrong = _with_member(
        plain,
        b'{"format": "fdi-gym/sb3-observation", "version": 1, "history": 5, "env_id": "Other-v0"}',
    )
    with pytest.raises(
        UnsafeModelError,
        match=r"shape \(32,\); this env gives \(40,\).*"
        r"window of 5 samples.*trained on Other-v0",
    ):
        load_sb3_detector(wrong, env.observation_space, env.action_space)


def test_a_window_zip_without_metadata_says_how_to_add_it(plain: bytes, tmp_path: Path) -> None:
    env = gym.make(ENV)
    with pytest.raises(
        UnsafeModelError,
        match=r"\(32,\); this env gives \(8,\); if it was "
        r"trained on windows of 4 samples.*"
        r"add_observation_metadata\(path, history=4\)",
    ):
        load_sb3_detector(plain, env.observation_space, env.action_space)
    path = tmp_path / "mine.zip"
    path.write_bytes(plain)
    add_observation_metadata(path, history=4, env_id=ENV)
    detector = load_sb3_detector(path.read_bytes(), env.observation_space, env.action_space)
    assert isinstance(detector, WindowedDetector) and detector.history == 4
    with pytest.raises(ValueError, match="already has"):
        add_observation_metadata(path, history=4)
