"""Adaptive random search (ARS) of Walter and Pronzato (1996), patan2007 eqs. (10)-(12).

The basic algorithm (10): ``theta_{k+1} = theta_k + r_k``, ``r_k ~ N(0, sigma^2 I)``, kept only
when it lowers the cost and is admissible. One ARS *cycle* alternates two phases:

* variance selection: from the same starting point, the basic algorithm runs with each
  ``sigma_i = 10^-i sigma_0`` (eq. 11, i = 1..4) for ``100 // i`` iterations (more trials for the
  larger variances); the ``sigma_i`` reaching the lowest cost wins;
* variance exploitation: from the best point found, the basic algorithm runs 100 iterations
  with the winning ``sigma_i``.

patan2007 trains "for 100 steps using the ARS algorithm with sigma_0 = 0.1"; we read a step
as one cycle (308 cost evaluations), so 100 steps = 30 800 evaluations. The optional stop when
``sigma_4`` has been selected ``stop_after_sigma4`` times (stuck in a local minimum) is off by
default.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

CostFn = Callable[[NDArray[np.float64]], float]


@dataclass
class ARSResult:
    """Outcome of :func:`adaptive_random_search`: best parameters, their cost, the cost after
    every cycle (starting with the initial cost), the selected variance index per cycle and
    the number of cost evaluations."""

    params: NDArray[np.float64]
    cost: float
    cost_history: list[float] = field(default_factory=list)
    selected: list[int] = field(default_factory=list)
    n_evaluations: int = 0


def _basic(
    cost_fn: CostFn,
    theta: NDArray[np.float64],
    cost: float,
    sigma: float,
    n_iter: int,
    rng: np.random.Generator,
    admissible: Callable[[NDArray[np.float64]], bool] | None,
):
    for _ in range(n_iter):
        trial = theta + sigma * rng.standard_normal(theta.shape[0])
        if admissible is not None and not admissible(trial):
            continue
        trial_cost = cost_fn(trial)
        if trial_cost < cost:
            theta, cost = trial, trial_cost
    return theta, cost


def adaptive_random_search(
    cost_fn: CostFn,
    params0: NDArray[np.float64],
    rng: np.random.Generator,
    *,
    n_cycles: int = 100,
    sigma0: float = 0.1,
    n_variances: int = 4,
    exploitation_iter: int = 100,
    selection_budget: int = 100,
    admissible: Callable[[NDArray[np.float64]], bool] | None = None,
    stop_after_sigma4: int | None = None,
    progress: Callable[[int, float], None] | None = None,
) -> ARSResult:
    """Minimise ``cost_fn`` from ``params0`` by ARS (see the module docstring).

    Args:
        cost_fn: maps parameters ``(p,)`` to a float cost.
        params0: admissible starting point ``(p,)``.
        rng: the only source of randomness (same generator state -> same result).
        n_cycles: ARS cycles (selection + exploitation).
        sigma0: initial spread of eq. (12); ``sigma_i = 10^-i sigma0`` for i = 1..n_variances.
        exploitation_iter: iterations of the exploitation phase.
        selection_budget: ``sigma_i`` gets ``selection_budget // i`` iterations.
        admissible: optional constraint test; inadmissible trials are rejected unevaluated.
        stop_after_sigma4: stop once the smallest variance has won this many cycles.
        progress: optional callback ``(cycle, cost)`` after each cycle (e.g. a tqdm update).
    """
    if n_cycles < 0 or sigma0 <= 0 or n_variances < 1:
        raise ValueError(
            f"need n_cycles >= 0, sigma0 > 0, n_variances >= 1, got {n_cycles}, "
            f"{sigma0}, {n_variances}"
        )
    theta = np.array(params0, dtype=np.float64)
    if theta.ndim != 1:
        raise ValueError(f"params0 must be 1-D, got shape {theta.shape}")
    if admissible is not None and not admissible(theta):
        raise ValueError("params0 is not admissible")
    evaluations = 0

    def counted(p: NDArray[np.float64]) -> float:
        nonlocal evaluations
        evaluations += 1
        return float(cost_fn(p))

    cost = counted(theta)
    result = ARSResult(theta, cost, [cost])
    smallest_wins = 0
    for cycle in range(n_cycles):
        best_i, best_theta, best_cost = 0, theta, cost
        for i in range(1, n_variances + 1):
            cand, cand_cost = _basic(
                counted, theta, cost, 10.0**-i * sigma0, selection_budget // i, rng, admissible
            )
            if cand_cost < best_cost or best_i == 0:
                best_i, best_theta, best_cost = i, cand, cand_cost
        theta, cost = _basic(
            counted,
            best_theta,
            best_cost,
            10.0**-best_i * sigma0,
            exploitation_iter,
            rng,
            admissible,
        )
        result.cost_history.append(cost)
        result.selected.append(best_i)
        if progress is not None:
            progress(cycle, cost)
        smallest_wins += best_i == n_variances
        if stop_after_sigma4 is not None and smallest_wins >= stop_after_sigma4:
            break
    result.params, result.cost, result.n_evaluations = theta, cost, evaluations
    return result
