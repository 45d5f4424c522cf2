"""The cascade dynamic neural network of patan2007, eqs. (3)-(8), with flat weights.

One external input ``u`` (the control signal C_m of the previous sample, in V / 10) and one
output (the tachometer signal T, in V / 10)::

    phi1_j(k) = w1_j u(k) + c1_j                                            (3), c1 ours
    z1_j(k)   = b1_j0 phi1_j(k) + b1_j1 phi1_j(k-1) - a1_j z1_j(k-1)        (4), r1 = 1
    y1_j(k)   = tanh(z1_j(k))                                               (5)
    phi2_j(k) = sum_i w2_ji y1_i(k) + wu_j u(k)                             (6)
    y2_j(k)   = b2_j0 phi2_j(k) + b2_j1 phi2_j(k-1)                         (7), FIR, r2 = 1
    y(k)      = sum_j w3_j y2_j(k) + c3                                     (8), c3 ours

``v1 = 3`` IIR neurons (first order, tanh), ``v2 = 6`` FIR neurons (first order, linear) fed by
the first layer and directly by the input (the ``W^u`` path), one linear output: 58 weights.
Eq. (7) is garbled in the extracted text ("- sum a2 y1(k-i)"); the paper calls these neurons
FIR filters of order r2 of their weighted input, which is what is implemented. The two biases
are ours: the motor's friction gives its command-to-speed map an offset (C_m drives M1's
current amplifier, ``docs/dc_motor.md`` section 1: at constant speed the loop must supply the
friction torque) that a bias-free net carries badly. The admissible set ``C`` of eq. (9) is
``|a1_j| < POLE_LIMIT`` (stable filters).

Layout of the flat vector: ``[w1 | c1 | b1 (3x2) | a1 | w2 (6x3) | wu | b2 (6x2) | w3 | c3]``.

Three evaluations of the same network: :func:`simulate` (numba, many sequences, used by the
random search), :func:`simulate_torch` (autograd, for training by gradient through time) and
:class:`StepNet` (numpy, batched one step at a time, for the causal detector).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numba
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # torch is imported where it is used: the detectors run numpy only
    import torch

V1, V2 = 3, 6
#: Fixed signal scales: the network sees C_m / 10 V and predicts T / 10 V.
INPUT_SCALE_V = 10.0
OUTPUT_SCALE_V = 10.0
#: Admissible IIR feedback coefficients: |a1| < POLE_LIMIT (a stable first-order filter).
POLE_LIMIT = 0.999

_SIZES = {
    "w1": (V1,),
    "c1": (V1,),
    "b1": (V1, 2),
    "a1": (V1,),
    "w2": (V2, V1),
    "wu": (V2,),
    "b2": (V2, 2),
    "w3": (V2,),
    "c3": (1,),
}
_OFFSETS: dict[str, tuple[int, int]] = {}
_start = 0
for _name, _shape in _SIZES.items():
    _OFFSETS[_name] = (_start, _start + int(np.prod(_shape)))
    _start += int(np.prod(_shape))
#: Number of weights of the network (58).
N_PARAMS = _start
A1_SLICE = slice(*_OFFSETS["a1"])


def split(flat):
    """Named views ``{"w1": (3,), ...}`` of a flat weight vector (numpy or torch)."""
    if flat.shape[-1] != N_PARAMS:
        raise ValueError(f"expected {N_PARAMS} weights, got shape {tuple(flat.shape)}")
    return {name: flat[a:b].reshape(_SIZES[name]) for name, (a, b) in _OFFSETS.items()}


def admissible(params: NDArray[np.float64]) -> bool:
    """Is ``params`` in the admissible set (all IIR filters stable)?"""
    return bool(np.all(np.abs(params[A1_SLICE]) < POLE_LIMIT))


def initial_params(rng: np.random.Generator) -> NDArray[np.float64]:
    """Uniform weights in [-0.5, 0.5] (admissible: |a1| <= 0.5)."""
    return rng.uniform(-0.5, 0.5, N_PARAMS)


def scaled_input(control_signal_v: NDArray[np.floating]) -> NDArray[np.float64]:
    """Network input sequence ``u(k) = C_m(k-1) / 10`` (0 at k = 0) from C_m ``(..., T)``: the
    tachometer sample ``k`` is caused by the current command applied over the previous period."""
    c = np.asarray(control_signal_v, dtype=np.float64) / INPUT_SCALE_V
    u = np.zeros_like(c)
    u[..., 1:] = c[..., :-1]
    return u


@numba.njit(cache=True)
def _simulate(params, u):  # pragma: no cover - compiled
    w1 = params[0:3]
    c1 = params[3:6]
    b1 = params[6:12].reshape(3, 2)
    a1 = params[12:15]
    w2 = params[15:33].reshape(6, 3)
    wu = params[33:39]
    b2 = params[39:51].reshape(6, 2)
    w3 = params[51:57]
    c3 = params[57]
    n_seq, n_steps = u.shape
    out = np.empty((n_seq, n_steps))
    phi1_prev = np.zeros(3)
    z1 = np.zeros(3)
    y1 = np.zeros(3)
    phi2_prev = np.zeros(6)
    for s in range(n_seq):
        phi1_prev[:] = 0.0
        z1[:] = 0.0
        phi2_prev[:] = 0.0
        for k in range(n_steps):
            uk = u[s, k]
            for j in range(3):
                phi1 = w1[j] * uk + c1[j]
                z1[j] = b1[j, 0] * phi1 + b1[j, 1] * phi1_prev[j] - a1[j] * z1[j]
                phi1_prev[j] = phi1
                y1[j] = np.tanh(z1[j])
            y = c3
            for j in range(6):
                phi2 = wu[j] * uk
                for i in range(3):
                    phi2 += w2[j, i] * y1[i]
                y += w3[j] * (b2[j, 0] * phi2 + b2[j, 1] * phi2_prev[j])
                phi2_prev[j] = phi2
            out[s, k] = y
    return out


def simulate(params: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Scaled outputs ``(n_seq, T)`` for scaled inputs ``u`` ``(n_seq, T)``, each sequence from
    rest (all filter states zero). Compiled: about 20 microseconds per 1000 samples."""
    p = np.ascontiguousarray(params, dtype=np.float64)
    if p.shape != (N_PARAMS,):
        raise ValueError(f"params must have shape ({N_PARAMS},), got {p.shape}")
    x = np.ascontiguousarray(np.atleast_2d(u), dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"u must be (T,) or (n_seq, T), got shape {np.shape(u)}")
    return _simulate(p, x)


def simulate_torch(params: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
    """The same network in torch (autograd through time): outputs ``(n_seq, T)`` for inputs
    ``(n_seq, T)``, from rest."""
    import torch

    p = split(params)
    n_seq, n_steps = u.shape
    phi1_prev = torch.zeros(n_seq, V1, dtype=params.dtype)
    z1 = torch.zeros(n_seq, V1, dtype=params.dtype)
    phi2_prev = torch.zeros(n_seq, V2, dtype=params.dtype)
    outputs = []
    for k in range(n_steps):
        uk = u[:, k : k + 1]
        phi1 = uk * p["w1"] + p["c1"]
        z1 = p["b1"][:, 0] * phi1 + p["b1"][:, 1] * phi1_prev - p["a1"] * z1
        phi1_prev = phi1
        phi2 = torch.tanh(z1) @ p["w2"].T + uk * p["wu"]
        y2 = p["b2"][:, 0] * phi2 + p["b2"][:, 1] * phi2_prev
        phi2_prev = phi2
        outputs.append(y2 @ p["w3"] + p["c3"][0])
    return torch.stack(outputs, dim=1)


#: State of :class:`StepNet` per row: (phi1(k-1) (n, 3), z1(k-1) (n, 3), phi2(k-1) (n, 6)).
NetState = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


class StepNet:
    """Batched one-step numpy evaluation (the detector's causal path)."""

    def __init__(self, params: NDArray[np.float64]) -> None:
        self.params = np.asarray(params, dtype=np.float64)
        self.p = split(self.params)

    @staticmethod
    def rest(n: int) -> NetState:
        """All filter states zero for ``n`` rows."""
        return np.zeros((n, V1)), np.zeros((n, V1)), np.zeros((n, V2))

    def step(self, state: NetState, u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NetState]:
        """Outputs ``(n,)`` (scaled) for inputs ``u`` ``(n,)`` (scaled) and the next state."""
        p = self.p
        phi1_prev, z1_prev, phi2_prev = state
        uk = u[:, None]
        phi1 = uk * p["w1"] + p["c1"]
        z1 = p["b1"][:, 0] * phi1 + p["b1"][:, 1] * phi1_prev - p["a1"] * z1_prev
        phi2 = np.tanh(z1) @ p["w2"].T + uk * p["wu"]
        y2 = p["b2"][:, 0] * phi2 + p["b2"][:, 1] * phi2_prev
        return y2 @ p["w3"] + p["c3"][0], (phi1, z1, phi2)
