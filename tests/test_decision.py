"""The decision layer of score-based detectors (baselines/common/decision.py)."""

from __future__ import annotations

import numpy as np
import pytest

from baselines.common.decision import (
    DecisionLayer,
    DecisionRule,
    calibrate_threshold,
    decide,
    fault_log_odds,
    persistent_peaks,
    tune,
)
from fdi_gym.metrics.indices import BenchmarkZone


def _logits(odds: np.ndarray, fault_logits: np.ndarray | None = None) -> np.ndarray:
    """Logits ``(n, steps, 3)`` whose fault log-odds are ``odds`` (two fault classes)."""
    odds = np.asarray(odds, dtype=np.float64)
    if fault_logits is None:
        fault_logits = np.zeros((*odds.shape, 2))
    top = np.log(np.exp(fault_logits).sum(-1))
    return np.concatenate([(top - odds)[..., None], fault_logits], axis=-1)


def test_fault_log_odds_is_stable_for_saturated_posteriors() -> None:
    logits = np.array([[[-800.0, 0.0, 0.0]], [[0.0, -5.0, -900.0]]])
    odds = fault_log_odds(logits)
    assert np.isfinite(odds).all()
    np.testing.assert_allclose(odds[:, 0], [800.0 + np.log(2.0), -5.0])


def test_persistence_threshold_and_hold() -> None:
    odds = np.array([[0, 5, 0, 5, 5, 5, 0, 0, 0, 0]], dtype=float)
    rule = DecisionRule(threshold=1.0, persistence=3, class_rule="current")
    actions = decide(_logits(odds), rule)
    # raised at step 5 (third step above), then held while the odds fall
    np.testing.assert_array_equal(actions[0], [0, 0, 0, 0, 0, 1, 1, 1, 1, 1])
    # earliest_step delays a crossing that comes before it
    late = decide(_logits(odds), DecisionRule(1.0, 1, earliest_step=2, class_rule="current"))
    assert late[0].tolist() == [0, 0, 0, 1, 1, 1, 1, 1, 1, 1]


def test_class_rules() -> None:
    odds = np.full((1, 4), 5.0)
    # class 1 wins at the raise, class 2 afterwards (twice as strong for 3 steps)
    faults = np.array([[[3.0, 0.0], [0.0, 1.0], [0.0, 1.0], [0.0, 1.0]]])
    logits = _logits(odds, faults)
    at_raise = decide(logits, DecisionRule(0.0, 1, class_rule="raise"))
    current = decide(logits, DecisionRule(0.0, 1, class_rule="current"))
    cumulative = decide(logits, DecisionRule(0.0, 1, class_rule="cumulative"))
    assert at_raise[0].tolist() == [1, 1, 1, 1]
    assert current[0].tolist() == [1, 2, 2, 2]
    # softmax(3, 0) = (0.95, 0.05), softmax(0, 1) = (0.27, 0.73): 2 overtakes on the 3rd step
    assert cumulative[0].tolist() == [1, 1, 2, 2]


@pytest.mark.parametrize("class_rule", ["raise", "cumulative", "current"])
def test_streaming_layer_matches_whole_episodes(class_rule: str) -> None:
    rng = np.random.default_rng(0)
    logits = rng.normal(size=(6, 40, 4)) * 2.0
    rule = DecisionRule(1.0, 2, earliest_step=5, class_rule=class_rule)
    offline = decide(logits, rule)
    layer = DecisionLayer(rule, 4)
    layer.reset(np.arange(6), 6)
    online = np.stack([layer.step(logits[:, k]) for k in range(40)], axis=1)
    np.testing.assert_array_equal(online, offline)
    assert (offline != 0).any() and (offline == 0).any()


def test_streaming_layer_resets_rows_it_is_told_to() -> None:
    layer = DecisionLayer(DecisionRule(0.0, 1), 3)
    layer.reset([0, 1], 2)
    assert layer.step(_logits(np.array([[5.0], [-5.0]]))[:, 0]).tolist() == [1, 0]
    layer.reset([0], 2)
    assert layer.step(_logits(np.array([[-5.0], [-5.0]]))[:, 0]).tolist() == [0, 0]


def test_calibrated_threshold_keeps_the_budget() -> None:
    rng = np.random.default_rng(1)
    odds = rng.normal(size=(200, 300))
    for persistence in (1, 3, 10):
        h = calibrate_threshold(odds, persistence, budget=0.05)
        share = np.mean(persistent_peaks(odds, persistence) > h)
        assert share <= 0.05
        # the lowest such threshold: a little lower breaks the budget
        assert np.mean(persistent_peaks(odds, persistence) > h - 1e-9) > 0.05
    assert calibrate_threshold(odds, 1, 0.0) == pytest.approx(odds.max())


def test_tune_respects_the_budget_and_finds_the_detector() -> None:
    # Two classes; faulty episodes show odds 6 from the onset, with the right class ahead.
    rng = np.random.default_rng(2)
    n, steps = 30, 400
    fc = np.arange(n) % 3
    onset = np.where(fc > 0, 150 + 3 * np.arange(n), -1)
    odds = rng.normal(size=(n, steps))
    faults = rng.normal(size=(n, steps, 2)) * 0.3
    for e in np.flatnonzero(fc):
        odds[e, onset[e] :] += 6.0
        faults[e, onset[e] :, fc[e] - 1] += 2.0
    cal = rng.normal(size=(100, steps))
    zone = BenchmarkZone(t_on=20, t_hor=steps - 1)
    result = tune(_logits(odds, faults), fc, onset, zone, 100, cal, budget=0.05, earliest_step=100)
    assert result.calibration_alarm_share <= 0.05
    assert all(t["calibration_alarm_share"] <= 0.05 for t in result.tried)
    assert len(result.tried) == 27
    assert result.score > 0.8
    assert result.rule.earliest_step == 100


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="persistence"):
        DecisionRule(0.0, persistence=0)
    with pytest.raises(ValueError, match="class_rule"):
        DecisionRule(0.0, class_rule="vote")
    with pytest.raises(ValueError, match="threshold"):
        DecisionRule(float("nan"))
    with pytest.raises(ValueError, match="n_classes"):
        decide(np.zeros((2, 3, 1)), DecisionRule(0.0))
    with pytest.raises(ValueError, match="NaN"):
        fault_log_odds(np.full((2, 3), np.nan))
    with pytest.raises(ValueError, match="budget"):
        calibrate_threshold(np.zeros((3, 4)), 1, budget=1.0)
    with pytest.raises(ValueError, match="margins"):
        tune(
            np.zeros((1, 4, 3)), [1], [1], BenchmarkZone(0, 3), 2, np.zeros((2, 4)), margins=(-1.0,)
        )
    layer = DecisionLayer(DecisionRule(0.0), 3)
    layer.reset([0], 1)
    with pytest.raises(ValueError, match="reset"):
        layer.step(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="unknown"):
        DecisionRule.from_dict({"threshold": 0.0, "hold": True})


def test_rule_round_trips_through_a_dict() -> None:
    rule = DecisionRule(1.5, 4, 600, "raise", 0.02)
    assert DecisionRule.from_dict(rule.to_dict()) == rule
