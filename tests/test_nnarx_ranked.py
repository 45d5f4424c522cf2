"""The board row nnarx-messai2005 (baselines/nnarx/ranked.py, train_ranked.py): reproducible
retraining, training data disjoint from every scored and calibration episode, committed
weights that load, a causal detector equal to its whole-episode arithmetic, the calibrated
rule, no torch at detection time."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym  # noqa: F401
from baselines.nnarx import make_detector
from baselines.nnarx.ranked import (
    CLASSIFIER_FILE,
    DECISION_FILE,
    NNARX_FILE,
    RANKED_DIR,
    load_ranked_detector,
)

ENV_ID = "TwoTanks-Fault-v1"
OUTPUTS = (NNARX_FILE, CLASSIFIER_FILE, DECISION_FILE, "training_log.json")


def reduced(seed: int):
    from baselines.nnarx.train_ranked import RankedConfig

    return RankedConfig(
        seed=seed,
        nnarx_inits=1,
        nnarx_max_iter=2,
        nnarx_samples=1200,
        episodes_per_class=1,
        epochs=1,
        calibration_episodes=4,
        dev=False,
        n_steps=1200,
    )


@pytest.mark.extras
def test_reduced_retrain_is_bit_for_bit(tmp_path) -> None:
    """Two runs of a reduced configuration (1 LM start of 2 iterations on 1200-step episodes,
    1 episode per class of 1200 steps, 1 epoch, 4 calibration episodes, no dev tuning) write
    byte-identical nets, classifier, rule and log; another seed other weights."""
    pytest.importorskip("torch")
    from baselines.nnarx.train_ranked import train

    outputs = []
    for run in ("a", "b"):
        train(reduced(3), tmp_path / run, command="test")
        outputs.append([(tmp_path / run / name).read_bytes() for name in OUTPUTS])
    assert outputs[0] == outputs[1]
    train(reduced(4), tmp_path / "c", command="test")
    assert (tmp_path / "c" / NNARX_FILE).read_bytes() != outputs[0][0]
    assert (tmp_path / "c" / CLASSIFIER_FILE).read_bytes() != outputs[0][1]
    # What was written loads into the detector, and the run record has the board's keys.
    detector = load_ranked_detector(tmp_path / "a")
    assert detector.nnarx.variation == "realistic" and detector.nnarx.level_inputs == "own"
    record = json.loads((tmp_path / "a" / "training_run.json").read_text())
    assert record["command"] == "test" and record["args"]["seed"] == 3
    assert record["train_wall_s"] > 0


def test_training_data_is_disjoint_from_dev_test_and_calibration() -> None:
    """The nets' and the classifier's episodes come from the two_tanks_ranked recipe on two
    dataset seeds of their own, never a dev or calibration episode (test's seeds are keyed by
    a secret, the dataset's by SeedSequence: the recipe's own test checks the same)."""
    from baselines.nnarx.data import REALISTIC_DATASET, REALISTIC_DATASET_SEED, REALISTIC_EPISODES
    from baselines.nnarx.train_ranked import CLASSIFIER_DATASET_SEED, RankedConfig
    from fdi_gym.benchmark.calibration import calibration_seeds
    from fdi_gym.benchmark.splits import plan_split
    from fdi_gym.datasets import plan

    assert REALISTIC_DATASET == "two_tanks_ranked"
    assert REALISTIC_DATASET_SEED != CLASSIFIER_DATASET_SEED
    catalogue = gym.make(ENV_ID).unwrapped.catalogue
    nets = {
        int(s)
        for s in plan(
            REALISTIC_DATASET,
            REALISTIC_DATASET_SEED,
            episodes_per_scenario=sum(REALISTIC_EPISODES.values()),
        ).seeds
    }
    classifier = {
        int(s)
        for s in plan(
            REALISTIC_DATASET,
            CLASSIFIER_DATASET_SEED,
            episodes_per_scenario=RankedConfig().episodes_per_class,
        ).seeds
    }
    scored = set(plan_split(ENV_ID, catalogue, "dev").seeds) | set(
        calibration_seeds(ENV_ID, RankedConfig().calibration_episodes)
    )
    assert not nets & scored and not classifier & scored and not nets & classifier


def committed_detector():
    if not (RANKED_DIR / CLASSIFIER_FILE).is_file():
        pytest.fail("no committed ranked weights: python -m baselines.nnarx.train_ranked")
    env = gym.make(ENV_ID)
    return env, make_detector(ENV_ID, env.observation_space, env.action_space)


def test_committed_rule_is_calibrated_to_the_budget() -> None:
    decision = json.loads((RANKED_DIR / DECISION_FILE).read_text())
    rule = decision["rule"]
    first_onset = gym.make(ENV_ID).unwrapped.catalogue.onset_range[0]
    assert rule["budget"] == 0.05 and rule["earliest_step"] == first_onset
    assert decision["calibration_episodes"] == 200
    assert decision["calibration_alarm_share"] <= 0.05
    assert decision["tried"] and all(
        t["calibration_alarm_share"] <= 0.05 for t in decision["tried"]
    )
    log = json.loads((RANKED_DIR / "training_log.json").read_text())
    assert log["nnarx"]["data"]["dataset"] == "two_tanks_ranked"
    assert log["classifier_data"]["dataset"] == "two_tanks_ranked"


def test_committed_detector_is_causal_and_matches_whole_episodes() -> None:
    env, detector = committed_detector()
    catalogue = env.unwrapped.catalogue
    first_onset = catalogue.onset_range[0]
    steps = first_onset + 900
    runs = []
    # Fault-free, P1 blocked closed, sensor 2 frozen (classes the row isolates well on dev).
    for seed, (fault_class, size) in enumerate(((0, 0.0), (3, 1.0), (14, 1.0))):
        scenario = (
            catalogue.fault_scenario(fault_class, 0.0, size)
            if fault_class
            else catalogue.scenario("nominal")
        )
        obs, _ = env.reset(seed=40 + seed, options={"scenario": scenario})
        run = [obs]
        for _ in range(steps - 1):
            obs, *_ = env.step(0)
            run.append(obs)
        runs.append(np.stack(run))
    batch = np.stack(runs)

    def decisions(data: np.ndarray) -> np.ndarray:
        out = []
        for k in range(data.shape[1]):
            action, _ = detector.predict(data[:, k], episode_start=np.full(len(data), k == 0))
            out.append(action)
        return np.stack(out, axis=1)

    base = decisions(batch)
    assert (base[:, :first_onset] == 0).all()  # no alarm before the first possible onset
    assert (base[1:] != 0).any(axis=1).all()  # the large faults are alarmed
    # The whole-episode arithmetic (calibration and tuning) equals the step-by-step one.
    from baselines.common.decision import decide

    whole = detector.episode_logits(batch)
    np.testing.assert_array_equal(decide(whole, detector.decision.rule), base)
    # Causal: changing the observations after `cut` leaves the decisions up to `cut`.
    cut = first_onset + 300
    changed = batch.copy()
    changed[:, cut + 1 :, :2] += 0.2
    changed[:, cut + 1 :, 2:] = 1.0 - changed[:, cut + 1 :, 2:]
    again = decisions(changed)
    np.testing.assert_array_equal(again[:, : cut + 1], base[:, : cut + 1])
    assert (again[:, cut + 1 :] != base[:, cut + 1 :]).any()


def test_factory_checks_its_arguments() -> None:
    env = gym.make(ENV_ID, history=3)
    detector = make_detector(ENV_ID, env.observation_space, env.action_space)
    obs, _ = env.reset(seed=5)
    for k in range(5):
        action, _ = detector.predict(obs, episode_start=np.array([k == 0]))
        assert action.shape == () and env.action_space.contains(np.int64(action))
        obs, *_ = env.step(np.int64(action))
    with pytest.raises(ValueError, match="TwoTanks-Fault-v1"):
        make_detector("DCMotor-Fault-v1", env.observation_space, env.action_space)
    with pytest.raises(ValueError, match=r"8 \* history"):
        make_detector(ENV_ID, gym.spaces.Box(0, 1, (7,)), env.action_space)
    with pytest.raises(ValueError, match="Discrete"):
        make_detector(ENV_ID, env.observation_space, gym.spaces.Discrete(3))


def test_missing_weights_name_the_training_command(tmp_path) -> None:
    with pytest.raises(FileNotFoundError, match=r"baselines\.nnarx\.train_ranked"):
        load_ranked_detector(tmp_path)


def test_the_detector_process_imports_no_torch() -> None:
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import sys, gymnasium as gym, fdi_gym; from baselines.nnarx import make_detector; "
        "env = gym.make('TwoTanks-Fault-v1'); "
        "d = make_detector('TwoTanks-Fault-v1', env.observation_space, env.action_space); "
        "d.predict(env.reset(seed=0)[0][None], episode_start=[True]); "
        "print('torch' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert done.stdout.strip().splitlines()[-1] == "False"


def test_reference_row_names_its_rule_and_training_data() -> None:
    from leaderboard import references

    row = next(r for r in references.REFERENCES if r.name == "nnarx-messai2005")
    assert row.spec == "baselines.nnarx:make_detector"
    assert row.envs == (ENV_ID, "TwoTanks-Fault-Paper-v1")  # ranked, and the paper's setting
    assert "baselines/common/decision.py" in row.source
    assert "two_tanks_ranked" in row.source and "calibration" in row.source
    log = json.loads((references.REPO_ROOT / row.training_logs[ENV_ID]).read_text())
    assert log["command"].startswith("python -m baselines.nnarx.train_ranked")
    assert log["args"]["seed"] == 0 and 0 < log["train_wall_s"] < 30 * 60


def test_the_row_runs_the_paper_mode_detector_in_the_papers_setting() -> None:
    import gymnasium as gym

    from baselines.nnarx import make_detector
    from baselines.nnarx.detector import NNARXDetector
    from baselines.nnarx.ranked import RankedNNARXDetector

    for env_id, kind in ((ENV_ID, RankedNNARXDetector), ("TwoTanks-Fault-Paper-v1", NNARXDetector)):
        env = gym.make(env_id).unwrapped
        assert type(make_detector(env_id, env.observation_space, env.action_space)) is kind
