"""fdi_gym.benchmark.splits: nothing a detector could read is structure -- keyed class schedule,
keyed batch rows, one batch shape for every official split -- and the evaluator's records do not
depend on the rows."""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
from collections import Counter
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from fdi_gym.benchmark import splits
from fdi_gym.benchmark.splits import (
    CHUNK_EPISODES,
    SECRET_ENV,
    SECRET_FILE_ENV,
    SplitError,
    class_schedule,
    keyed_order,
    official_episodes,
    plan_split,
)
from leaderboard.evaluate import EvalOptions, evaluate, prepare
from leaderboard.sandbox import Limits

ENVS = list(fdi_gym.SPECS)
# The module, not the function leaderboard exports under the same name.
prepare_module = importlib.import_module("leaderboard.prepare")


@pytest.fixture(autouse=True)
def _no_secret(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(SECRET_ENV, raising=False)
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)


def _catalogue(env_id: str):
    return gym.make(env_id).unwrapped.catalogue


@pytest.mark.parametrize("env_id", ENVS)
@pytest.mark.parametrize("split", ["dev", "test"])
def test_classes_are_stratified_and_not_the_index_modulo(env_id: str, split: str) -> None:
    catalogue = _catalogue(env_id)
    plan = plan_split(env_id, catalogue, split, public_test=True)
    n_total = catalogue.n_classes + 1
    classes = [e.scenario.fault_class for e in plan.episodes]
    counts = Counter(classes)
    assert set(counts) == set(range(n_total))
    assert max(counts.values()) - min(counts.values()) <= 1
    assert len(classes) == official_episodes(env_id, split)
    # The index tells nothing: i mod (n + 1) hits the class about 1 / (n + 1) of the time.
    hits = sum(c == i % n_total for i, c in enumerate(classes))
    assert hits < 3 * len(classes) / n_total
    # Neither does the batch row: the class of row r is not r mod (n + 1) either.
    by_row = [classes[index] for index in plan.row_order]
    assert sum(c == r % n_total for r, c in enumerate(by_row)) < 3 * len(classes) / n_total


def test_the_schedule_and_rows_depend_on_the_key(monkeypatch: pytest.MonkeyPatch) -> None:
    env_id = ENVS[0]
    catalogue = _catalogue(env_id)
    public = plan_split(env_id, catalogue, "test", public_test=True)
    monkeypatch.setenv(SECRET_ENV, "one secret")
    first = plan_split(env_id, catalogue, "test")
    monkeypatch.setenv(SECRET_ENV, "another secret")
    second = plan_split(env_id, catalogue, "test")
    schedules = [[e.scenario.fault_class for e in p.episodes] for p in (public, first, second)]
    assert schedules[0] != schedules[1] != schedules[2] != schedules[0]
    assert public.row_order != first.row_order != second.row_order
    # ... and nothing else: the same key gives the same plan.
    assert plan_split(env_id, catalogue, "test") == second


def test_keyed_helpers() -> None:
    order = keyed_order(b"k", "prefix", 50)
    assert sorted(order) == list(range(50)) and order != list(range(50))
    assert keyed_order(b"k", "prefix", 50) == order
    assert keyed_order(b"other", "prefix", 50) != order
    schedule = class_schedule(b"k", "prefix", 4, 23)  # 23 = 4 x 5 + 3
    assert sorted(Counter(schedule).values()) == [4, 4, 5, 5, 5]


def test_dev_seeds_are_the_published_derivation() -> None:
    env_id = ENVS[0]
    plan = plan_split(env_id, _catalogue(env_id), "dev")
    for episode in plan.episodes[:5]:
        digest = hashlib.sha256(f"fdi-gym/dev/{env_id}/{episode.index}".encode()).digest()
        assert episode.seed == int.from_bytes(digest[:8], "little") >> 1
    assert [e.index for e in plan.episodes] == list(range(len(plan.episodes)))


@pytest.mark.parametrize("env_id", ENVS)
def test_every_official_batch_has_the_same_shape(env_id: str) -> None:
    """A detector cannot tell dev from test, or one chunk from another, by its batch."""
    for split in ("dev", "test"):
        assert official_episodes(env_id, split) % CHUNK_EPISODES == 0
        prepared = prepare(
            "baselines.reference.trivial:never_alarm",
            env_id,
            EvalOptions(split=split, public_test=True),
        )
        assert prepared.plan.official
        assert [len(t.episodes) for t in prepared.tasks] == [CHUNK_EPISODES] * (
            official_episodes(env_id, split) // CHUNK_EPISODES
        )
        # Rows follow the plan's keyed order, every episode exactly once.
        rows = [index for task in prepared.tasks for index, _, _ in task.episodes]
        assert rows == list(prepared.plan.row_order)


def test_bad_split_requests() -> None:
    catalogue = _catalogue(ENVS[0])
    with pytest.raises(SplitError, match=r"unknown split 'train'"):
        plan_split(ENVS[0], catalogue, "train")
    with pytest.raises(SplitError, match=r"unknown suite 'all'; allowed: drawn, named, paper"):
        plan_split(ENVS[0], catalogue, "dev", suite="all")
    with pytest.raises(SplitError, match=r"n_episodes must be an int >= 1, got 0"):
        plan_split(ENVS[0], catalogue, "dev", n_episodes=0)


def test_secret_file_inside_the_repository_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    inside = Path(splits.__file__).resolve().parents[2] / "secret.txt"
    monkeypatch.setenv(SECRET_FILE_ENV, str(inside))
    with pytest.raises(SplitError, match="inside the repository"):
        plan_split(ENVS[0], _catalogue(ENVS[0]), "test")


ROW_DEPENDENT = '''
import numpy as np

def factory(env_id, observation_space, action_space):
    n = int(action_space.n)

    class EchoRow:
        """A function of the observation only (legal): class from the first level reading."""

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            code = np.floor(observation[:, 0] * 1000.0) + 7 * observation[:, 2:].sum(axis=1)
            return (code.astype(np.int64) % n), state

    return EchoRow()
'''


def test_records_and_scores_do_not_depend_on_the_row_order(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "echo.py"
    path.write_text(ROW_DEPENDENT)
    options = EvalOptions(
        n_episodes=6,
        episode_steps=900,
        jobs=1,
        chunk_episodes=3,
        progress=False,
        limits=Limits(step_timeout_s=10, load_timeout_s=60),
    )
    keyed = evaluate(f"{path}:factory", ENVS[0], options)
    original = prepare_module.plan_split

    def reversed_rows(*args, **kwargs):
        plan = original(*args, **kwargs)
        return dataclasses.replace(plan, row_order=tuple(reversed(plan.row_order)))

    monkeypatch.setattr(prepare_module, "plan_split", reversed_rows)
    other = evaluate(f"{path}:factory", ENVS[0], options)
    assert keyed["status"] == other["status"] == "ok"
    assert [e["index"] for e in keyed["episodes"]] == list(range(6))
    assert keyed["episodes"] == other["episodes"]
    assert keyed["aggregate"] == other["aggregate"]
    assert any(e["first_alarm_step"] is not None for e in keyed["episodes"])
    assert np.unique([e["fault_class"] for e in keyed["episodes"]]).size > 1
