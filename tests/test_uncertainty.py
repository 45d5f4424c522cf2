"""fdi_gym.metrics.uncertainty: stratified resamples keep the classes, intervals are
reproducible and cover what they should, paired differences cancel shared difficulty, and rank
intervals tie what the data cannot separate."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_gym.metrics import RANKING_METRIC
from fdi_gym.metrics.registry import metric
from fdi_gym.metrics.uncertainty import (
    estimate,
    paired_difference,
    rank_intervals,
    stratified_resamples,
)

FAULT_CLASS = np.repeat(np.arange(4), [5, 7, 6, 5])  # class 0 = fault-free


def test_resamples_keep_the_class_layout_and_are_seeded() -> None:
    resamples = stratified_resamples(FAULT_CLASS, 500, seed=3)
    assert resamples.shape == (500, FAULT_CLASS.size)
    np.testing.assert_array_equal(
        FAULT_CLASS[resamples], np.broadcast_to(FAULT_CLASS, resamples.shape)
    )
    np.testing.assert_array_equal(resamples, stratified_resamples(FAULT_CLASS, 500, seed=3))
    assert not np.array_equal(resamples, stratified_resamples(FAULT_CLASS, 500, seed=4))
    # With replacement: some resample repeats an episode.
    assert any(len(set(row)) < row.size for row in resamples[:20])


def test_a_constant_score_has_a_zero_width_interval() -> None:
    values = np.where(FAULT_CLASS == 0, -0.1, 0.5)
    est = estimate(RANKING_METRIC, values, FAULT_CLASS, stratified_resamples(FAULT_CLASS, 200))
    assert est.value == pytest.approx(0.4)
    assert est.low == pytest.approx(0.4) and est.high == pytest.approx(0.4)
    assert est.standard_error == pytest.approx(0.0, abs=1e-12)


def test_the_interval_covers_the_truth_about_95_percent_of_the_time() -> None:
    """Draw many splits from a known distribution; the percentile interval should contain the
    true score in roughly 95 % of them (a loose check: 85 %..100 %)."""
    rng = np.random.default_rng(0)
    fault_class = np.repeat(np.arange(4), 30)
    true_means = np.array([-0.05, 0.6, 0.3, 0.8])  # class 0: the fault-free term
    truth = true_means[1:].mean() + true_means[0]
    covered = 0
    for trial in range(120):
        values = true_means[fault_class] + rng.normal(0, 0.3, fault_class.size)
        est = estimate(
            RANKING_METRIC, values, fault_class, stratified_resamples(fault_class, 400, seed=trial)
        )
        covered += est.low <= truth <= est.high
    assert 0.85 <= covered / 120 <= 1.0


def test_paired_difference_cancels_shared_episode_difficulty() -> None:
    rng = np.random.default_rng(1)
    difficulty = rng.normal(0, 0.4, FAULT_CLASS.size)  # shared by both rows
    a = 0.5 + difficulty
    b = a - 0.02  # a is better by exactly 0.02 on every faulty episode
    b[FAULT_CLASS == 0] = a[FAULT_CLASS == 0]
    resamples = stratified_resamples(FAULT_CLASS, 1000)
    paired = paired_difference(RANKING_METRIC, a, b, FAULT_CLASS, resamples)
    assert paired.value == pytest.approx(0.02)
    assert paired.low == pytest.approx(0.02) and paired.high == pytest.approx(0.02)
    assert paired.excludes_zero()
    # Unpaired, the same difference is lost in the episodes' spread.
    alone_a = estimate(RANKING_METRIC, a, FAULT_CLASS, resamples)
    assert alone_a.high - alone_a.low > 10 * 0.02
    same = paired_difference(RANKING_METRIC, a, a, FAULT_CLASS, resamples)
    assert same.value == same.low == same.high == 0.0 and not same.excludes_zero()
    with pytest.raises(ValueError, match="same episodes"):
        paired_difference(RANKING_METRIC, a, a[:-1], FAULT_CLASS, resamples)


def test_estimates_of_undefined_metrics_are_nan() -> None:
    values = np.full(FAULT_CLASS.size, np.nan)
    est = estimate(
        metric("t_dt_median"), values, FAULT_CLASS, stratified_resamples(FAULT_CLASS, 50)
    )
    assert np.isnan(est.value) and np.isnan(est.low) and np.isnan(est.standard_error)


def test_rank_intervals() -> None:
    # 0 beats everyone; 1 and 2 are tied; 3 is beaten by 0 and 1 but not by 2.
    better = np.zeros((4, 4), dtype=bool)
    better[0, 1:] = True
    better[1, 3] = True
    assert rank_intervals(better) == [(1, 1), (2, 3), (2, 4), (3, 4)]
    assert rank_intervals(np.zeros((3, 3), bool)) == [(1, 3)] * 3
    with pytest.raises(ValueError, match="irreflexive and antisymmetric"):
        rank_intervals(np.eye(2, dtype=bool))
    with pytest.raises(ValueError, match="square"):
        rank_intervals(np.zeros((2, 3), bool))


def test_bad_resample_requests() -> None:
    with pytest.raises(ValueError, match="n_resamples must be an int >= 1"):
        stratified_resamples(FAULT_CLASS, 0)
    with pytest.raises(ValueError, match="must be 1-D"):
        stratified_resamples(FAULT_CLASS[None, :])
