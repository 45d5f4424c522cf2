"""What the reproduction reports share: JSON-safe values, the wall-time line, the information
bound.

Every file a report writes is a function of the committed weights, the code and the machine's
floating-point kernels (BLAS picks its kernel by CPU: the last bits of a float may differ
between machines), except one line of its Markdown: the wall time of the regeneration
(measured, so it differs from run to run). That line starts with :data:`WALL_TIME_PREFIX`;
``python -m baselines.report --check`` masks it (:func:`mask_wall_time`) and compares
everything else by :mod:`baselines.common.regeneration`'s rule (floats to a stated tolerance,
the rest exactly).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

WALL_TIME_PREFIX = "Regeneration wall time:"
_WALL_TIME_LINE = re.compile(rf"^{re.escape(WALL_TIME_PREFIX)}.*$", re.MULTILINE)


def wall_time_line(seconds: float, what: str) -> str:
    """The one line of a report that is not reproducible: how long ``what`` took."""
    return (
        f"{WALL_TIME_PREFIX} {seconds:.0f} s for {what} (measured on the machine that "
        "generated this file; the only line that differs between regenerations)."
    )


def mask_wall_time(text: str) -> str:
    """``text`` with its wall-time line replaced by the bare prefix."""
    return _WALL_TIME_LINE.sub(WALL_TIME_PREFIX, text)


def json_safe(obj: Any) -> Any:
    """JSON-safe copy: NaN/inf -> None, numpy scalars and arrays -> Python, keys -> str."""
    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        return None if not math.isfinite(float(obj)) else float(obj)
    return obj


def binary_divergence(beta: float, alpha: float) -> float:
    """``d(beta || alpha)``, the Kullback-Leibler divergence (nats) between Bernoulli(beta) and
    Bernoulli(alpha)."""

    def term(p: float, q: float) -> float:
        return 0.0 if p == 0.0 else p * math.log(p / q)

    return term(beta, alpha) + term(1.0 - beta, 1.0 - alpha)


def detection_probability_bound(information_nats: float, false_alarm_probability: float) -> float:
    """The highest probability with which ANY test can raise an alarm in a window, given that
    it alarms with probability ``false_alarm_probability`` in the same window without the fault
    and that the fault carries ``information_nats`` of Kullback-Leibler divergence over the
    window: the largest ``beta >= alpha`` with ``d(beta || alpha) <= information`` (the
    data-processing inequality: a test is a function of the data, so its Bernoulli outcome
    cannot carry more divergence than the data). Not asymptotic, and exact for the information
    it is given; solved by bisection. The bound is only as good as ``information_nats``: the
    divergence of the data the test sees. Summing per-step divergences gives it only for
    independent steps (true of i.i.d. sensor noise, not of a one-step predictor's residual,
    :func:`lag1_autocorrelation`)."""
    alpha = float(false_alarm_probability)
    if not 0.0 < alpha < 1.0:
        raise ValueError(f"false_alarm_probability must be in (0, 1), got {alpha!r}")
    if not information_nats >= 0.0:
        raise ValueError(f"information_nats must be >= 0, got {information_nats!r}")
    if binary_divergence(1.0, alpha) <= information_nats:
        return 1.0
    low, high = alpha, 1.0
    for _ in range(100):
        mid = 0.5 * (low + high)
        if binary_divergence(mid, alpha) <= information_nats:
            low = mid
        else:
            high = mid
    return low


def lag1_autocorrelation(residuals: np.ndarray) -> np.ndarray:
    """Lag-1 autocorrelation of each column of ``residuals`` ``(T,)`` or ``(T, n)``, over the
    pairs of consecutive steps that are both finite (an abstained step, NaN, breaks a pair).

    Why a report needs it: summing per-step Kullback-Leibler divergences, and Lorden's
    ln(ARL0) / KL delay, assume independent residuals; a one-step predictor's residual carries
    the noise of its lagged inputs, so it is correlated from step to step.
    """
    r = np.asarray(residuals, dtype=np.float64)
    r = r[:, None] if r.ndim == 1 else r
    out = np.empty(r.shape[1])
    for j in range(r.shape[1]):
        a, b = r[:-1, j], r[1:, j]
        ok = np.isfinite(a) & np.isfinite(b)
        out[j] = float(np.corrcoef(a[ok], b[ok])[0, 1]) if ok.sum() > 2 else math.nan
    return out
