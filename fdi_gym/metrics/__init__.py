"""Scoring of FDI decisions.

* :mod:`fdi_gym.metrics.indices` -- patan2007's per-episode indices (``t_dt``, ``r_fd``,
  ``r_td``, first alarm, isolation accuracy, ``r_ti``) over the benchmark zone.
* :mod:`fdi_gym.metrics.score` -- the benchmark's ranking score (windowed isolation credit,
  every false alarm charged), why it cannot be farmed, and the env reward aligned with it.
* :mod:`fdi_gym.metrics.registry` -- every metric as an object (name, direction, per-episode
  value, aggregate); the evaluator, the store and the board iterate over it.
* :mod:`fdi_gym.metrics.uncertainty` -- stratified and paired bootstrap, rank intervals.
"""

from __future__ import annotations

from fdi_gym.metrics.indices import (
    FLOAT_INDEX_KEYS,
    INDEX_KEYS,
    BenchmarkZone,
    concat_indices,
    episode_indices,
)
from fdi_gym.metrics.registry import (
    METRICS,
    RANKING_METRIC,
    Decisions,
    Metric,
    episode_values,
    summarise,
    summarise_values,
)
from fdi_gym.metrics.score import (
    RewardSchedule,
    RewardState,
    blind_policy_bound,
    episode_terms,
    step_rewards,
)

__all__ = [
    "FLOAT_INDEX_KEYS",
    "INDEX_KEYS",
    "METRICS",
    "RANKING_METRIC",
    "BenchmarkZone",
    "Decisions",
    "Metric",
    "RewardSchedule",
    "RewardState",
    "blind_policy_bound",
    "concat_indices",
    "episode_indices",
    "episode_terms",
    "episode_values",
    "step_rewards",
    "summarise",
    "summarise_values",
]
