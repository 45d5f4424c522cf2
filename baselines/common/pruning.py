"""Optimal Brain Surgeon pruning (Hassibi & Stork, 1993) on the Gauss-Newton Hessian.

For a least-squares cost ``E = 0.5 * ||r(w)||^2`` at a minimum, removing weight ``q`` (setting
it to zero) and letting the others move optimally raises ``E`` by the *saliency*

    L_q = w_q^2 / (2 [H^-1]_qq),

with ``H = J^T J`` the Gauss-Newton Hessian; the optimal move of the remaining weights is
``delta w = -(w_q / [H^-1]_qq) H^-1 e_q``. :func:`obs_prune` removes the weight of least
saliency, applies that move, retrains briefly by Levenberg-Marquardt with the pruned weights
frozen at zero, and repeats while the validation error stays within a tolerance of the best
validation error seen so far. The Hessian is inverted exactly (fine for a few hundred weights),
with a small ridge because an over-parameterised net's ``J^T J`` is often singular.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch
from tqdm.auto import tqdm

from baselines.common.lm import JacobianFn, ResidualFn, jacobian, levenberg_marquardt

#: Ridge added to ``J^T J`` before inversion, relative to its mean diagonal.
RELATIVE_RIDGE = 1e-8


@dataclass(frozen=True)
class OBSStep:
    """One removal: the weight index, its saliency, the weights left and the errors after the
    brief retraining (``train_cost`` = 0.5 * SSE on the training set, ``validation_error`` =
    whatever ``validation_fn`` returns, e.g. an RMS error)."""

    removed: int
    saliency: float
    n_weights: int
    train_cost: float
    validation_error: float
    within_tolerance: bool


def _inverse_hessian(jac: torch.Tensor) -> torch.Tensor:
    hessian = jac.T @ jac
    ridge = RELATIVE_RIDGE * float(torch.diagonal(hessian).mean()) + 1e-300
    return torch.linalg.inv(hessian + ridge * torch.eye(hessian.shape[0], dtype=hessian.dtype))


def obs_saliencies(jac: torch.Tensor, weights: torch.Tensor) -> torch.Tensor:
    """OBS saliencies ``w_q^2 / (2 [H^-1]_qq)`` of the active weights.

    Args:
        jac: residual Jacobian w.r.t. the active weights, ``(N, p_active)``.
        weights: the active weights, ``(p_active,)``.
    """
    if jac.ndim != 2 or weights.shape != (jac.shape[1],):
        raise ValueError(
            f"jac must be (N, p) and weights (p,), got {tuple(jac.shape)} and "
            f"{tuple(weights.shape)}"
        )
    inverse = _inverse_hessian(jac)
    return weights**2 / (2.0 * torch.diagonal(inverse))


def obs_prune(
    residual_fn: ResidualFn,
    params: torch.Tensor,
    validation_fn: Callable[[torch.Tensor], float],
    *,
    mask: torch.Tensor | None = None,
    candidates: torch.Tensor | None = None,
    jacobian_fn: JacobianFn | None = None,
    retrain_iter: int = 10,
    tolerance: float = 0.02,
    min_weights: int = 1,
    max_removals: int | None = None,
    progress: bool = True,
    description: str = "OBS",
) -> tuple[torch.Tensor, torch.Tensor, list[OBSStep]]:
    """Prune ``params`` by OBS until the validation error rises too much.

    Args:
        residual_fn: training residuals ``(N,)`` of a parameter vector ``(p,)``.
        params: trained starting weights ``(p,)``.
        validation_fn: validation error of a parameter vector (lower is better).
        mask: weights still active (default: all); inactive ones stay frozen.
        candidates: weights that may be removed (default: all); e.g. leave biases out. The
            saliencies use the full Hessian of the active weights either way.
        jacobian_fn: optional Jacobian of ``residual_fn`` (see :func:`levenberg_marquardt`).
        retrain_iter: Levenberg-Marquardt iterations after each removal.
        tolerance: stop when the validation error exceeds ``(1 + tolerance)`` times the best
            validation error met so far (the unpruned net included); the net before that
            removal is returned.
        min_weights: never go below this many active candidate weights.
        max_removals: stop after this many removals (default: no limit).
        progress: show a tqdm bar (one tick per removal).

    Returns:
        ``(params, mask, steps)``: the last net within tolerance, its active-weight mask and
        every removal tried (the last one may be the rejected one).
    """
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    if retrain_iter < 0:
        raise ValueError(f"retrain_iter must be >= 0, got {retrain_iter}")
    p = params.numel()
    mask = torch.ones(p, dtype=torch.bool) if mask is None else mask.clone()
    candidates = torch.ones(p, dtype=torch.bool) if candidates is None else candidates
    if mask.shape != (p,) or candidates.shape != (p,):
        raise ValueError(f"mask and candidates must be bool tensors of shape ({p},)")
    limit = math.inf if max_removals is None else max_removals
    kept_params, kept_mask = params.detach().clone(), mask.clone()
    current = kept_params.clone()
    best_validation = validation_fn(current)
    steps: list[OBSStep] = []
    n_left = int((mask & candidates).sum())
    bar = tqdm(total=max(n_left - min_weights, 0), desc=description, disable=not progress)
    while int((mask & candidates).sum()) > min_weights and len(steps) < limit:
        free = torch.nonzero(mask).squeeze(1)
        jac = jacobian(residual_fn, current, jacobian_fn).detach()[:, free]
        inverse = _inverse_hessian(jac)
        weights = current[free]
        saliency = weights**2 / (2.0 * torch.diagonal(inverse))
        # Non-candidates (e.g. biases) take part in the Hessian but are never removed.
        ranked = torch.where(candidates[free], saliency, torch.full_like(saliency, math.inf))
        q_local = int(torch.argmin(ranked))
        q = int(free[q_local])
        # Optimal move of all active weights for w_q -> 0; w_q itself is set exactly to zero.
        move = -(weights[q_local] / inverse[q_local, q_local]) * inverse[:, q_local]
        current = current.clone()
        current[free] += move
        current[q] = 0.0
        mask[q] = False
        if retrain_iter:
            result = levenberg_marquardt(
                residual_fn, current, max_iter=retrain_iter, mask=mask, jacobian_fn=jacobian_fn
            )
            current, train_cost = result.params, result.cost
        else:
            r = residual_fn(current).detach()
            train_cost = 0.5 * float(r @ r)
        validation = validation_fn(current)
        ok = validation <= (1.0 + tolerance) * best_validation
        steps.append(
            OBSStep(q, float(saliency[q_local]), int(mask.sum()), train_cost, validation, ok)
        )
        bar.update(1)
        bar.set_postfix(weights=int(mask.sum()), val=f"{validation:.5f}")
        if not ok:
            break
        best_validation = min(best_validation, validation)
        kept_params, kept_mask = current.clone(), mask.clone()
    bar.close()
    return kept_params, kept_mask, steps
