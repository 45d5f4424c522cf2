"""The non-privileged model-based reference ``ekf-glr`` (``baselines.reference.ekf_glr``): an
ordinary factory without plant parameters, causal, its adaptation estimates the drawn
parameters from the observations alone, and its committed thresholds keep at most 5 % of the
fault-free calibration episodes alarmed."""

from __future__ import annotations

import inspect
import json

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.seeding import np_random

from baselines.reference import ekf_glr as module
from baselines.reference.ekf_glr import SETTINGS, THRESHOLDS_FILE, ekf_glr
from baselines.reference.ekf_glr_calibrate import calibration_peaks
from fdi_gym.benchmark.calibration import calibration_seeds
from fdi_gym.simulation import BatchSimulation
from leaderboard import references

SPEC = "baselines.reference.ekf_glr:ekf_glr"
TANKS = "TwoTanks-Fault-v1"


def _episodes(
    env_id: str, seeds: list[int], scenarios, steps: int
) -> tuple[np.ndarray, BatchSimulation]:
    env = gym.make(env_id).unwrapped
    sim = BatchSimulation(env.plant_spec, len(seeds), env.plant, env.catalogue)
    sim.reset_rows(np.arange(len(seeds)), [np_random(s)[0] for s in seeds], scenarios)
    return np.stack([sim.tick().astype(np.float32) for _ in range(steps)]), sim


def _run(detector, episodes: np.ndarray) -> np.ndarray:
    n = episodes.shape[1]
    return np.array(
        [
            detector.predict(episodes[k], episode_start=np.full(n, k == 0))[0]
            for k in range(len(episodes))
        ]
    )


def _make(env_id: str = TANKS, **knobs):
    env = gym.make(env_id).unwrapped
    return ekf_glr(
        env_id=env_id,
        observation_space=env.observation_space,
        action_space=env.action_space,
        **knobs,
    )


def test_it_is_an_ordinary_reference_row_on_the_three_ranked_envs() -> None:
    rows = [r for r in references.REFERENCES if r.spec == SPEC]
    assert len(rows) == 1 and rows[0].name == "ekf-glr" and not rows[0].privileged
    assert (
        set(rows[0].envs)
        == set(SETTINGS)
        == {"TwoTanks-Fault-v1", "DCMotor-Fault-v1", "ThreeTanks-Fault-v0"}
    )
    assert "not privileged" in rows[0].source


def test_the_factory_takes_the_ordinary_signature_and_no_plant_parameters() -> None:
    # What it can be told is its signature: the ordinary factory's three arguments (as the
    # CUSUM's) and three knobs for threshold studies; no plant parameters, no info.
    parameters = inspect.signature(ekf_glr).parameters
    assert list(parameters) == [
        "env_id",
        "observation_space",
        "action_space",
        "threshold",
        "adapt",
        "record",
    ]
    assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in parameters.values())
    assert "plant_parameters" not in inspect.signature(module.AdaptiveGLRDetector).parameters
    env = gym.make(TANKS).unwrapped
    with pytest.raises(ValueError, match="supports"):
        ekf_glr(
            env_id="CartPole-v1",
            observation_space=env.observation_space,
            action_space=env.action_space,
        )
    other = gym.make("DCMotor-Fault-v1").unwrapped
    with pytest.raises(ValueError, match="signals of one"):
        ekf_glr(
            env_id=TANKS, observation_space=other.observation_space, action_space=env.action_space
        )


def test_the_model_starts_from_the_nominal_parameters_and_adapts_from_observations() -> None:
    # Before the adaptation the model's parameters are the env's nominal ones (public); at its
    # end the estimates, from the observations alone, are nearer the drawn parameters than
    # nominal (pumps and outlets, the parameters the adaptation data excite).
    env_id = TANKS
    seeds = calibration_seeds(env_id, 4, first=500)
    nominal = gym.make(env_id).unwrapped.catalogue.scenario("nominal")
    detector = _make(env_id, threshold=np.inf)
    episodes, sim = _episodes(env_id, seeds, [nominal] * 4, detector.adapt_steps + 1)
    detector.predict(episodes[0], episode_start=np.ones(4, bool))
    np.testing.assert_array_equal(detector.model.physical, np.tile(detector.nominal, (4, 1)))
    for k in range(1, len(episodes)):
        detector.predict(episodes[k], episode_start=np.zeros(4, bool))
    assert detector.adapted
    columns = detector.columns[:4]  # pump flows, outlet sections
    true = sim.parameters.T[:, columns]
    nominal_error = np.abs(detector.nominal[columns] / true - 1).mean()
    estimate_error = np.abs(detector.model.physical[:, columns] / true - 1).mean()
    assert estimate_error < 0.5 * nominal_error


def test_later_observations_never_change_earlier_decisions() -> None:
    # Causality: observations changed from step k on leave every statistic and decision before
    # k unchanged (k in the adaptation and after it), and do change later ones.
    env = gym.make(TANKS).unwrapped
    seeds = calibration_seeds(TANKS, 3, first=600)
    scenarios = [
        env.catalogue.scenario("nominal"),
        env.catalogue.fault_scenario(2, 0.05, 0.9),
        env.catalogue.fault_scenario(1, 0.02, 0.9),
    ]
    episodes, _ = _episodes(TANKS, seeds, scenarios, 900)
    base = _make(threshold=12.0, record=True)
    actions = _run(base, episodes)
    statistic = np.array(base.history["statistic"])
    for k in (300, 700):
        changed = episodes.copy()
        changed[k:, :, 0] += np.float32(0.05)
        other = _make(threshold=12.0, record=True)
        other_actions = _run(other, changed)
        other_statistic = np.array(other.history["statistic"])
        np.testing.assert_array_equal(other_actions[:k], actions[:k])
        np.testing.assert_array_equal(other_statistic[:k], statistic[:k])
        assert not np.array_equal(other_statistic[k:], statistic[k:])
    assert (actions[600:] != 0).any()  # the decisions compared include alarms


def test_it_is_deterministic() -> None:
    env = gym.make(TANKS).unwrapped
    episodes, _ = _episodes(
        TANKS,
        calibration_seeds(TANKS, 2, first=700),
        [env.catalogue.fault_scenario(1, 0.0, 0.9)] * 2,
        700,
    )
    np.testing.assert_array_equal(_run(_make(), episodes), _run(_make(), episodes))


def test_the_committed_thresholds_keep_the_false_alarm_budget() -> None:
    # Every env's threshold leaves at most 5 % of the 128 committed calibration peaks at or
    # above it, so at most 5 % of those fault-free episodes alarm; it was chosen on dev.
    data = json.loads(THRESHOLDS_FILE.read_text())
    assert set(data["envs"]) == set(SETTINGS)
    for env_id, entry in data["envs"].items():
        peaks = np.array(entry["calibration_peaks"])
        assert len(peaks) == entry["calibration_episodes"] == 128, env_id
        assert entry["split"] == "dev" and entry["variant"] == "adapted", env_id
        assert entry["false_alarm_rate"] <= 0.05, env_id
        assert np.mean(peaks >= entry["threshold"]) <= 0.05, env_id
        assert module.calibrated_threshold(env_id) == entry["threshold"]


def test_the_committed_calibration_peaks_are_reproduced() -> None:
    # The peaks the budget is computed on are this detector's: the first two calibration
    # episodes of the two tanks, rerun, give the committed peaks.
    peaks = calibration_peaks(TANKS, 2)
    committed = json.loads(THRESHOLDS_FILE.read_text())["envs"][TANKS]["calibration_peaks"]
    np.testing.assert_allclose(peaks, committed[:2], rtol=1e-6)
