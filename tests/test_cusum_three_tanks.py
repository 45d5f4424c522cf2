"""The three-tank CUSUM reference: its thresholds are what its calibration gives, its false-alarm
rate on fresh fault-free seeds, detection and isolation of clear faults (and the confusion it
documents), silence while commissioning, the factory's checks and the leaderboard run."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.seeding import np_random

import fdi_gym
from baselines.reference import cusum_three_tanks as module
from baselines.reference.cusum import cusum
from fdi_gym.simulation import BatchSimulation

ENV = "ThreeTanks-Fault-v0"
#: Fresh seeds: disjoint from the calibration seeds (and from the leaderboard's 63-bit seeds).
FRESH_SEEDS = range(2_003_000, 2_004_000)


def test_thresholds_are_the_calibrated_quantiles() -> None:
    # The committed thresholds are calibrate()'s on CALIBRATION_SEEDS (recomputed here on the
    # first 1000 of them: the quantile moves little), to the digits committed.
    thresholds = module.calibrate(module.CALIBRATION_SEEDS[:1000])
    np.testing.assert_allclose(thresholds, module.THRESHOLDS_M, rtol=0.03)


def test_fault_free_false_alarm_rate_is_at_most_the_design_value_on_fresh_seeds() -> None:
    assert not set(FRESH_SEEDS) & set(module.CALIBRATION_SEEDS)
    peaks = module.cusum_peaks(FRESH_SEEDS)
    thresholds = np.tile(module.THRESHOLDS_M, 2)
    false_alarms = int((peaks > thresholds).any(axis=1).sum())
    # Design: 1 % of 1000 episodes; the two sides of a tank share the larger threshold, so the
    # rate comes out lower (4 of these 1000).
    assert 0 < false_alarms <= module.FALSE_ALARM_RATE * len(FRESH_SEEDS), false_alarms


def _decisions(scenario_names: list[str], seed0: int, steps: int = 3000) -> np.ndarray:
    """Decisions ``(n, steps)`` of the factory's detector on float32 observations only."""
    env = gym.make(ENV).unwrapped
    detector = cusum(
        env_id=ENV, observation_space=env.observation_space, action_space=env.action_space
    )
    batch = len(scenario_names)
    sim = BatchSimulation(env.plant_spec, batch, env.plant, env.catalogue)
    sim.reset_rows(
        np.arange(batch),
        [np_random(seed0 + i)[0] for i in range(batch)],
        [env.catalogue.scenario(name) for name in scenario_names],
    )
    decisions = np.zeros((batch, steps), dtype=np.int64)
    for step in range(steps):
        observation = sim.tick().astype(np.float32)
        decisions[:, step], _ = detector.predict(
            observation, episode_start=np.full(batch, step == 0)
        )
    return decisions


@pytest.mark.parametrize(
    ("name", "reported"),
    [
        ("tank1_leak_0.1Sn_t2000", "tank1_leak"),
        ("tank2_leak_0.1Sn_t2000", "tank2_leak"),
        ("tank3_leak_0.1Sn_t2000", "tank3_leak"),
        ("pipe13_clog_50pct_t2000", "pipe13_clog"),
        ("pipe32_clog_50pct_t2000", "pipe32_clog"),
        ("level1_bias_2cm_t2000", "level1_bias"),
        ("level2_bias_2cm_t2000", "level2_bias"),
        ("level3_bias_2cm_t2000", "level3_bias"),
        ("level1_frozen_t2000", "level1_frozen"),
        ("level3_frozen_t2000", "level3_frozen"),
        # Documented: at the regulated operating point a worn pump looks like a leak in its tank.
        ("pump1_degradation_30pct_t2000", "tank1_leak"),
        ("pump2_degradation_30pct_t2000", "tank2_leak"),
    ],
)
def test_clear_faults_are_detected_and_isolated(name: str, reported: str) -> None:
    names = gym.make(ENV).unwrapped.catalogue.class_names
    decisions = _decisions([name] * 3, seed0=5_100_000)
    onset = 2000
    assert not decisions[:, :onset].any(), "false alarm before the onset"
    # Within 100 steps of the onset, the reported class from then on.
    assert (decisions[:, onset + 100 :] == names.index(reported)).all(), [
        names[c] for c in np.unique(decisions[:, onset:])
    ]


def test_drifts_are_isolated_once_detected() -> None:
    names = gym.make(ENV).unwrapped.catalogue.class_names
    scenarios = ["level1_drift_2cm_t2000", "level2_drift_2cm_t2000", "level3_drift_2cm_t2000"]
    decisions = _decisions(scenarios, seed0=5_200_000, steps=3500)
    for row, name in enumerate(scenarios):
        late = decisions[row, 3000:]
        assert (late == names.index(name.rsplit("_", 2)[0])).all(), (name, np.unique(late))


def test_silent_while_commissioning_and_the_factory_checks_its_spaces() -> None:
    decisions = _decisions(["nominal"] * 4, seed0=6_100_000, steps=1100)
    assert not decisions.any()
    env = gym.make(ENV, history=2).unwrapped
    with pytest.raises(ValueError, match="5 signals of one sample"):
        cusum(env_id=ENV, observation_space=env.observation_space, action_space=env.action_space)
    other = gym.make("TwoTanks-Fault-v1").unwrapped
    with pytest.raises(ValueError, match=r"expected Discrete\(17\) actions"):
        cusum(
            env_id=ENV,
            observation_space=env.observation_space.__class__(
                env.observation_space.low[:5], env.observation_space.high[:5]
            ),
            action_space=other.action_space,
        )


def test_signatures_come_from_the_plant_equations() -> None:
    detector = module.three_tanks_detector()
    by_step = {s.step: s for s in detector.signatures}
    level1 = by_step["pipe13_clog"].direction
    # A level-1 reading too high: the model sees more flow T1 -> T3 than there is, so tank 1
    # keeps more than predicted and tank 3 gets less, by the same volume (tank 2 sees the
    # change of h3 within the sample only).
    assert level1[0] > 0 and level1[2] < 0 and abs(level1[1]) < 0.01 * abs(level1[0])
    np.testing.assert_allclose(level1[0], -level1[2], rtol=0.01)
    assert by_step["level3_drift"].direction[2] > 0
    assert (by_step["level3_drift"].direction[:2] < 0).all()
    assert fdi_gym.SPECS[ENV].benchmark_zone.t_on == detector.commission[0]
