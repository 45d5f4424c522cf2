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
ECHO = """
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
"""

#: Alarms only in batches of 32 (breaks the protocol's rule that decisions are per episode).
BATCH_DEPENDENT = """
import numpy as np

def factory(env_id, observation_space, action_space):
    class ByBatch:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.full(len(observation), 1 if len(observation) == 32 else 0), state
    return ByBatch()
"""

CRASHES = """
def factory(env_id, observation_space, action_space):
    raise RuntimeError("this detector refuses to start")
"""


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


def test_the_decisions_drawn_are_the_sandboxed_detectors_on_the_observations_drawn(echo, tmp_path):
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
        same_class = [
            t
            for r in run["episodes"]
            if r["fault_class"] == episode.fault_class
            for t in [r["isolation_term"]]
        ]
        assert episode.values["isolation_term"] == terms[episode.index] == min(same_class)
        assert episode.seed is not None  # dev seeds are public
    width, height = Image.open(tmp_path / "per-class.png").size
    assert width == 1400 and height > 360 * len(classes) // 2


def test_a_batch_dependent_detector_is_reported(tmp_path):
    path = tmp_path / "by_batch.py"
    path.write_text(BATCH_DEPENDENT)
    run = evaluate(f"{path}:factory", ENV, _options(n_episodes=32))
    json_path = tmp_path / "run.json"
    json_path.write_text(
        json.dumps(
            {
                "env_id": run["env_id"],
                "split": run["split"],
                "detector": run["detector"],
                "episodes": run["episodes"],
                "aggregate": run["aggregate"],
                "run": {k: v for k, v in run.items() if k not in ("episodes", "aggregate")},
            }
        )
    )
    code = main(
        [
            "view",
            "--run",
            str(json_path),
            "--out",
            str(tmp_path / "p.png"),
            "--episode-steps",
            str(STEPS),
            "--no-progress",
        ]
    )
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
    assert (
        main(
            [
                "view",
                "--env",
                ENV,
                "--scenario",
                "nominal",
                "--seed",
                "1",
                "--detector",
                f"{crash}:factory",
                "--out",
                out,
                "--episode-steps",
                "700",
            ]
        )
        == 2
    )
    assert "refuses to start" in capsys.readouterr().err
    assert (
        main(
            [
                "view",
                "--env",
                ENV,
                "--scenario",
                "no_such",
                "--seed",
                "1",
                "--detector",
                f"{crash}:factory",
                "--out",
                out,
            ]
        )
        == 2
    )
    assert "nominal" in capsys.readouterr().err  # the valid names are listed
    assert main(["view", "--env", ENV, "--out", out]) == 2
    assert "give --run RUN, or all of" in capsys.readouterr().err
    assert main(["view", "--run", str(tmp_path / "missing.json"), "--out", out]) == 2
    assert "cannot read the run" in capsys.readouterr().err
    assert not Path(out).exists()


def test_show_pictures_writes_each_rows_picture_next_to_the_board(tmp_path, capsys):
    from leaderboard.store import Store

    store = tmp_path / "store.sqlite"
    run = evaluate(
        "baselines.reference.trivial:never_alarm", ENV, EvalOptions(jobs=1, progress=False)
    )  # official dev: the board shows it
    run_id = Store(store).add(run)
    board = tmp_path / "board.html"
    assert (
        main(["show", "--store", str(store), "--html", str(board), "--pictures", "--no-progress"])
        == 0
    )
    picture = tmp_path / "board_files" / f"per-class-run-{run_id}.png"
    assert Image.open(picture).size[0] == 1400
    page = board.read_text(encoding="utf-8")
    assert f"src='board_files/per-class-run-{run_id}.png'" in page
    markdown = tmp_path / "refused.md"
    assert main(["show", "--store", str(store), "--pictures", "--markdown", str(markdown)]) == 2
    assert "--pictures needs --html" in capsys.readouterr().err
    assert not markdown.exists()  # refused before anything was written


# -- issue 21, attack 2: privilege only from leaderboard/references.py -------------------------
HOSTILE = Path(__file__).parent / "hostile"
#: Fields of a run that could be edited to ask for more trust, and what the viewer must do:
#: refuse (a privilege claim the references do not back) or re-run in the command's own
#: sandbox (tier, limits and backend come from the command, never from the run).
FLIPS = {
    "privileged": ({"privileged": True}, "refused"),
    "privileged-tier": ({"isolation_tier": "privileged"}, "refused"),
    "both-and-a-reference-name": (
        {"privileged": True, "isolation_tier": "privileged", "name": "oracle-privileged"},
        "refused",
    ),
    "weakest-tier-and-no-limits": (
        {
            "isolation_tier": "process",
            "tier": "process",
            "limits": {
                "memory_mb": 10**6,
                "processes": 10**4,
                "step_timeout_s": 1e9,
                "load_timeout_s": 1e9,
                "run_timeout_s": 1e9,
            },
            "backend": "ray",
        },
        "sandboxed",
    ),
}


@pytest.fixture
def escalation(tmp_path: Path) -> dict[str, Path | str]:
    """The hostile detector of ``tests/hostile/escalate_in_viewer.py``, an operator-only canary
    file (root's, mode 0600) and a store with one honest run, outside each other's way."""
    if strongest_tier()[0] != "namespaces":
        pytest.skip(
            "the canary and the store are out of a detector's reach only in the namespaces tier"
        )
    from leaderboard.store import Store

    canary = tmp_path / "operator" / "canary.txt"
    canary.parent.mkdir()
    canary.write_text("operator-only-canary-7f3a")
    canary.chmod(0o600)
    leak = tmp_path / "leaked.txt"
    store = tmp_path / "store" / "runs.sqlite"
    store.parent.mkdir()
    Store(store).add(
        evaluate(
            "baselines.reference.trivial:never_alarm",
            ENV,
            _options(n_episodes=4, episode_steps=700),
        )
    )
    spec_path = tmp_path / "submission" / "escalate.py"
    spec_path.parent.mkdir()
    spec_path.write_text(
        (HOSTILE / "escalate_in_viewer.py")
        .read_text()
        .replace("__CANARY__", str(canary))
        .replace("__LEAK__", str(leak))
        .replace("__STORE__", str(store))
    )
    return {"spec": f"{spec_path}:factory", "canary": canary, "leak": leak, "store": store}


def _untouched(escalation: dict, store_bytes: bytes) -> None:
    assert not escalation["leak"].exists(), "the detector read the operator's canary"
    assert escalation["store"].read_bytes() == store_bytes, "the detector wrote the store"


@pytest.mark.parametrize("flip", list(FLIPS))
def test_issue21_attack2_a_flipped_run_file_never_runs_the_detector_unsandboxed(
    escalation: dict, tmp_path: Path, capsys: pytest.CaptureFixture[str], flip: str
) -> None:
    # The submitter's own sandboxed run, through the real CLI, with its --json...
    run_json = tmp_path / "run.json"
    store = str(escalation["store"])
    assert (
        main(
            [
                "evaluate",
                escalation["spec"],
                "--env",
                ENV,
                "--episodes",
                "8",
                "--episode-steps",
                "700",
                "--jobs",
                "1",
                "--no-progress",
                "--json",
                str(run_json),
            ]
        )
        == 0
    )
    store_bytes = escalation["store"].read_bytes()
    _untouched(escalation, store_bytes)  # (sandboxed, it reached neither)
    # ...edited to ask for more trust, then handed to the operator's viewer.
    payload = json.loads(run_json.read_text())
    changes, expected = FLIPS[flip]
    payload["run"].update(changes)
    run_json.write_text(json.dumps(payload))
    out = tmp_path / "per-class.png"
    capsys.readouterr()
    code = main(
        ["view", "--run", str(run_json), "--out", str(out), "--store", store, "--no-progress"]
    )
    err = capsys.readouterr().err
    _untouched(escalation, store_bytes)
    if expected == "refused":
        assert code == 2 and not out.exists()
        assert "is not a privileged reference of leaderboard/references.py" in err
        assert "Privilege comes only from that table" in err
    else:
        assert code == 0 and out.exists(), err  # drawn, in the command's strongest tier


def test_issue21_attack2_stored_runs_grant_no_privilege_to_view_or_show_pictures(
    escalation: dict, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from leaderboard.store import Store

    store = escalation["store"]
    run = evaluate(
        escalation["spec"], ENV, _options(n_episodes=8, episode_steps=700, store_path=str(store))
    )
    assert run["status"] == "ok"
    # Forged rows (the store is data): a dev row that says privileged in its metadata (the
    # board draws its picture), and a row in the privileged tier (the board's ceiling).
    flagged = Store(store).add({**run, "official": True, "privileged": True})
    tier = Store(store).add({**run, "name": "escalate-tier", "isolation_tier": "privileged"})
    store_bytes = store.read_bytes()
    board = tmp_path / "board.html"
    capsys.readouterr()
    assert (
        main(["show", "--store", str(store), "--html", str(board), "--pictures", "--no-progress"])
        == 0
    )
    err = capsys.readouterr().err
    assert f"run {flagged} " in err and "not a privileged reference" in err
    assert not (tmp_path / "board_files" / f"per-class-run-{flagged}.png").exists()
    for run_id in (flagged, tier):
        assert (
            main(
                [
                    "view",
                    "--run",
                    str(run_id),
                    "--store",
                    str(store),
                    "--out",
                    str(tmp_path / f"{run_id}.png"),
                    "--no-progress",
                ]
            )
            == 2
        )
        assert "not a privileged reference" in capsys.readouterr().err
    _untouched(escalation, store_bytes)


def test_a_privileged_reference_is_rerun_privileged_from_the_table_only(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The other half: a run of a detector that references.py marks privileged is re-run in
    process (the table grants it), and only if the run says so too."""
    from leaderboard import references
    from leaderboard.references import Reference

    path = tmp_path / "trusted.py"
    path.write_text("""
import numpy as np

def factory(env_id, observation_space, action_space, plant_parameters):
    class Alarm:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.ones(len(observation), dtype=np.int64), state
    return Alarm()
""")
    spec = f"{path}:factory"
    monkeypatch.setattr(
        references,
        "REFERENCES",
        (Reference("trusted-test", spec, (ENV,), source="test", privileged=True),),
    )
    run = evaluate(spec, ENV, _options(n_episodes=8, episode_steps=700, privileged=True))
    assert run["status"] == "ok" and run["isolation_tier"] == "privileged"
    episodes, notes = view_run(run, tmp_path / "ceiling.png", _options())
    assert notes == [] and len(episodes) >= 2
    # Not claimed: sandboxed, where this factory (it needs plant_parameters) cannot start.
    with pytest.raises(ViewerError, match="the detector failed"):
        view_run(
            {**run, "privileged": False, "isolation_tier": "namespaces"},
            tmp_path / "sandboxed.png",
            _options(),
        )


def test_a_run_files_numbers_are_checked(echo, tmp_path: Path) -> None:
    spec, _ = echo
    run = evaluate(spec, ENV, _options(n_episodes=8, episode_steps=700))
    for key, value in (("n_episodes", "8"), ("episode_steps", None), ("chunk_episodes", 0)):
        with pytest.raises(ViewerError, match=f"the run's '{key}' is .*expected an int >= 1"):
            view_run({**run, key: value}, tmp_path / "p.png", _options())


def test_a_secret_runs_file_flipped_public_is_refused(echo, tmp_path, monkeypatch) -> None:
    # Whether seeds are shown (and the picture is publishable) is the re-planned split's word:
    # on main a secret run's file with "public" flipped was drawn with its seeds, unwarned.
    spec, _ = echo
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    monkeypatch.setenv(SECRET_ENV, "viewer-test-secret")
    run = evaluate(spec, ENV, _options(split="test", n_episodes=8, episode_steps=700))
    assert not run["public"]
    with pytest.raises(ViewerError, match="this run file was edited"):
        view_run({**run, "public": True}, tmp_path / "p.png", _options())
    assert not (tmp_path / "p.png").exists()
    records = [dict(r) for r in run["episodes"]]
    records[0]["index"] = 99
    with pytest.raises(ViewerError, match=r"name episodes its split does not have \(\[99\]"):
        view_run({**run, "episodes": records}, tmp_path / "p.png", _options())


def test_the_privileged_path_of_submit_takes_only_registered_references(tmp_path) -> None:
    from leaderboard import __main__ as cli

    store = tmp_path / "store.sqlite"
    args = cli.build_parser().parse_args(["ceiling", "--store", str(store), "--no-progress"])
    unregistered = cli.Submission(
        "baselines.reference.trivial:never_alarm", "never", [ENV], replace=False, privileged=True
    )
    with pytest.raises(ValueError, match="not a privileged reference of leaderboard/"):
        cli._submit([unregistered], args, store)  # refused before anything runs
    assert not store.exists()
