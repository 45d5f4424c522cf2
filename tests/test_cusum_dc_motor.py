"""The DC motor CUSUM reference: false-alarm rate on fresh fault-free seeds, detection and
isolation of the paper's faults at their realistic sizes, silence during the commissioning
window, and that it sees observations only (through the leaderboard)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.seeding import np_random

import fdi_gym  # noqa: F401  (registers the envs)
from baselines.reference.cusum import (
    DC_CALIBRATION_END,
    DC_CALIBRATION_SEEDS,
    DC_FALSE_ALARM_RATE,
    cusum,
    dc_motor_detector,
    dc_motor_peaks,
)
from fdi_gym.faults import Scenario
from fdi_gym.simulation import BatchSimulation

ENV = "DCMotor-Fault-v1"
#: Fresh seeds: disjoint from the calibration seeds (and from the leaderboard's 63-bit seeds).
FRESH_SEEDS = range(2_000_000, 2_000_800)


def test_fault_free_false_alarm_rate_is_near_the_design_value_on_fresh_seeds() -> None:
    assert not set(FRESH_SEEDS) & set(DC_CALIBRATION_SEEDS)
    detector = dc_motor_detector()
    peaks = dc_motor_peaks(FRESH_SEEDS, batch=len(FRESH_SEEDS))
    false_alarms = int((peaks > detector.threshold).any(axis=1).sum())
    # Design 1 % of 800 episodes = 8; binomial: P(X > 20) ~ 1e-4.
    expected = DC_FALSE_ALARM_RATE * len(FRESH_SEEDS)
    assert false_alarms <= 2.5 * expected, false_alarms


def _decisions(scenarios: list[Scenario], seed0: int, steps: int = 2600) -> np.ndarray:
    """Decisions ``(n, steps)`` of the factory's detector on float32 observations only."""
    env = gym.make(ENV).unwrapped
    detector = cusum(
        env_id=ENV, observation_space=env.observation_space, action_space=env.action_space
    )
    batch = len(scenarios)
    sim = BatchSimulation(env.plant_spec, batch, env.plant, env.catalogue)
    sim.reset_rows(np.arange(batch), [np_random(seed0 + i)[0] for i in range(batch)], scenarios)
    decisions = np.zeros((batch, steps), dtype=np.int64)
    for step in range(steps):
        observation = sim.tick().astype(np.float32)
        decisions[:, step], _ = detector.predict(
            observation, episode_start=np.full(batch, step == 0)
        )
    return decisions


@pytest.mark.parametrize(
    "name", ["f11", "f12", "f13", "f14", "f21", "f23", "f24", "tachometer_dropout_t2000"]
)
def test_paper_faults_are_detected_and_isolated(name: str) -> None:
    # The paper's sizes are inside the realistic bands (f22's -40 % sits at its band's edge,
    # where the size estimate straddles the 20 % class: not asserted).
    catalogue = gym.make(ENV).unwrapped.catalogue
    scenario = catalogue.scenario(name)
    decisions = _decisions([scenario] * 4, seed0=5_000_000)
    onset = scenario.onset_step
    assert not decisions[:, :onset].any(), "false alarm before the onset"
    # Alarmed within 100 steps of the onset, the right class 250 steps after it (the
    # detection window W) in at least 3 of 4 episodes.
    assert (decisions[:, onset + 100] > 0).all(), decisions[:, onset + 100]
    right = (decisions[:, onset + 250 :] == scenario.fault_class).all(axis=1)
    assert right.sum() >= 3, np.unique(decisions[:, onset:])


def test_no_alarm_during_commissioning_and_the_factory_checks_its_spaces() -> None:
    # A large fault inside the commissioning window is learnt as normal: no alarm before its
    # end (the env's drawn onsets start there), whatever happens.
    early = Scenario("f22_early", 8, 300, -0.4)
    decisions = _decisions([early] * 2, seed0=6_000_000, steps=DC_CALIBRATION_END + 1)
    assert not decisions.any()
    env = gym.make(ENV, history=2).unwrapped
    with pytest.raises(ValueError, match="5 signals of one sample"):
        cusum(env_id=ENV, observation_space=env.observation_space, action_space=env.action_space)
