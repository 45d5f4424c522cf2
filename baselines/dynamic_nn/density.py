"""Density shaping of a residual and its threshold, patan2007 eqs. (19)-(22).

A single logistic unit ``y = 1 / (1 + exp(-(w x + b)))`` (19) trained on fault-free residuals
by Bell and Sejnowski's (1995) on-line entropy maximisation, ``dw = 1/w + x (1 - 2y)`` (20)
and ``db = 1 - 2y`` (21), makes ``q(x) = |dy/dx| = |w| y (1 - y)`` an estimate of the residual's
density. (The extracted text of eq. (20) reads ``x (1 + 2y)``; Bell and Sejnowski's rule, which
maximises the entropy and matches eq. (21), has ``1 - 2y``.) At significance level ``alpha`` the
density threshold is ``T_q = |0.5 alpha (1 - 0.5 alpha) w|`` (22): ``q(x) < T_q`` exactly when
``y`` is below ``alpha/2`` or above ``1 - alpha/2``, i.e. ``x`` outside the cut-off values
``x_l, x_r``.

Ours: the unit is trained on ``x / scale`` with ``scale`` the residuals' standard deviation (a
reparametrisation: one learning rate then fits any residual size), and ``w``, ``b`` are
converted back to residual units afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class DensityShaper:
    """A trained logistic unit in residual units (``w`` in 1/V, ``b``) and ``alpha``."""

    w: float
    b: float
    alpha: float = 0.05

    @property
    def threshold(self) -> float:
        """``T_q`` of eq. (22), in the density's units (1/V)."""
        return abs(0.5 * self.alpha * (1.0 - 0.5 * self.alpha) * self.w)

    @property
    def cutoffs(self) -> tuple[float, float]:
        """``(x_l, x_r)``: the residuals (V) at which ``q`` equals ``T_q``."""
        edge = np.log((1.0 - 0.5 * self.alpha) / (0.5 * self.alpha))
        ends = sorted(((-edge - self.b) / self.w, (edge - self.b) / self.w))
        return float(ends[0]), float(ends[1])

    def density(self, x: ArrayLike) -> NDArray[np.float64]:
        """``q(x) = |w| y (1 - y)`` (1/V) of residuals ``x`` (V)."""
        u = self.w * np.asarray(x, dtype=np.float64) + self.b
        y = 0.5 * (1.0 + np.tanh(0.5 * u))  # the logistic, without overflow
        return np.abs(self.w) * y * (1.0 - y)

    def exceeds(self, x: ArrayLike) -> NDArray[np.bool_]:
        """Is the residual beyond the threshold (``q(x) < T_q``)? NaN never exceeds."""
        x = np.asarray(x, dtype=np.float64)
        low, high = self.cutoffs
        with np.errstate(invalid="ignore"):
            return (x < low) | (x > high)


def train_density(
    residuals: ArrayLike,
    rng: np.random.Generator,
    *,
    n_steps: int = 100_000,
    learning_rate: float = 0.01,
    alpha: float = 0.05,
) -> DensityShaper:
    """Bell-Sejnowski on-line training, eqs. (20)-(21), for ``n_steps`` samples drawn (with
    replacement, by ``rng``) from the finite fault-free ``residuals`` (V)."""
    r = np.asarray(residuals, dtype=np.float64).ravel()
    r = r[np.isfinite(r)]
    if r.size < 2:
        raise ValueError(f"need at least 2 finite residuals, got {r.size}")
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    scale = float(np.std(r))
    if scale <= 0:
        raise ValueError("the residuals are constant: no density to shape")
    x = r[rng.integers(0, r.size, n_steps)] / scale
    w, b = 1.0, 0.0
    for xk in x:
        y = 1.0 / (1.0 + np.exp(-(w * xk + b)))
        w += learning_rate * (1.0 / w + xk * (1.0 - 2.0 * y))
        b += learning_rate * (1.0 - 2.0 * y)
    return DensityShaper(w / scale, b, alpha)
