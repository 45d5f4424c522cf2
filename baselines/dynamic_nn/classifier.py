"""The isolation classifier of patan2007 §6.3: an MLP 1-15-7-4 (tanh, tanh, sigmoid) mapping
one residual sample to a 4-bit class code, decoded by the nearest code, eq. (28).

Class ``c`` (0 = fault-free, 1..10 = f11..f24, the env's action values) has the code of ``c`` in
binary, most significant bit first. Ours: the input is the residual divided by a fixed scale
(the standard deviation of the training residuals over all classes), so the first tanh units
start in their useful range instead of saturated.
"""

from __future__ import annotations

from itertools import pairwise
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:  # torch is imported where it is used: the detectors run numpy only
    import torch

LAYERS = (1, 15, 7, 4)
N_PARAMS = sum((a + 1) * b for a, b in pairwise(LAYERS))  # 174
N_BITS = LAYERS[-1]


def class_codes(classes: ArrayLike) -> NDArray[np.float64]:
    """4-bit codes ``(..., 4)`` (0/1, MSB first) of class ids in 0..15."""
    c = np.asarray(classes, dtype=np.int64)
    if np.any((c < 0) | (c >= 2**N_BITS)):
        raise ValueError(f"class ids must be in 0..{2**N_BITS - 1}, got {np.unique(c)}")
    return ((c[..., None] >> np.arange(N_BITS - 1, -1, -1)) & 1).astype(np.float64)


def nearest_code(outputs: ArrayLike, allowed: ArrayLike) -> NDArray[np.int64]:
    """Eq. (28): for real outputs ``(..., 4)``, the class in ``allowed`` whose code is nearest
    (Euclidean; ties go to the first class listed)."""
    x = np.asarray(outputs, dtype=np.float64)
    allowed = np.asarray(allowed, dtype=np.int64)
    d = np.linalg.norm(x[..., None, :] - class_codes(allowed), axis=-1)
    return allowed[np.argmin(d, axis=-1)]


def _layers(params):
    out, start = [], 0
    for a, b in pairwise(LAYERS):
        w = params[start : start + a * b].reshape(b, a)
        start += a * b
        out.append((w, params[start : start + b]))
        start += b
    return out


def forward_torch(params: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """Outputs ``(N, 4)`` in (0, 1) for scaled residuals ``x`` ``(N,)``."""
    import torch

    (w1, b1), (w2, b2), (w3, b3) = _layers(params)
    h = torch.tanh(x[:, None] @ w1.T + b1)
    h = torch.tanh(h @ w2.T + b2)
    return torch.sigmoid(h @ w3.T + b3)


def forward_numpy(params: NDArray[np.float64], x: ArrayLike) -> NDArray[np.float64]:
    """Same as :func:`forward_torch` in numpy, for residuals of any shape ``(...)``."""
    (w1, b1), (w2, b2), (w3, b3) = _layers(np.asarray(params, dtype=np.float64))
    x = np.asarray(x, dtype=np.float64)[..., None]
    h = np.tanh(x @ w1.T + b1)
    h = np.tanh(h @ w2.T + b2)
    return 1.0 / (1.0 + np.exp(-(h @ w3.T + b3)))
