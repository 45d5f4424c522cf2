"""Levenberg-Marquardt least squares on torch, Jacobians by :func:`torch.func.jacrev`.

Minimises ``0.5 * ||r(theta)||^2`` for a residual function ``r: (p,) -> (N,)``. Each iteration
builds the Jacobian ``J = dr/dtheta`` (``N x p``), the Gauss-Newton Hessian ``H = J^T J`` and
the gradient ``g = J^T r``, and tries the damped step ``(H + mu I) delta = -g``: a step that
lowers the cost is taken and ``mu`` shrinks (towards Gauss-Newton), a step that does not is
refused and ``mu`` grows (towards gradient descent), as in Marquardt (1963) and the NNSYSID
toolbox the NNARX papers of the time used. A boolean ``mask`` freezes parameters (pruned
weights stay exactly where they are, usually at zero): their Jacobian columns are dropped.

Forward-mode Jacobians cost ``p`` forward passes (vectorised by ``torch.func``), which beats
reverse mode for the small nets here (``p`` of a few hundred, ``N`` of thousands).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import torch
from torch.func import grad, jacrev, vmap

ResidualFn = Callable[[torch.Tensor], torch.Tensor]
JacobianFn = Callable[[torch.Tensor], torch.Tensor]


@dataclass
class LMResult:
    """Outcome of :func:`levenberg_marquardt`.

    Attributes:
        params: final parameters ``(p,)`` (frozen entries untouched).
        cost: final ``0.5 * sum(r^2)``.
        n_iter: Jacobian evaluations done.
        stop_reason: ``"tolerance"`` (relative decrease below ``rel_tol``), ``"gradient"``,
            ``"damping"`` (``mu`` exceeded ``mu_max``: no descent step found) or
            ``"max_iter"``.
        cost_history: cost after every iteration, starting with the initial cost.
    """

    params: torch.Tensor
    cost: float
    n_iter: int
    stop_reason: str
    cost_history: list[float] = field(default_factory=list)


def jacobian(
    residual_fn: ResidualFn, params: torch.Tensor, jacobian_fn: JacobianFn | None = None
) -> torch.Tensor:
    """``dr/dtheta`` at ``params``, shape ``(N, p)``: ``jacobian_fn(params)`` if given, else
    reverse mode through the whole residual function (``jacrev``: forward mode, ``jacfwd``,
    loads torch's forward-AD decompositions through the deprecated ``torch.jit.script``)."""
    if jacobian_fn is not None:
        return jacobian_fn(params)
    return jacrev(residual_fn)(params)


def per_sample_residuals(
    model_fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
    inputs: torch.Tensor,
    targets: torch.Tensor,
) -> tuple[ResidualFn, JacobianFn]:
    """Residual and Jacobian functions for a static model fitted sample by sample.

    ``model_fn(params, x)`` maps parameters ``(p,)`` and ONE input row ``x`` to a scalar
    prediction (``targets`` ``(N,)``) or to ``n_out`` predictions (``targets`` ``(N, n_out)``).
    The residuals are ``model(x_n) - y_n``, flattened sample-major; the Jacobian rows are
    per-sample derivatives from ``vmap(grad(...))`` (scalar) or ``vmap(jacrev(...))`` (several
    outputs). Each row then needs one backward pass of one sample: about 20x faster than
    :func:`torch.func.jacfwd` through the batched model for a 185-weight net on 5000 samples,
    and about 90x faster than :func:`torch.func.jacrev` through it for the 174-weight
    classifier of ``baselines.dynamic_nn`` on 1100 samples x 4 outputs (which builds one
    backward pass of the whole batch per residual); the Jacobians are the same numbers.
    """
    if inputs.shape[0] != targets.shape[0] or targets.ndim not in (1, 2):
        raise ValueError(
            f"inputs (N, ...) and targets (N,) or (N, n_out) must share N, got "
            f"{tuple(inputs.shape)} and {tuple(targets.shape)}"
        )
    batched = vmap(model_fn, in_dims=(None, 0))
    derivative = grad(model_fn) if targets.ndim == 1 else jacrev(model_fn)
    per_sample = vmap(derivative, in_dims=(None, 0))

    def residual_fn(params: torch.Tensor) -> torch.Tensor:
        return (batched(params, inputs) - targets).reshape(-1)

    def jacobian_fn(params: torch.Tensor) -> torch.Tensor:
        return per_sample(params, inputs).reshape(-1, params.shape[0])

    return residual_fn, jacobian_fn


def levenberg_marquardt(
    residual_fn: ResidualFn,
    params0: torch.Tensor,
    *,
    max_iter: int = 100,
    mask: torch.Tensor | None = None,
    jacobian_fn: JacobianFn | None = None,
    mu0: float = 1e-3,
    mu_factor: float = 10.0,
    mu_max: float = 1e10,
    rel_tol: float = 1e-9,
    grad_tol: float = 1e-12,
) -> LMResult:
    """Minimise ``0.5 * ||residual_fn(theta)||^2`` from ``params0`` by Levenberg-Marquardt.

    Args:
        residual_fn: maps a 1-D parameter tensor ``(p,)`` to residuals ``(N,)``; must be
            traceable by ``torch.func`` (pure torch ops, no in-place writes to its input).
        params0: starting point ``(p,)``, floating point (float64 recommended).
        max_iter: at most this many Jacobian evaluations (the iteration budget).
        mask: optional bool ``(p,)``; ``False`` entries are frozen.
        jacobian_fn: optional ``(p,) -> (N, p)`` Jacobian of ``residual_fn`` (e.g. from
            :func:`per_sample_residuals`); default: :func:`torch.func.jacrev`.
        mu0: initial damping; ``mu_factor``: its multiplier on a refused step and divisor on
            an accepted one; ``mu_max``: give up when the damping exceeds it.
        rel_tol: stop when an accepted step lowers the cost by less than ``rel_tol * cost``.
        grad_tol: stop when the largest gradient entry is below it.

    Returns:
        An :class:`LMResult`.
    """
    if params0.ndim != 1 or not params0.is_floating_point():
        raise ValueError(
            f"params0 must be a 1-D floating-point tensor, got shape {tuple(params0.shape)} "
            f"and dtype {params0.dtype}"
        )
    if max_iter < 0:
        raise ValueError(f"max_iter must be >= 0, got {max_iter}")
    if not (mu0 > 0 and mu_factor > 1 and mu_max > mu0):
        raise ValueError(
            f"need mu0 > 0, mu_factor > 1 and mu_max > mu0, got mu0={mu0}, "
            f"mu_factor={mu_factor}, mu_max={mu_max}"
        )
    p = params0.numel()
    if mask is None:
        mask = torch.ones(p, dtype=torch.bool)
    elif mask.shape != (p,) or mask.dtype != torch.bool:
        raise ValueError(
            f"mask must be a bool tensor of shape ({p},), got {mask.dtype} {tuple(mask.shape)}"
        )
    free = torch.nonzero(mask).squeeze(1)
    params = params0.detach().clone()
    residual = residual_fn(params).detach()
    cost = 0.5 * float(residual @ residual)
    history = [cost]
    mu = mu0
    stop_reason = "max_iter"
    n_iter = 0
    eye = torch.eye(free.numel(), dtype=params.dtype)
    while n_iter < max_iter:
        n_iter += 1
        jac = jacobian(residual_fn, params, jacobian_fn).detach()[:, free]
        grad = jac.T @ residual
        if grad.numel() == 0 or float(grad.abs().max()) < grad_tol:
            stop_reason = "gradient"
            break
        hessian = jac.T @ jac
        accepted = False
        while mu <= mu_max:
            step = torch.linalg.solve(hessian + mu * eye, -grad)
            trial = params.clone()
            trial[free] += step
            trial_residual = residual_fn(trial).detach()
            trial_cost = 0.5 * float(trial_residual @ trial_residual)
            if trial_cost < cost:
                accepted = True
                break
            mu *= mu_factor
        if not accepted:
            stop_reason = "damping"
            history.append(cost)
            break
        decrease = cost - trial_cost
        params, residual, cost = trial, trial_residual, trial_cost
        history.append(cost)
        mu = max(mu / mu_factor, 1e-15)
        if decrease < rel_tol * max(cost, 1e-300):
            stop_reason = "tolerance"
            break
    return LMResult(params, cost, n_iter, stop_reason, history)
