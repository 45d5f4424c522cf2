"""How sure a score is: stratified bootstrap over episodes, paired comparisons, rank intervals.

* :func:`stratified_resamples` draws ``B`` resamples of a split's episodes *within each class*
  (fault-free included), so every resample has the split's class counts, as every split does.
  The generator is seeded, so the intervals on the board are the same on every render.
* :func:`estimate` gives a metric with its 95 % percentile interval and bootstrap standard
  error over those resamples.
* :func:`paired_difference` compares two detectors on the *same* episodes with the *same*
  resamples: episode difficulty is shared and cancels, so the interval is the one of the
  difference itself.
* :func:`rank_intervals` turns "significantly better" into ranks that tie where the data
  cannot tell rows apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from fdi_gym.metrics.registry import Metric

__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "CONFIDENCE",
    "Estimate",
    "estimate",
    "paired_difference",
    "rank_intervals",
    "stratified_resamples",
]

#: Resamples per interval. Measured on the reference runs of the 512-episode public test split
#: (``scripts/measure_split_size.py``): between bootstrap seeds the interval ends move by up to
#: 0.0015 with 2000 resamples, 0.0007 with 10000 (the third decimal by at most one), at 4-5 s
#: for ``python -m leaderboard show`` over both envs; the board is seeded, so it does not move
#: at all between renders.
BOOTSTRAP_RESAMPLES = 10000
#: Coverage of every interval.
CONFIDENCE = 0.95


@dataclass(frozen=True)
class Estimate:
    """A metric value with its bootstrap interval.

    Attributes:
        value: on the episodes as they are.
        low, high: the ``CONFIDENCE`` percentile interval over the resamples.
        standard_error: standard deviation over the resamples.
    """

    value: float
    low: float
    high: float
    standard_error: float

    def excludes_zero(self) -> bool:
        """The interval lies strictly on one side of 0."""
        return self.low > 0.0 or self.high < 0.0


def stratified_resamples(
    fault_class: ArrayLike, n_resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0
) -> np.ndarray:
    """``(n_resamples, n_episodes)`` episode positions; column ``j`` of every resample holds an
    episode of the same class as episode ``j`` (drawn with replacement within the class), so a
    resample keeps the class layout and any metric's ``aggregate`` applies to
    ``values[..., resamples]`` unchanged."""
    fc = np.asarray(fault_class)
    if fc.ndim != 1:
        raise ValueError(f"fault_class must be 1-D (one class per episode), got {fc.shape}")
    if (
        isinstance(n_resamples, bool)
        or not isinstance(n_resamples, (int, np.integer))
        or n_resamples < 1
    ):
        raise ValueError(f"n_resamples must be an int >= 1, got {n_resamples!r}")
    rng = np.random.default_rng(seed)
    out = np.empty((int(n_resamples), fc.size), dtype=np.int64)
    for c in np.unique(fc):
        positions = np.flatnonzero(fc == c)
        out[:, positions] = positions[
            rng.integers(0, positions.size, size=(int(n_resamples), positions.size))
        ]
    return out


def _estimate(value: float, samples: np.ndarray, confidence: float) -> Estimate:
    defined = samples[~np.isnan(samples)]
    if np.isnan(value) or defined.size == 0:
        return Estimate(float(value), float("nan"), float("nan"), float("nan"))
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(defined, [tail, 100.0 - tail])
    spread = float(np.std(defined, ddof=1)) if defined.size > 1 else 0.0
    return Estimate(float(value), float(low), float(high), spread)


def _as_values(values: ArrayLike) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in np.atleast_1d(values)], dtype=np.float64)


def estimate(
    metric: Metric,
    values: ArrayLike,
    fault_class: ArrayLike,
    resamples: np.ndarray,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """``metric`` of per-episode ``values`` (None or NaN where undefined) with its interval
    over ``resamples`` (:func:`stratified_resamples` of the same ``fault_class``)."""
    vals, fc = _as_values(values), np.asarray(fault_class)
    value = float(metric.aggregate(vals, fc))
    return _estimate(value, np.asarray(metric.aggregate(vals[resamples], fc)), confidence)


def paired_difference(
    metric: Metric,
    values_a: ArrayLike,
    values_b: ArrayLike,
    fault_class: ArrayLike,
    resamples: np.ndarray,
    confidence: float = CONFIDENCE,
) -> Estimate:
    """``metric(a) - metric(b)`` on the same episodes (index ``j`` is the same episode in
    both), bootstrapped with the same resamples for both."""
    a, b, fc = _as_values(values_a), _as_values(values_b), np.asarray(fault_class)
    if a.shape != b.shape:
        raise ValueError(f"paired values need the same episodes: shapes {a.shape} and {b.shape}")
    value = float(metric.aggregate(a, fc) - metric.aggregate(b, fc))
    samples = np.asarray(metric.aggregate(a[resamples], fc) - metric.aggregate(b[resamples], fc))
    return _estimate(value, samples, confidence)


def rank_intervals(better: ArrayLike) -> list[tuple[int, int]]:
    """Rank ranges from a significance matrix.

    ``better[i, j]`` is True when row ``i`` is significantly better than row ``j``. Row ``i``
    ranks from ``1 + (rows significantly better than i)`` to ``(rows not significantly worse
    than i, itself included)``; ``lo == hi`` is a single rank.
    """
    matrix = np.asarray(better, dtype=bool)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1]:
        raise ValueError(f"better must be a square matrix, got shape {matrix.shape}")
    if np.any(np.diag(matrix)) or np.any(matrix & matrix.T):
        raise ValueError(
            "better must be irreflexive and antisymmetric (no row better than "
            "itself, no pair better than each other)"
        )
    n = matrix.shape[0]
    return [(1 + int(matrix[:, i].sum()), n - int(matrix[i, :].sum())) for i in range(n)]
