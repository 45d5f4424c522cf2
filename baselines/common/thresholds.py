"""Detection thresholds from a fault-free residual distribution.

A residual ``r`` fires when it leaves ``[low, high]``. With ``low`` and ``high`` the
``alpha / 2`` and ``1 - alpha / 2`` empirical quantiles of fault-free residuals, each residual
fires on a fraction ``alpha`` of fault-free steps (its per-step false-alarm probability), with
no assumption on the shape of the distribution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class ResidualThresholds:
    """Per-residual acceptance intervals ``[low[i], high[i]]`` and the false-alarm probability
    ``false_alarm`` they were chosen for."""

    low: NDArray[np.float64]
    high: NDArray[np.float64]
    false_alarm: float

    def fires(self, residuals: ArrayLike) -> NDArray[np.bool_]:
        """Which residuals are outside their interval; ``residuals`` ``(..., n_residuals)``.
        NaN residuals (no prediction yet) never fire."""
        r = np.asarray(residuals, dtype=np.float64)
        if r.shape[-1:] != self.low.shape:
            raise ValueError(
                f"residuals must end with {self.low.shape[0]} residual(s), got shape {r.shape}"
            )
        with np.errstate(invalid="ignore"):
            return (r < self.low) | (r > self.high)


def fit_thresholds(residuals: ArrayLike, false_alarm: float = 0.01) -> ResidualThresholds:
    """Two-sided thresholds at the ``false_alarm / 2`` and ``1 - false_alarm / 2`` quantiles.

    Args:
        residuals: fault-free residuals ``(N,)`` or ``(N, n_residuals)``; NaNs are ignored.
        false_alarm: per-step, per-residual false-alarm probability in (0, 1).
    """
    if not 0.0 < false_alarm < 1.0:
        raise ValueError(f"false_alarm must be in (0, 1), got {false_alarm!r}")
    r = np.asarray(residuals, dtype=np.float64)
    if r.ndim == 1:
        r = r[:, None]
    if r.ndim != 2:
        raise ValueError(f"residuals must be (N,) or (N, n_residuals), got shape {r.shape}")
    n_finite = np.isfinite(r).sum(axis=0)
    if np.any(n_finite * false_alarm / 2 < 1):
        raise ValueError(
            f"too few fault-free residuals ({int(n_finite.min())}) to place a "
            f"{false_alarm / 2:g} tail quantile: need at least {int(np.ceil(2 / false_alarm))}"
        )
    low = np.nanquantile(r, false_alarm / 2, axis=0)
    high = np.nanquantile(r, 1.0 - false_alarm / 2, axis=0)
    return ResidualThresholds(low, high, float(false_alarm))


def false_alarm_rate(residuals: ArrayLike, thresholds: ResidualThresholds) -> NDArray[np.float64]:
    """Empirical share of (non-NaN) steps on which each residual fires."""
    r = np.asarray(residuals, dtype=np.float64)
    if r.ndim == 1:
        r = r[:, None]
    fires = thresholds.fires(r)
    return fires.sum(axis=0) / np.isfinite(r).sum(axis=0)
