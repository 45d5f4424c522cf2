"""Tests of the ranked row ``dynamic-nn-patan2007`` (baselines.dynamic_nn.ranked): patan2007's
network trained on DCMotor-Fault-v1's own data, with the shared decision layer."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym  # noqa: F401  (registers the envs)
from baselines.common.decision import fault_log_odds
from baselines.common.training_run import read_training_run
from baselines.dynamic_nn import make_detector, ranked
from baselines.dynamic_nn import ranked_net as rnet
from baselines.dynamic_nn.detector import RANKED_WEIGHTS_DIR, RankedDynamicNNDetector
from fdi_gym.benchmark.calibration import calibration_observations

ROOT = Path(__file__).resolve().parents[1]


def tiny(out: Path, seed: int = 3) -> ranked.Args:
    """A reduced configuration: every step of the training, on little data."""
    return ranked.Args(
        seed=seed,
        episodes_per_class=2,
        model_episodes=1,
        ars_steps=2,
        density_steps=200,
        samples_per_class=10,
        lm_steps=2,
        calibration_episodes=8,
        dev=False,
        n_steps=1200,
        out_dir=str(out),
    )


def test_reduced_retrain_is_bit_for_bit(tmp_path) -> None:
    """The same reduced configuration twice gives the same bytes (weights, rule, training
    record); another seed other weights. Bit for bit on the machine kind that ran it (LM
    passes through torch's BLAS)."""
    pytest.importorskip("torch")
    ranked.train_and_save(tiny(tmp_path / "a"))
    ranked.train_and_save(tiny(tmp_path / "b"))
    for name in (ranked.WEIGHTS_FILE, ranked.DECISION_FILE, ranked.TRAINING_FILE):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    run = read_training_run(tmp_path / "a")
    assert run["args"]["seed"] == 3 and run["train_wall_s"] >= 0
    assert run["command"].startswith(
        "python -m baselines.dynamic_nn.train --variation realistic --seed 3"
    )
    ranked.train_and_save(tiny(tmp_path / "c", seed=4))
    assert (tmp_path / "c" / ranked.WEIGHTS_FILE).read_bytes() != (
        tmp_path / "a" / ranked.WEIGHTS_FILE
    ).read_bytes()
    RankedDynamicNNDetector(tmp_path / "a")


def test_train_variation_realistic_is_the_ranked_training() -> None:
    from baselines.dynamic_nn import train

    with pytest.raises(ValueError, match="ranked"):
        train.train(train.Args(variation="realistic"))
    with pytest.raises(SystemExit) as stop:  # hands its options to ranked.main
        train.main(["--variation", "realistic", "--episodes-per-class", "0", "--help"])
    assert stop.value.code == 0


def test_numba_and_stepwise_networks_agree() -> None:
    obs, _ = calibration_observations("DCMotor-Fault-v1", 2, first=500, steps=600)
    params = rnet.initial_params(np.random.default_rng(1))
    offline = rnet.simulate(params, rnet.scaled_inputs(obs)) * rnet.OUTPUT_SCALE_V
    stepped = obs[..., rnet.TACHOMETER] - rnet.WarmStepNet(params).residuals(obs)
    np.testing.assert_allclose(stepped, offline, rtol=0, atol=1e-9)


def test_the_warm_start_is_the_networks_equilibrium() -> None:
    """With constant inputs the warm-started network stays where it starts (a fixed point),
    while from rest it would move."""
    params = rnet.initial_params(np.random.default_rng(2))
    u = np.tile(np.array([0.7, 0.5, 1.0]), (1, 300, 1))
    y = rnet.simulate(params, u)[0]
    np.testing.assert_allclose(y, y[0], rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def committed() -> RankedDynamicNNDetector:
    return RankedDynamicNNDetector()


def test_committed_rule_keeps_the_false_alarm_budget(committed) -> None:
    """The committed rule alarms in at most 5 % of fault-free calibration episodes, recomputed
    here from the committed weights (the 200 episodes the training calibrated on)."""
    summary = json.loads((RANKED_WEIGHTS_DIR / ranked.DECISION_FILE).read_text())
    assert summary["rule"]["budget"] == 0.05 and summary["calibration_alarm_share"] <= 0.05
    obs, _ = calibration_observations("DCMotor-Fault-v1", summary["calibration_episodes"])
    actions = committed.episode_actions(obs)
    assert np.mean(actions.max(axis=1) > 0) <= 0.05
    assert (actions[:, : committed.rule.earliest_step] == 0).all()


def test_committed_detector_is_causal_and_steps_like_its_offline_path(committed) -> None:
    env = gym.make("DCMotor-Fault-v1")
    runs = []
    for seed, scenario in ((11, "f11"), (12, "tachometer_dropout_t2000")):
        obs, _ = env.reset(seed=seed, options={"scenario": scenario})
        episode = [obs]
        for _ in range(2999):
            obs, *_ = env.step(0)
            episode.append(obs)
        runs.append(np.array(episode, dtype=np.float32))
    runs = np.stack(runs)
    offline = committed.episode_actions(runs)
    acts = np.stack(
        [
            committed.predict(runs[:, k], episode_start=np.full(2, k == 0))[0]
            for k in range(runs.shape[1])
        ],
        axis=1,
    )
    np.testing.assert_array_equal(acts, offline)
    changed = runs.copy()
    changed[:, 2000:] = 0.0  # later observations cannot change earlier decisions
    np.testing.assert_array_equal(committed.episode_actions(changed)[:, :2000], offline[:, :2000])
    # a dropout of the tachometer is found and named
    assert offline[1, -1] == 12
    odds = fault_log_odds(committed.log_scores(committed.net.residuals(runs[1:])))
    assert odds.shape == (1, 3000)


def test_make_detector_checks_its_arguments() -> None:
    env = gym.make("DCMotor-Fault-v1")
    det = make_detector("DCMotor-Fault-v1", env.observation_space, env.action_space)
    assert isinstance(det, RankedDynamicNNDetector)
    with pytest.raises(ValueError, match="DCMotor-Fault-v1"):
        make_detector("TwoTanks-Fault-v1", env.observation_space, env.action_space)
    with pytest.raises(FileNotFoundError, match="variation realistic"):
        RankedDynamicNNDetector(ROOT / "no-such-folder")


def test_the_detector_process_imports_no_torch() -> None:
    code = (
        "import sys, gymnasium as gym, fdi_gym; from baselines.dynamic_nn import "
        "make_detector; env = gym.make('DCMotor-Fault-v1'); "
        "d = make_detector('DCMotor-Fault-v1', env.observation_space, env.action_space); "
        "d.predict(env.reset(seed=0)[0][None], episode_start=[True]); "
        "print('torch' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.stdout.strip().splitlines()[-1] == "False"


def test_reference_row_and_its_training_log() -> None:
    from leaderboard import references

    row = next(r for r in references.REFERENCES if r.name == "dynamic-nn-patan2007")
    assert row.spec == "baselines.dynamic_nn:make_detector"
    assert "decision" in row.source and "dc_motor_ranked" in row.source
    log = json.loads((references.REPO_ROOT / row.training_logs["DCMotor-Fault-v1"]).read_text())
    assert log["command"].startswith("python -m baselines.dynamic_nn.train --variation realistic")
    assert log["args"]["seed"] == 0 and 0 < log["train_wall_s"] < 30 * 60


def test_the_row_runs_the_paper_mode_detector_in_the_papers_setting() -> None:
    import gymnasium as gym

    from baselines.dynamic_nn.detector import (
        DynamicNNDetector,
        RankedDynamicNNDetector,
        make_detector,
    )

    for env_id, kind in (
        ("DCMotor-Fault-v1", RankedDynamicNNDetector),
        ("DCMotor-Fault-Paper-v1", DynamicNNDetector),
    ):
        env = gym.make(env_id).unwrapped
        assert type(make_detector(env_id, env.observation_space, env.action_space)) is kind
