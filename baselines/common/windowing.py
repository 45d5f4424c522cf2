"""Regressor construction for input-output models (NNARX) and sliding windows.

Convention (documented because off-by-one errors here silently ruin a model): sample ``k`` of
``outputs`` and ``inputs`` is what was observed at step ``k``. The NNARX regressor of target
``y(k)`` is

    [y(k-1), ..., y(k-n_a),  u(k-n_k), ..., u(k-n_k-n_b+1)]

with every input channel at each lag (lag-major: all channels of ``u(k-n_k)`` first). In the
fdi-gym envs the actuator commands observed at step ``k`` act on the interval ``k .. k+1``, so
``y(k)`` depends on ``u(k-1), u(k-2), ...``: the delay is ``n_k = 1``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray


def first_target_step(n_a: int, n_b: int, n_k: int) -> int:
    """First step ``k`` whose regressor is complete: ``max(n_a, n_k + n_b - 1)``."""
    return max(n_a, n_k + n_b - 1)


def lagged_regressors(
    outputs: NDArray[np.floating],
    inputs: NDArray[np.floating],
    n_a: int,
    n_b: int,
    n_k: int = 1,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """NNARX regressors of every complete step.

    Args:
        outputs: past outputs, ``(T,)`` or ``(T, n_y)``.
        inputs: inputs, ``(T, n_u)``.
        n_a: output lags (>= 0); ``n_b``: input lags (>= 0); ``n_k``: input delay (>= 0).

    Returns:
        ``(X, steps)``: ``X`` of shape ``(T - k0, n_a * n_y + n_b * n_u)`` and the target steps
        ``steps = k0 .. T-1`` they predict, with ``k0 = first_target_step(n_a, n_b, n_k)``.
    """
    for name, value in (("n_a", n_a), ("n_b", n_b), ("n_k", n_k)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise ValueError(f"{name} must be an int >= 0, got {value!r}")
    y = np.asarray(outputs, dtype=np.float64)
    u = np.asarray(inputs, dtype=np.float64)
    if y.ndim == 1:
        y = y[:, None]
    if y.ndim != 2 or u.ndim != 2 or y.shape[0] != u.shape[0]:
        raise ValueError(
            "outputs must be (T,) or (T, n_y) and inputs (T, n_u) with the same T, got "
            f"{np.shape(outputs)} and {np.shape(inputs)}"
        )
    n_steps = y.shape[0]
    k0 = first_target_step(n_a, n_b, n_k)
    if n_steps <= k0:
        raise ValueError(
            f"need more than {k0} samples for n_a={n_a}, n_b={n_b}, n_k={n_k}, got {n_steps}"
        )
    steps = np.arange(k0, n_steps)
    columns = [y[steps - lag] for lag in range(1, n_a + 1)]
    columns += [u[steps - lag] for lag in range(n_k, n_k + n_b)]
    return np.concatenate(columns, axis=1), steps


def regressor_names(
    output_names: Sequence[str], input_names: Sequence[str], n_a: int, n_b: int, n_k: int = 1
) -> list[str]:
    """Names of the columns of :func:`lagged_regressors`, e.g. ``"level1_m(k-1)"``."""
    names = [f"{n}(k-{lag})" for lag in range(1, n_a + 1) for n in output_names]
    names += [f"{n}(k-{lag})" for lag in range(n_k, n_k + n_b) for n in input_names]
    return names


def sliding_windows(signal: NDArray[np.floating], window: int) -> NDArray[np.floating]:
    """Read-only view of all windows of ``window`` consecutive samples, oldest first.

    ``signal`` ``(T, ...)`` gives ``(T - window + 1, window, ...)``; window ``i`` holds samples
    ``i .. i + window - 1``.
    """
    x = np.asarray(signal)
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 1:
        raise ValueError(f"window must be an int >= 1, got {window!r}")
    if x.ndim < 1 or x.shape[0] < window:
        raise ValueError(f"signal needs at least window={window} samples, got shape {x.shape}")
    view = np.lib.stride_tricks.sliding_window_view(x, window, axis=0)
    # sliding_window_view puts the window axis last; move it next to the sample axis.
    return np.moveaxis(view, -1, 1)
