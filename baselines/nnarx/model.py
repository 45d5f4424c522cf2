"""The NNARX network of messai2005: one hidden tanh layer, one linear output, flat weights.

The weights live in one flat vector so that Levenberg-Marquardt and Optimal Brain Surgeon can
treat them as a plain parameter vector. Layout (``n_in`` inputs, ``n_hidden`` tanh units)::

    [W1 (n_hidden x n_in, row-major) | b1 (n_hidden) | w2 (n_hidden) | b2 (1)]

    yhat = w2 . tanh(W1 x + b1) + b2

Inputs and output are standardised (zero mean, unit variance on the identification set); the
scalers are part of the saved model. torch is imported only by the training functions
(:func:`init_params`, :func:`forward_torch`): the detector runs :func:`forward_numpy` and its
process imports no torch.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True)
class NetShape:
    """Sizes of a one-hidden-layer net."""

    n_in: int
    n_hidden: int

    @property
    def n_params(self) -> int:
        return self.n_hidden * self.n_in + 2 * self.n_hidden + 1

    def split(self, flat):
        """``(W1, b1, w2, b2)`` views of a flat vector (torch tensor or numpy array)."""
        h, n = self.n_hidden, self.n_in
        if flat.shape[-1] != self.n_params:
            raise ValueError(f"expected {self.n_params} weights for {self}, got {flat.shape}")
        w1 = flat[: h * n].reshape(h, n)
        b1 = flat[h * n : h * n + h]
        w2 = flat[h * n + h : h * n + 2 * h]
        b2 = flat[h * n + 2 * h]
        return w1, b1, w2, b2


def init_params(shape: NetShape, generator: torch.Generator) -> torch.Tensor:
    """Uniform initial weights, ``W1`` in +-1/sqrt(n_in), ``w2`` in +-1/sqrt(n_hidden), zero
    biases' spread matched to the layer (float64)."""
    import torch

    h, n = shape.n_hidden, shape.n_in
    u = torch.rand(shape.n_params, generator=generator, dtype=torch.float64) * 2.0 - 1.0
    scale = torch.cat(
        [
            torch.full((h * n,), 1.0 / np.sqrt(n)),
            torch.full((h,), 1.0 / np.sqrt(n)),
            torch.full((h,), 1.0 / np.sqrt(h)),
            torch.full((1,), 1.0 / np.sqrt(h)),
        ]
    ).to(torch.float64)
    return u * scale


def forward_torch(shape: NetShape, params: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Standardised prediction ``(N,)`` from standardised inputs ``(N, n_in)``."""
    import torch

    w1, b1, w2, b2 = shape.split(params)
    return torch.tanh(x @ w1.T + b1) @ w2 + b2


def forward_numpy(shape: NetShape, params: NDArray[np.float64], x: NDArray[np.float64]):
    """Same as :func:`forward_torch` in numpy (inference without torch), ``x`` ``(..., n_in)``."""
    w1, b1, w2, b2 = shape.split(params)
    return np.tanh(x @ w1.T + b1) @ w2 + b2


@dataclass(frozen=True)
class Scaler:
    """Affine standardisation ``(x - mean) / std`` per column."""

    mean: NDArray[np.float64]
    std: NDArray[np.float64]

    @classmethod
    def fit(cls, x: NDArray[np.floating]) -> Scaler:
        x = np.asarray(x, dtype=np.float64)
        std = x.std(axis=0)
        # A constant column (an actuator that never switched) must not divide by zero.
        return cls(x.mean(axis=0), np.where(std > 0, std, 1.0))

    def transform(self, x):
        return (x - self.mean) / self.std

    def inverse(self, z):
        return z * self.std + self.mean
