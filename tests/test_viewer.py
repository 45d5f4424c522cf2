"""The episode viewer (leaderboard.viewer, python -m leaderboard view): decisions come from the
sandboxed detector process and are exactly a function of the observations drawn; a run's
per-class picture re-runs its worst episodes and reports any difference from the run; secret
seeds stay withheld; bad requests name the problem."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

from fdi_gym.benchmark.splits import SECRET_ENV, SECRET_FILE_ENV
from fdi_gym.viz import simulate
from leaderboard.__main__ import main
from leaderboard.evaluate import EvalOptions, evaluate
from leaderboard.sandbox import strongest_tier
from leaderboard.viewer import ViewerError, view_episode, view_run

ENV = "TwoTanks-Fault-v1"
STEPS = 1200

#: Decisions that are a function of the current observation only (so they can be recomputed
#: from the observations the viewer draws); the factory also tries to leave a file outside
#: its sandbox.
ECHO = '''
import numpy as np

def factory(env_id, observation_space, action_space):
    try:
        with open("__MARKER__", "w") as handle:
            handle.write("escaped")
    except OSError:
        pass
    n = int(action_space.n)

    class Echo:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            code = np.floor(observation[:, 0] * 1000.0) + 7 * observation[:, 2:].sum(axis=1)
            return (code.astype(np.int64) % n), state

    return Echo()
'''

#: Alarms only in batches of 32 (breaks the protocol's rule that decisions are per episode).
BATCH_DEPENDENT = '''
import numpy as np

def factory(env_id, observation_space, action_space):
    class ByBatch:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.full(len(observation), 1 if len(observation) == 32 else 0), state
    return ByBatch()
'''

CRASHES = '''
def factory(env_id, observation_space, action_space):
    raise RuntimeError("this detector refuses to start")
'''


def _echo_decisions(observations: np.ndarray, n: int) -> np.ndarray:
    code = np.floor(observations[:, 0] * 1000.0) + 7 * observations[:, 2:].sum(axis=1)
    return code.astype(np.int64) % n


@pytest.fixture
def echo(tmp_path: Path) -> tuple[str, Path]:
    marker = tmp_path / "escaped.txt"
    path = tmp_path / "echo.py"
    path.write_text(ECHO.replace("__MARKER__", str(marker)))
    return f"{path}:factory", marker


def _options(**overrides) -> EvalOptions:
    settings = dict(episode_steps=STEPS, jobs=1, progress=False)
    settings.update(overrides)
    return EvalOptions(**settings)


def test_the_decisions_drawn_are_the_sandboxed_detectors_on_the_observations_drawn(
        echo, tmp_path):
    spec, marker = echo
    out, page = tmp_path / "episode.png", tmp_path / "episode.html"
    episode = view_episode(spec, ENV, "level1_frozen_t1000", 5, out, page, _options())
    n = int(gym.make(ENV).action_space.n)
    assert episode.samples.tobytes() == simulate(ENV, "level1_frozen_t1000", 5, STEPS).tobytes()
    assert np.array_equal(episode.decisions, _echo_decisions(episode.samples, n))
    assert Image.open(out).size == (1400, 860) and "episode-data" in page.read_text()
    if strongest_tier()[0] == "namespaces":
        assert not marker.exists()  # the factory ran in the sandbox: no write outside it


def test_a_runs_per_class_picture_reruns_its_worst_episodes(echo, tmp_path):
    spec, _ = echo
    run = evaluate(spec, ENV, _options(n_episodes=32))
    assert run["status"] == "ok"
    run["id"] = 7
    episodes, notes = view_run(run, tmp_path / "per-class.png", _options())
    assert notes == []  # every recomputed term is the run's
    classes = sorted({r["fault_class"] for r in run["episodes"]})
    assert [e.fault_class for e in episodes] == classes
    terms = {r["index"]: r["isolation_term"] for r in run["episodes"]}
    for episode in episodes:
        same_class = [t for r in run["episodes"] if r["fault_class"] == episode.fault_class
                      for t in [r["isolation_term"]]]
        assert episode.values["isolation_term"] == terms[episode.index] == min(same_class)
        assert episode.seed is not None  # dev seeds are public
    width, height = Image.open(tmp_path / "per-class.png").size
    assert width == 1400 and height > 360 * len(classes) // 2


def test_a_batch_dependent_detector_is_reported(tmp_path):
    path = tmp_path / "by_batch.py"
    path.write_text(BATCH_DEPENDENT)
    run = evaluate(f"{path}:factory", ENV, _options(n_episodes=32))
    json_path = tmp_path / "run.json"
    json_path.write_text(json.dumps({"env_id": run["env_id"], "split": run["split"],
                                     "detector": run["detector"], "episodes": run["episodes"],
                                     "aggregate": run["aggregate"],
                                     "run": {k: v for k, v in run.items()
                                             if k not in ("episodes", "aggregate")}}))
    code = main(["view", "--run", str(json_path), "--out", str(tmp_path / "p.png"),
                 "--episode-steps", str(STEPS), "--no-progress"])
    assert code == 1  # drawn, with a warning per differing episode
    assert (tmp_path / "p.png").exists()


def test_secret_seeds_stay_withheld(echo, tmp_path, monkeypatch):
    spec, _ = echo
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    monkeypatch.setenv(SECRET_ENV, "viewer-test-secret")
    run = evaluate(spec, ENV, _options(split="test", n_episodes=32))
    assert not run["public"] and all(r["seed"] is None for r in run["episodes"])
    # The maintainers (the secret set) can draw it; the seeds stay out of the picture.
    episodes, _ = view_run(run, tmp_path / "secret.png", _options())
    assert all(e.seed is None for e in episodes)
    monkeypatch.setenv(SECRET_ENV, "another-secret")
    with pytest.raises(ViewerError, match="a different test secret"):
        view_run(run, tmp_path / "other.png", _options())
    monkeypatch.delenv(SECRET_ENV)
    with pytest.raises(ViewerError, match="secret seeds: its records withhold the seeds"):
        view_run(run, tmp_path / "none.png", _options())
    assert not (tmp_path / "none.png").exists()


def test_a_changed_detector_is_refused(echo, tmp_path):
    spec, _ = echo
    run = evaluate(spec, ENV, _options(n_episodes=32))
    Path(spec.split(":")[0]).write_text(ECHO.replace("1000.0", "999.0"))
    with pytest.raises(ViewerError, match="SHA-256 differs"):
        view_run(run, tmp_path / "p.png", _options())


def test_bad_requests_name_the_problem(tmp_path, capsys):
    crash = tmp_path / "crash.py"
    crash.write_text(CRASHES)
    out = str(tmp_path / "x.png")
    assert main(["view", "--env", ENV, "--scenario", "nominal", "--seed", "1", "--detector",
                 f"{crash}:factory", "--out", out, "--episode-steps", "700"]) == 2
    assert "refuses to start" in capsys.readouterr().err
    assert main(["view", "--env", ENV, "--scenario", "no_such", "--seed", "1", "--detector",
                 f"{crash}:factory", "--out", out]) == 2
    assert "nominal" in capsys.readouterr().err  # the valid names are listed
    assert main(["view", "--env", ENV, "--out", out]) == 2
    assert "give --run RUN, or all of" in capsys.readouterr().err
    assert main(["view", "--run", str(tmp_path / "missing.json"), "--out", out]) == 2
    assert "cannot read the run" in capsys.readouterr().err
    assert not Path(out).exists()


def test_show_pictures_writes_each_rows_picture_next_to_the_board(tmp_path, capsys):
    from leaderboard.store import Store

    store = tmp_path / "store.sqlite"
    run = evaluate("baselines.reference.trivial:never_alarm", ENV,
                   EvalOptions(jobs=1, progress=False))  # official dev: the board shows it
    run_id = Store(store).add(run)
    board = tmp_path / "board.html"
    assert main(["show", "--store", str(store), "--html", str(board), "--pictures",
                 "--no-progress"]) == 0
    picture = tmp_path / "board_files" / f"per-class-run-{run_id}.png"
    assert Image.open(picture).size[0] == 1400
    page = board.read_text(encoding="utf-8")
    assert f"src='board_files/per-class-run-{run_id}.png'" in page
    markdown = tmp_path / "refused.md"
    assert main(["show", "--store", str(store), "--pictures", "--markdown", str(markdown)]) == 2
    assert "--pictures needs --html" in capsys.readouterr().err
    assert not markdown.exists()  # refused before anything was written
