"""Tests for baselines.common: Levenberg-Marquardt, OBS pruning, regressors, thresholds."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from torch.func import jacrev  # noqa: E402

from baselines.common import (  # noqa: E402
    deterministic_torch,
    false_alarm_rate,
    fit_thresholds,
    lagged_regressors,
    levenberg_marquardt,
    obs_prune,
    obs_saliencies,
    per_sample_residuals,
    sliding_windows,
)
from baselines.common.windowing import regressor_names  # noqa: E402

pytestmark = pytest.mark.extras


def tiny_net(params: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """2 inputs -> 2 tanh units -> 1 linear output; 9 weights."""
    w1 = params[:4].reshape(2, 2)
    b1 = params[4:6]
    w2 = params[6:8]
    return torch.tanh(x @ w1.T + b1) @ w2 + params[8]


@pytest.fixture
def tiny_problem():
    gen = deterministic_torch(0)
    x = torch.rand(200, 2, generator=gen, dtype=torch.float64) * 4 - 2
    true = torch.tensor([1.5, -1.0, 0.5, 2.0, 0.3, -0.2, 1.2, -0.8, 0.1], dtype=torch.float64)
    y = tiny_net(true, x)
    start = true + 0.5 * (torch.rand(9, generator=gen, dtype=torch.float64) - 0.5)
    return x, y, start


def test_lm_fits_known_net_much_faster_than_gradient_descent(tiny_problem):
    x, y, start = tiny_problem

    def residual(p):
        return tiny_net(p, x) - y

    result = levenberg_marquardt(residual, start, max_iter=50, rel_tol=0.0)
    assert result.cost < 1e-20
    assert result.cost_history[0] > 1e-2
    # Gradient descent with the largest stable fixed step (1 / largest eigenvalue of J^T J at
    # the start) over the same number of iterations gets nowhere near.
    p = start.clone()
    jac = jacrev(residual)(p)
    step = 1.0 / float(torch.linalg.eigvalsh(jac.T @ jac).max())
    for _ in range(50):
        r = residual(p)
        p = p - step * (jacrev(residual)(p).T @ r)
    gd_cost = 0.5 * float(residual(p) @ residual(p))
    assert gd_cost > 1e6 * result.cost
    assert result.cost_history == sorted(result.cost_history, reverse=True)  # monotone


def test_lm_mask_freezes_parameters_and_per_sample_jacobian_matches(tiny_problem):
    x, y, start = tiny_problem
    residual_fn, jacobian_fn = per_sample_residuals(lambda p, xi: tiny_net(p, xi[None])[0], x, y)
    assert torch.allclose(jacobian_fn(start), jacrev(residual_fn)(start), atol=1e-12)
    mask = torch.ones(9, dtype=torch.bool)
    mask[[0, 8]] = False
    result = levenberg_marquardt(
        residual_fn, start, max_iter=20, mask=mask, jacobian_fn=jacobian_fn
    )
    assert result.params[0] == start[0] and result.params[8] == start[8]
    assert result.cost < result.cost_history[0]


def test_per_sample_jacobian_of_a_multi_output_model_matches_jacrev(tiny_problem):
    x, _, start = tiny_problem

    def two_outputs(p: torch.Tensor, xi: torch.Tensor) -> torch.Tensor:
        return torch.stack([tiny_net(p, xi[None])[0], torch.sin(tiny_net(p, xi[None])[0])])

    targets = torch.zeros(len(x), 2, dtype=torch.float64)
    residual_fn, jacobian_fn = per_sample_residuals(two_outputs, x, targets)
    assert residual_fn(start).shape == (2 * len(x),)  # sample-major
    assert torch.allclose(residual_fn(start)[1::2], torch.sin(residual_fn(start)[::2]))
    assert torch.allclose(jacobian_fn(start), jacrev(residual_fn)(start), atol=1e-12)
    with pytest.raises(ValueError, match=r"\(N, n_out\)"):
        per_sample_residuals(two_outputs, x, torch.zeros(len(x), 2, 1, dtype=torch.float64))


def test_lm_rejects_bad_arguments():
    with pytest.raises(ValueError, match="1-D floating-point"):
        levenberg_marquardt(lambda p: p, torch.zeros(2, 2, dtype=torch.float64))
    with pytest.raises(ValueError, match="mask must be a bool"):
        levenberg_marquardt(
            lambda p: p, torch.zeros(3, dtype=torch.float64), mask=torch.ones(2, dtype=torch.bool)
        )


def linear_problem(seed: int, n: int = 400):
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(n, 4))
    base[:, 2] += 0.7 * base[:, 0]  # correlated columns: OBS must use the full Hessian
    true = np.array([1.0, -2.0, 0.0, 0.5])
    y = base @ true + 0.05 * rng.normal(size=n)
    return torch.tensor(base), torch.tensor(y)


def test_obs_removes_the_truly_zero_weight_and_then_stops():
    x, y = linear_problem(1)
    xv, yv = linear_problem(2)

    def residual(p):
        return x @ p - y

    fit = levenberg_marquardt(residual, torch.zeros(4, dtype=torch.float64), max_iter=20)
    saliency = obs_saliencies(jacrev(residual)(fit.params), fit.params)
    assert int(torch.argmin(saliency)) == 2

    def validation(p):
        return float((xv @ p - yv).pow(2).mean().sqrt())

    params, mask, steps = obs_prune(
        residual, fit.params, validation, retrain_iter=3, tolerance=0.05, progress=False
    )
    assert mask.tolist() == [True, True, False, True]
    assert params[2] == 0.0
    assert steps[0].removed == 2 and steps[0].within_tolerance
    assert not steps[-1].within_tolerance  # the next removal broke the tolerance
    assert len(steps) == 2


def test_obs_candidates_and_max_removals():
    x, y = linear_problem(3)

    def residual(p):
        return x @ p - y

    fit = levenberg_marquardt(residual, torch.zeros(4, dtype=torch.float64), max_iter=20)
    candidates = torch.tensor([True, True, False, True])
    _, mask, steps = obs_prune(
        residual,
        fit.params,
        lambda p: 1.0,
        candidates=candidates,
        retrain_iter=0,
        max_removals=2,
        progress=False,
    )
    assert len(steps) == 2
    assert bool(mask[2])  # the zero weight was not a candidate
    assert all(s.removed != 2 for s in steps)


def test_thresholds_give_the_requested_false_alarm_rate_on_gaussian_data():
    rng = np.random.default_rng(0)
    scales = np.array([0.01, 0.03])
    fit_data = rng.normal(size=(200_000, 2)) * scales
    fresh = rng.normal(size=(200_000, 2)) * scales
    thresholds = fit_thresholds(fit_data, 0.01)
    rate = false_alarm_rate(fresh, thresholds)
    # Binomial std of the rate is 2.2e-4; allow 4.5 of them.
    np.testing.assert_allclose(rate, 0.01, atol=1e-3)
    # Two-sided: half the alarms on each side, limits near +-2.576 sigma (the 0.5 % quantile
    # of 200k samples has a standard error of about 0.034 sigma).
    np.testing.assert_allclose(thresholds.high / scales, 2.576, atol=0.12)
    np.testing.assert_allclose(thresholds.low / scales, -2.576, atol=0.12)
    low_side = (fresh < thresholds.low).mean(axis=0)
    np.testing.assert_allclose(low_side, 0.005, atol=7e-4)
    assert not thresholds.fires(np.array([np.nan, np.nan])).any()


def test_thresholds_reject_bad_input():
    with pytest.raises(ValueError, match="false_alarm must be in"):
        fit_thresholds(np.zeros(1000), 0.0)
    with pytest.raises(ValueError, match="too few"):
        fit_thresholds(np.zeros(50), 0.01)
    t = fit_thresholds(np.random.default_rng(0).normal(size=(1000, 2)), 0.1)
    with pytest.raises(ValueError, match="must end with 2"):
        t.fires(np.zeros((4, 3)))


def test_lagged_regressors_by_hand():
    y = np.arange(6.0) * 10  # 0, 10, ..., 50
    u = np.stack([np.arange(6.0), -np.arange(6.0)], axis=1)
    x, steps = lagged_regressors(y, u, n_a=2, n_b=2, n_k=1)
    assert steps.tolist() == [2, 3, 4, 5]
    # Target y(2) = 20: [y(1), y(0), u(1), u(0)] = [10, 0, (1, -1), (0, 0)]
    assert x[0].tolist() == [10, 0, 1, -1, 0, 0]
    assert x[-1].tolist() == [40, 30, 4, -4, 3, -3]
    assert regressor_names(["y"], ["a", "b"], 2, 2, 1) == [
        "y(k-1)",
        "y(k-2)",
        "a(k-1)",
        "b(k-1)",
        "a(k-2)",
        "b(k-2)",
    ]
    x0, s0 = lagged_regressors(y, u, n_a=1, n_b=1, n_k=0)  # direct feed-through
    assert s0[0] == 1 and x0[0].tolist() == [0, 1, -1]
    with pytest.raises(ValueError, match="n_a must be an int"):
        lagged_regressors(y, u, n_a=-1, n_b=1)
    with pytest.raises(ValueError, match="same T"):
        lagged_regressors(y[:5], u, n_a=1, n_b=1)


def test_sliding_windows():
    x = np.arange(10.0).reshape(5, 2)
    w = sliding_windows(x, 3)
    assert w.shape == (3, 3, 2)
    assert w[1].tolist() == x[1:4].tolist()
    with pytest.raises(ValueError, match="at least window"):
        sliding_windows(x, 6)


def test_deterministic_torch_seeds_its_generator():
    a = torch.rand(5, generator=deterministic_torch(7))
    torch.rand(3)  # the global generator must not matter
    b = torch.rand(5, generator=deterministic_torch(7))
    assert torch.equal(a, b)
    assert torch.get_num_threads() == 1
    with pytest.raises(ValueError, match="seed must be"):
        deterministic_torch(-1)
