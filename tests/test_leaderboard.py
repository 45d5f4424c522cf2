"""Leaderboard: protocol, indices, splits, determinism, store and board (short, unofficial
episodes throughout; the hostile suite and the SB3 loader have their own files)."""

from __future__ import annotations

import csv
import hashlib
import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from baselines.reference.cusum import SUPPORTED_ENVS, cusum
from fdi_gym.benchmark.splits import (
    CHUNK_EPISODES,
    OFFICIAL_EPISODES,
    SECRET_ENV,
    SECRET_FILE_ENV,
    SplitError,
    official_episodes,
    plan_split,
)
from fdi_gym.envs.vector import FaultDetectionVectorEnv
from fdi_gym.simulation import BatchSimulation
from leaderboard import __main__ as cli
from leaderboard.board import render_html, render_markdown
from leaderboard.evaluate import (
    LIMIT_EPISODES,
    EvalOptions,
    EvaluationError,
    chunk_sizes,
    evaluate,
    next_observations,
    prepare,
    run_chunk,
    start_episodes,
    time_scale,
)
from leaderboard.sandbox import Limits
from leaderboard.specs import SpecError, resolve_spec
from leaderboard.store import Store

ENV = "TwoTanks-Fault-v1"
STEPS = 900  # zone [100, 899], onsets drawn in 600..899
FROM_STEP, CLASS = 750, 3
LIMITS = Limits(step_timeout_s=10.0, load_timeout_s=60.0, run_timeout_s=120.0)

FIXED_STEP_DETECTOR = f'''
import numpy as np

class FixedStep:
    """Alarm with class {CLASS} from step {FROM_STEP} of every episode on."""

    def __init__(self):
        self.step = None

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        if self.step is None:
            self.step = np.zeros(len(observation), dtype=np.int64)
        self.step[np.asarray(episode_start, dtype=bool)] = 0
        actions = np.where(self.step >= {FROM_STEP}, {CLASS}, 0).astype(np.int64)
        self.step += 1
        return actions, state

def factory(env_id, observation_space, action_space):
    return FixedStep()
'''

OBSERVATION_ECHO_DETECTOR = '''
import numpy as np

def factory(env_id, observation_space, action_space):
    n = int(action_space.n)

    class Echo:
        """Decisions that are a function of the current observation only."""

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            code = np.floor(observation[:, 0] * 1000.0) + 7 * observation[:, 2:].sum(axis=1)
            return (code.astype(np.int64) % n), state

    return Echo()
'''


def _options(**overrides) -> EvalOptions:
    settings = dict(n_episodes=4, episode_steps=700, jobs=1, limits=LIMITS, progress=False)
    settings.update(overrides)
    return EvalOptions(**settings)


@pytest.fixture()
def fixed_step(tmp_path: Path) -> str:
    path = tmp_path / "fixed_step.py"
    path.write_text(FIXED_STEP_DETECTOR)
    return f"{path}:factory"


def _expected_record(scenario) -> dict:
    """The indices of the fixed-step detector, computed by hand from the definitions."""
    t_on, t_hor, s = 100, STEPS - 1, FROM_STEP
    if scenario.fault_class == 0:
        return {
            "onset_step": None,
            "first_alarm_step": s,
            "detected": None,
            "r_fd": (t_hor - s + 1) / (t_hor - t_on + 1),
            "r_td": None,
            "t_dt": None,
            "first_alarm": None,
            "isolation_accuracy": None,
            "r_ti": None,
        }
    t0 = scenario.onset_step
    start = max(s, t0)
    r_td = (t_hor - start + 1) / (t_hor - t0 + 1)
    right = scenario.fault_class == CLASS
    return {
        "onset_step": t0,
        "first_alarm_step": s,
        "detected": True,
        "r_fd": max(0, t0 - s) / (t0 - t_on),
        "r_td": r_td,
        "t_dt": start - t0,
        "first_alarm": start - t0,
        "isolation_accuracy": r_td if right else 0.0,
        "r_ti": 1.0 if right else 0.0,
    }


def test_known_behaviour_detector_gives_hand_computed_indices(
    fixed_step: str, tmp_path: Path
) -> None:
    out_json, out_csv = tmp_path / "run.json", tmp_path / "run.csv"
    code = cli.main(
        [
            "evaluate",
            fixed_step,
            "--env",
            ENV,
            "--episodes",
            "16",
            "--episode-steps",
            str(STEPS),
            "--json",
            str(out_json),
            "--csv",
            str(out_csv),
            "--jobs",
            "1",
            "--no-progress",
        ]
    )
    assert code == 0
    payload = json.loads(out_json.read_text())
    assert {"env_id", "split", "detector", "episodes", "aggregate"} <= set(payload)
    assert payload["env_id"] == ENV and payload["split"] == "dev"
    env = gym.make(ENV).unwrapped
    plan = plan_split(ENV, _short_catalogue(env), "dev", n_episodes=16)
    assert [e["scenario"] for e in payload["episodes"]] == [e.scenario.name for e in plan.episodes]
    onsets = [e.scenario.onset_step for e in plan.episodes if e.scenario.fault_class]
    assert min(onsets) < FROM_STEP < max(onsets), "both cases (alarm before/after onset)"
    for record, episode in zip(payload["episodes"], plan.episodes, strict=True):
        assert record["index"] == episode.index
        assert record["fault_class"] == episode.scenario.fault_class
        expected = _expected_record(episode.scenario)
        for key, value in expected.items():
            assert (
                record[key] == pytest.approx(value, abs=1e-12)
                if isinstance(value, float)
                else record[key] == value
            ), (key, record, expected)
    with open(out_csv, newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 16
    assert [r["fault_class"] for r in rows] == [str(e["fault_class"]) for e in payload["episodes"]]
    nominal = next(r for r in rows if r["fault_class"] == "0")
    assert nominal["t_dt"] == "" and nominal["isolation_credit"] == ""  # undefined
    assert {"isolation_term", "false_alarms_per_1000_steps"} <= set(rows[0])
    # Scores from fdi_gym.metrics: only class 3 is isolated.
    per_class = payload["aggregate"]["per_class"]
    assert per_class["3"]["r_ti"] == 1.0 and per_class["4"]["r_ti"] == 0.0


def _short_catalogue(env):
    import dataclasses

    first, last = env.catalogue.onset_range
    return dataclasses.replace(env.catalogue, onset_range=(first, min(last, STEPS - 1)))


@pytest.mark.parametrize("detector", ["fixed_step", "echo"])
def test_parallel_run_equals_serial_run(detector: str, fixed_step: str, tmp_path: Path) -> None:
    if detector == "echo":
        path = tmp_path / "echo.py"
        path.write_text(OBSERVATION_ECHO_DETECTOR)
        spec = f"{path}:factory"
    else:
        spec = fixed_step
    options = dict(n_episodes=6, chunk_episodes=2, episode_steps=STEPS)
    serial = evaluate(spec, ENV, _options(jobs=1, **options))
    parallel = evaluate(spec, ENV, _options(jobs=2, **options))
    assert serial["status"] == parallel["status"] == "ok"
    assert parallel["jobs"] == 2
    assert serial["episodes"] == parallel["episodes"]
    assert serial["aggregate"] == parallel["aggregate"]
    assert any(e["first_alarm_step"] is not None for e in serial["episodes"])
    # Nor on the chunking: one batch of 6 episodes gives the same records as 3 batches of 2.
    whole = evaluate(spec, ENV, _options(jobs=1, **dict(options, chunk_episodes=6)))
    assert whole["episodes"] == serial["episodes"]


def test_chunks_are_balanced_and_time_limits_scale_with_the_batch() -> None:
    for count in OFFICIAL_EPISODES.values():  # every official split: batches of exactly C
        assert chunk_sizes(count, CHUNK_EPISODES) == [CHUNK_EPISODES] * (count // CHUNK_EPISODES)
    assert chunk_sizes(256, 128) == [128, 128]
    assert chunk_sizes(208, 128) == [104, 104]
    assert chunk_sizes(52, 128) == [52]
    assert chunk_sizes(129, 128) == [65, 64]
    assert chunk_sizes(5, 2) == [2, 2, 1]
    assert time_scale(2) == time_scale(LIMIT_EPISODES) == 1.0
    assert time_scale(4 * LIMIT_EPISODES) == 4.0


SLOW_SECOND_STEP_DETECTOR = """
import time
import numpy as np

class SlowSecondStep:
    def __init__(self):
        self.calls = 0

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.calls += 1
        if self.calls == 2:
            time.sleep(1.5)
        return np.zeros(len(observation), dtype=np.int64), state

def factory(env_id, observation_space, action_space):
    return SlowSecondStep()
"""


def test_the_step_time_limit_is_per_limit_episodes_of_the_batch(tmp_path: Path) -> None:
    path = tmp_path / "slow.py"
    path.write_text(SLOW_SECOND_STEP_DETECTOR)
    limits = Limits(step_timeout_s=1.0, load_timeout_s=60.0, run_timeout_s=120.0)
    # 2 episodes: 1 s for the 1.5 s step, exceeded.
    small = evaluate(
        f"{path}:factory", ENV, _options(n_episodes=2, limits=limits, episode_steps=650)
    )
    assert small["status"] == "failed" and "step_timeout_s=1.0 at step 1" in small["message"]
    # 2 x LIMIT_EPISODES episodes in one batch: 2 s, enough.
    big = evaluate(
        f"{path}:factory",
        ENV,
        _options(n_episodes=2 * LIMIT_EPISODES, limits=limits, episode_steps=650),
    )
    assert big["status"] == "ok", big["message"]


@pytest.mark.parametrize("env_id", list(fdi_gym.SPECS))
def test_the_native_vector_env_gives_the_evaluators_observations(env_id: str) -> None:
    # The evaluator drives BatchSimulation directly (leaderboard/README.md, section 7 says why);
    # the native vector env, reset with the same seeds and scenarios, yields the same stream.
    env = gym.make(env_id).unwrapped
    steps = env.catalogue.onset_range[0] + 100  # past the env's first onset
    prepared = prepare(
        "baselines.reference.trivial:never_alarm",
        env_id,
        _options(n_episodes=5, episode_steps=steps),
    )
    (task,) = prepared.tasks
    episodes = [tuple(e) for e in task.episodes]
    sim = BatchSimulation(env.plant_spec, len(episodes), env.plant, env.catalogue)
    start_episodes(sim, episodes)
    vector_env = FaultDetectionVectorEnv(type(env), len(episodes), max_episode_steps=steps)
    observation, _ = vector_env.reset(
        seed=[seed for _, seed, _ in episodes], options={"scenario": [s for _, _, s in episodes]}
    )
    actions = np.zeros(len(episodes), dtype=np.int64)
    for step in range(steps):
        if step:
            observation = vector_env.step(actions)[0]
        np.testing.assert_array_equal(next_observations(sim), observation)


def test_rerun_reproduces_the_same_metrics(tmp_path: Path) -> None:
    store = Store(tmp_path / "store.sqlite")
    for _ in range(2):
        store.add(evaluate("baselines.reference.cusum:cusum", ENV, _options(n_episodes=3)))
    first, second = store.runs()
    assert first["submission_sha256"] == second["submission_sha256"]
    assert first["aggregate"] == second["aggregate"]
    assert first["episodes"] == second["episodes"]


def test_dev_episodes_replay_in_the_plain_env(tmp_path: Path) -> None:
    path = tmp_path / "echo.py"
    path.write_text(OBSERVATION_ECHO_DETECTOR)
    prepared = prepare(f"{path}:factory", ENV, _options(n_episodes=3, episode_steps=650))
    (task,) = prepared.tasks
    result = run_chunk(task)
    assert result.error is None
    env = gym.make(ENV)
    n = int(env.action_space.n)
    for row, (_, seed, scenario) in enumerate(task.episodes):
        observation, _ = env.reset(seed=seed, options={"scenario": scenario})
        for step in range(350):
            code = np.floor(observation[0] * 1000.0) + 7 * observation[2:].sum()
            assert int(code) % n == result.actions[row, step], (row, step)
            observation, *_ = env.step(int(result.actions[row, step]))


def test_test_split_needs_a_secret(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.delenv(SECRET_ENV, raising=False)
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    env = gym.make(ENV).unwrapped
    with pytest.raises(SplitError, match="needs a secret"):
        plan_split(ENV, env.catalogue, "test")
    public = plan_split(ENV, env.catalogue, "test", public_test=True)
    assert public.public and public.official
    monkeypatch.setenv(SECRET_ENV, "s3cret")
    secret = plan_split(ENV, env.catalogue, "test")
    assert not secret.public
    assert secret.seeds != public.seeds
    dev = plan_split(ENV, env.catalogue, "dev")
    assert not set(dev.seeds) & set(secret.seeds)
    body = json.dumps({"env_id": ENV, "split": "test", "seeds": secret.seeds}, sort_keys=True)
    assert secret.commitment == hashlib.sha256(body.encode()).hexdigest()
    # Stratified classes, onsets and magnitudes over the documented ranges.
    classes = [e.scenario.fault_class for e in secret.episodes]
    per_class = official_episodes(ENV, "test") // 16
    assert all(classes.count(c) == per_class for c in range(16))
    onsets = [e.scenario.onset_step for e in secret.episodes if e.scenario.fault_class]
    first, last = env.catalogue.onset_range
    assert min(onsets) >= first and max(onsets) <= last and len(set(onsets)) > 50
    monkeypatch.delenv(SECRET_ENV)
    inside = Path(__file__).resolve().parent / "secret.txt"
    monkeypatch.setenv(SECRET_FILE_ENV, str(inside))
    with pytest.raises(SplitError, match="inside the repository"):
        plan_split(ENV, env.catalogue, "test")
    outside = tmp_path / "secret.txt"
    outside.write_text("s3cret\n")
    monkeypatch.setenv(SECRET_FILE_ENV, str(outside))
    assert plan_split(ENV, env.catalogue, "test").seeds == secret.seeds


def test_cli_refuses_test_split_without_secret(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.delenv(SECRET_ENV, raising=False)
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    code = cli.main(
        [
            "evaluate",
            "baselines.reference.trivial:never_alarm",
            "--env",
            ENV,
            "--split",
            "test",
            "--episodes",
            "2",
            "--episode-steps",
            "650",
        ]
    )
    assert code == 2
    assert "--public-test" in capsys.readouterr().err


def test_public_test_rows_are_marked(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(SECRET_ENV, raising=False)
    monkeypatch.delenv(SECRET_FILE_ENV, raising=False)
    run = evaluate(
        "baselines.reference.trivial:never_alarm",
        ENV,
        _options(split="test", public_test=True, n_episodes=2, episode_steps=650),
    )
    assert run["status"] == "ok" and run["public"] and not run["official"]
    assert run["episodes"][0]["seed"] is not None


def test_named_suites() -> None:
    env = gym.make(ENV).unwrapped
    plan = plan_split(
        ENV, env.catalogue, "dev", suite="paper", paper_scenarios=env.plant_spec.paper_scenarios
    )
    assert len(plan.episodes) == 40 and plan.episodes[0].scenario.name.startswith("level1_bias")
    with pytest.raises(SplitError, match="no paper suite"):
        plan_split(ENV, env.catalogue, "dev", suite="paper")
    named = plan_split(ENV, env.catalogue, "dev", suite="named")
    assert {e.scenario.name for e in named.episodes} == set(env.catalogue.scenarios)
    with pytest.raises(EvaluationError, match="onset outside the scored zone"):
        evaluate(
            "baselines.reference.trivial:never_alarm", ENV, _options(suite="paper", n_episodes=None)
        )


def test_bad_requests_name_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="not found"):
        resolve_spec(str(tmp_path / "missing.py") + ":factory")
    with pytest.raises(SpecError, match="allowed forms"):
        resolve_spec("no_factory_here")
    with pytest.raises(SpecError, match="not found"):
        resolve_spec("no_such_package.module:factory")
    with pytest.raises(EvaluationError, match="official envs"):
        evaluate("baselines.reference.trivial:never_alarm", "Nope-v0", _options())
    with pytest.raises(EvaluationError, match="too short"):
        evaluate("baselines.reference.trivial:never_alarm", ENV, _options(episode_steps=200))
    # A module spec is hashed from its source without being imported by the evaluator.
    spec = resolve_spec("baselines.reference.trivial:never_alarm")
    source = Path(spec.source).read_bytes()
    assert spec.sha256 == hashlib.sha256(source + b"\0never_alarm").hexdigest()
    assert resolve_spec("baselines.reference.trivial:always_alarm").sha256 != spec.sha256


def test_cusum_refuses_unsupported_envs() -> None:
    env = gym.make(ENV).unwrapped
    with pytest.raises(ValueError, match=r"supports .* only, not 'CartPole-v1'"):
        cusum(
            env_id="CartPole-v1",
            observation_space=env.observation_space,
            action_space=env.action_space,
        )
    # Every official env is supported; should one be added without a CUSUM, its run fails
    # with the message.
    others = [e for e in fdi_gym.SPECS if e not in SUPPORTED_ENVS]
    if others:
        first_onset = gym.make(others[0]).unwrapped.catalogue.onset_range[0]
        run = evaluate(
            "baselines.reference.cusum:cusum",
            others[0],
            _options(n_episodes=1, episode_steps=first_onset + 50),
        )
        assert run["status"] == "failed" and "supports" in run["message"]


def test_cusum_detects_a_blocked_pump_without_false_alarms() -> None:
    env = gym.make(ENV).unwrapped
    scenario = env.catalogue.scenario("P1_stuck_at_0_t500")
    detector = cusum(
        env_id=ENV, observation_space=env.observation_space, action_space=env.action_space
    )
    observation, _ = env.reset(seed=3, options={"scenario": scenario})
    decisions = []
    for step in range(1500):
        action, _ = detector.predict(observation[None], episode_start=np.array([step == 0]))
        decisions.append(int(action[0]))
        observation, *_ = env.step(int(action[0]))
    decisions = np.array(decisions)
    assert not decisions[:500].any()
    assert (decisions[800:] == scenario.fault_class).all()


def test_isolation_tier_is_recorded_and_process_tier_works() -> None:
    run = evaluate(
        "baselines.reference.trivial:always_alarm",
        ENV,
        _options(n_episodes=2, episode_steps=650, tier="process"),
    )
    assert run["status"] == "ok" and run["isolation_tier"] == "process"
    assert run["aggregate"]["macro"]["r_fd"] == 1.0


def test_submit_records_every_env_and_split_and_show_renders(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv(SECRET_ENV, "board-test-secret")
    original = cli._options

    # Long enough for the latest first onset of any env (two tanks 300, DC motor 500, three
    # tanks 1000).
    steps = 200 + max(gym.make(e).unwrapped.catalogue.onset_range[0] for e in fdi_gym.SPECS)

    def short(args, split, store, *rest):  # the official sizes take minutes: shrink them
        import dataclasses

        return dataclasses.replace(
            original(args, split, store, *rest),
            n_episodes=3,
            episode_steps=steps,
            jobs=1,
            progress=False,
        )

    monkeypatch.setattr(cli, "_options", short)
    store_path = tmp_path / "board.sqlite"
    for spec, name in (
        ("baselines.reference.trivial:never_alarm", "never-alarm"),
        ("baselines.reference.trivial:always_alarm", "always-alarm"),
    ):
        assert cli.main(["submit", spec, "--name", name, "--store", str(store_path)]) == 0
    runs = Store(store_path).runs()
    assert len(runs) == 2 * 2 * len(fdi_gym.SPECS)
    assert {(r["env_id"], r["split"]) for r in runs} == {
        (e, s) for e in fdi_gym.SPECS for s in ("dev", "test")
    }
    assert all(r["status"] == "ok" and not r["public"] for r in runs if r["split"] == "test")
    assert (store_path.stat().st_mode & 0o777) == 0o600
    # Short runs are not official, so the board does not rank them ...
    assert "No official runs yet." in render_markdown(runs)
    # ... but official ones it does, best first, with a per-class breakdown and a plot.
    for run in runs:
        run["official"] = True
    markdown = render_markdown(runs)
    section = markdown.split(f"## {ENV} -- test split")[1]
    assert section.index("never-alarm") < section.index("always-alarm")
    page = render_html(runs)
    assert "<svg" in page and "sortTable" in page and f"id='per-class-{ENV.lower()}-ranked'" in page
    out = tmp_path / "board.md"
    assert (
        cli.main(
            [
                "show",
                "--store",
                str(store_path),
                "--markdown",
                str(out),
                "--html",
                str(tmp_path / "board.html"),
            ]
        )
        == 0
    )
    assert out.read_text().startswith("# fdi-gym leaderboard")
    assert "## Reference rows" in out.read_text()  # every board says what the references are


def test_readme_example_detector_runs(tmp_path: Path) -> None:
    readme = (Path(__file__).resolve().parent.parent / "leaderboard" / "README.md").read_text()
    block = readme.split("<!-- example-detector -->")[1].split("```python\n")[1].split("```")[0]
    path = tmp_path / "frozen_sensor.py"
    path.write_text(block)
    env = gym.make(ENV).unwrapped
    plan = plan_split(ENV, _short_catalogue(env), "dev", n_episodes=16)
    run = evaluate(f"{path}:factory", ENV, _options(n_episodes=16, episode_steps=STEPS))
    assert run["status"] == "ok", run["message"]
    frozen = [r for r in run["episodes"] if r["fault_name"].endswith("_frozen")]
    assert frozen and all(r["t_dt"] is not None and r["t_dt"] <= 3 for r in frozen)
    assert all(
        r["first_alarm_step"] is None
        for r in run["episodes"]
        if not r["fault_name"].endswith("_frozen")
    )
    assert len(plan.episodes) == 16


# -- issue 21: two evaluations racing for one new name ------------------------------------------
NEVER = "baselines.reference.trivial:never_alarm"
ALWAYS = "baselines.reference.trivial:always_alarm"


def test_two_runs_racing_for_one_new_name_are_both_kept(tmp_path: Path) -> None:
    """The interleaving, at the store: both commands check the free name, then both record.
    The first recorded gets the name; the other is kept under a name of its own."""
    from leaderboard.store import NameTakenError, own_name

    store = Store(tmp_path / "store.sqlite")
    run = evaluate(NEVER, ENV, _options(), name="contested")
    first, second = (dict(run, submission_sha256=c * 64) for c in "ab")
    for racer in (first, second):  # both see the name free: neither is refused up front
        assert store.check_binding("contested", racer["submission_sha256"]) is None
    assert store.record(first) == (1, "contested", None)
    kept = store.record(second)
    assert (
        kept
        == (2, "contested+" + "b" * 12, "contested")
        == (2, own_name("contested", "b" * 64), "contested")
    )
    runs = store.runs()
    assert [r["name"] for r in runs] == ["contested", kept.name]
    assert runs[1]["episodes"] == run["episodes"]  # nothing of the run is lost
    assert runs[1]["run"]["requested_name"] == "contested"
    assert runs[1]["run"]["name_bound_to"] == "a" * 64
    assert store.binding("contested") == "a" * 64  # the name stays its first submission's
    assert store.binding(kept.name) == "b" * 64
    # The same submission again shares its row; its own name taken by a third: ".1".
    assert store.record(second).name == kept.name
    store.record(dict(run, name="contested+" + "c" * 12, submission_sha256="d" * 64))
    assert (
        store.record(dict(run, submission_sha256="c" * 64)).name == "contested+" + "c" * 12 + ".1"
    )
    # Longest names still give valid names; add (the API) still refuses, as documented.
    long_name = "n" * 64
    store.record(dict(run, name=long_name))
    renamed = store.record(dict(run, name=long_name, submission_sha256="e" * 64)).name
    assert len(renamed) == 64 and renamed.endswith("+" + "e" * 12)
    with pytest.raises(NameTakenError, match="bound to another submission"):
        store.add(second)


def test_concurrent_records_under_one_new_name_keep_both(tmp_path: Path) -> None:
    import threading

    path = tmp_path / "store.sqlite"
    run = evaluate(NEVER, ENV, _options(), name="contested")
    barrier, results = threading.Barrier(4), []

    def racer(sha: str) -> None:
        barrier.wait()
        results.append(Store(path).record(dict(run, submission_sha256=sha)))

    threads = [threading.Thread(target=racer, args=(c * 64,)) for c in "abcd"]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(r.id for r in results) == [1, 2, 3, 4]
    assert [r.requested_name for r in results].count(None) == 1  # one got the name
    assert len({r.name for r in results}) == 4 and len(Store(path).runs()) == 4


def test_evaluate_keeps_a_finished_run_whose_name_was_taken_meanwhile(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The CLI: ``evaluate --name contested`` passes the name check, and while it runs another
    evaluation under the same new name is recorded first. Before the fix this finished run
    was discarded with exit code 2."""
    store = tmp_path / "store.sqlite"
    other = evaluate(NEVER, ENV, _options(), name="contested")
    real_execute = cli.execute

    def interleaved(*args, **kwargs):
        for run in real_execute(*args, **kwargs):
            Store(store).add(other)  # the other evaluation finishes first
            yield run

    monkeypatch.setattr(cli, "execute", interleaved)
    json_path = tmp_path / "run.json"
    code = cli.main(
        [
            "evaluate",
            ALWAYS,
            "--env",
            ENV,
            "--episodes",
            "4",
            "--episode-steps",
            "700",
            "--jobs",
            "1",
            "--no-progress",
            "--store",
            str(store),
            "--name",
            "contested",
            "--json",
            str(json_path),
        ]
    )
    printed = capsys.readouterr()
    assert code == 0, printed.err
    runs = Store(store).runs()
    assert [(r["name"], r["detector"]) for r in runs] == [
        ("contested", NEVER),
        (f"contested+{runs[1]['submission_sha256'][:12]}", ALWAYS),
    ]
    assert "was bound to another submission while this run was evaluated" in printed.err
    assert f"kept under the name '{runs[1]['name']}'" in printed.err
    assert f"recorded as run {runs[1]['id']} in {store} as {runs[1]['name']}" in printed.out
    payload = json.loads(json_path.read_text())  # the --json says where the run is
    assert payload["run"]["name"] == runs[1]["name"]
    assert payload["run"]["requested_name"] == "contested"
