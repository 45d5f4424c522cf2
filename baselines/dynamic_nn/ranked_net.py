"""The patan2007 cascade network (eqs. 3-8) with several external inputs and a warm start:
the ranked row's model of the motor on ``DCMotor-Fault-v1``.

The same structure as :mod:`baselines.dynamic_nn.model` (``v1 = 3`` first-order IIR tanh
neurons, ``v2 = 6`` first-order FIR linear neurons fed by the first layer and directly by the
inputs, one linear output, the two biases), with the input ``u`` a vector: what the ranked env
observes of the motor's drive, each sample ``k`` driven by the previous sample's values
(:data:`INPUTS`: the control signal C_m, the load (brake) current I_g and the speed reference).
Paper mode's network has the single input C_m and starts at rest, as the paper's motor does;
the ranked env's motor starts in steady operation, so this network starts in the
**equilibrium** of its first input (every filter state at the fixed point of the constant input
``u(0)``): at step 0 it is in the steady state the plant is in, not at rest.

Layout of the flat vector (``m`` inputs):
``[w1 (3 x m) | c1 | b1 (3x2) | a1 | w2 (6x3) | wu (6 x m) | b2 (6x2) | w3 | c3]``.

Two evaluations: :func:`simulate` (numba, whole sequences, the random search's cost) and
:class:`WarmStepNet` (numpy, batched one step at a time: the detector's causal path and every
residual the training computes, so training and detection see the same numbers).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray

V1, V2 = 3, 6
#: Observation columns of the inputs and the divisor that scales each to order one.
INPUTS = (
    ("control_signal_v", 4, 2.0),
    ("generator_current_a", 1, 0.3),
    ("speed_reference_rpm", 3, 2000.0),
)
INPUT_COLUMNS = tuple(c for _, c, _ in INPUTS)
INPUT_SCALES = np.array([s for *_, s in INPUTS])
N_INPUTS = len(INPUTS)
TACHOMETER = 2
#: The network predicts T / 10 V.
OUTPUT_SCALE_V = 10.0
POLE_LIMIT = 0.999


def sizes(m: int = N_INPUTS) -> dict[str, tuple[int, ...]]:
    return {
        "w1": (V1, m),
        "c1": (V1,),
        "b1": (V1, 2),
        "a1": (V1,),
        "w2": (V2, V1),
        "wu": (V2, m),
        "b2": (V2, 2),
        "w3": (V2,),
        "c3": (1,),
    }


def n_params(m: int = N_INPUTS) -> int:
    return int(sum(np.prod(s) for s in sizes(m).values()))


def split(flat: NDArray[np.float64], m: int = N_INPUTS) -> dict[str, NDArray[np.float64]]:
    """Named views of a flat weight vector of a network with ``m`` inputs."""
    if flat.shape != (n_params(m),):
        raise ValueError(f"expected {n_params(m)} weights for {m} inputs, got shape {flat.shape}")
    out, start = {}, 0
    for name, shape in sizes(m).items():
        size = int(np.prod(shape))
        out[name] = flat[start : start + size].reshape(shape)
        start += size
    return out


def a1_slice(m: int = N_INPUTS) -> slice:
    start = V1 * m + V1 + 2 * V1
    return slice(start, start + V1)


def admissible(params: NDArray[np.float64]) -> bool:
    """All IIR filters stable, ``|a1| < POLE_LIMIT`` (eq. 9's set C)."""
    return bool(np.all(np.abs(params[a1_slice()]) < POLE_LIMIT))


def initial_params(rng: np.random.Generator) -> NDArray[np.float64]:
    """Uniform weights in [-0.5, 0.5], as paper mode."""
    return rng.uniform(-0.5, 0.5, n_params())


def scaled_inputs(observations: NDArray[np.floating]) -> NDArray[np.float64]:
    """Network inputs ``(..., T, m)`` of observations ``(..., T, 5)``: ``u(k)`` = the scaled
    input signals of sample ``k - 1``, ``u(0)`` those of sample 0 (steady operation: the
    sample before the episode held the same values)."""
    x = np.asarray(observations, dtype=np.float64)[..., list(INPUT_COLUMNS)] / INPUT_SCALES
    u = np.empty_like(x)
    u[..., 1:, :] = x[..., :-1, :]
    u[..., 0, :] = x[..., 0, :]
    return u


@numba.njit(cache=True)
def _simulate(params, u):  # pragma: no cover - compiled
    n_seq, n_steps, m = u.shape
    o = 0
    w1 = params[o : o + 3 * m].reshape(3, m)
    o += 3 * m
    c1 = params[o : o + 3]
    o += 3
    b1 = params[o : o + 6].reshape(3, 2)
    o += 6
    a1 = params[o : o + 3]
    o += 3
    w2 = params[o : o + 18].reshape(6, 3)
    o += 18
    wu = params[o : o + 6 * m].reshape(6, m)
    o += 6 * m
    b2 = params[o : o + 12].reshape(6, 2)
    o += 12
    w3 = params[o : o + 6]
    o += 6
    c3 = params[o]
    out = np.empty((n_seq, n_steps))
    phi1p = np.zeros(3)
    z1 = np.zeros(3)
    y1 = np.zeros(3)
    phi2p = np.zeros(6)
    for s in range(n_seq):
        for j in range(3):  # the equilibrium of u(0)
            p = c1[j]
            for i in range(m):
                p += w1[j, i] * u[s, 0, i]
            phi1p[j] = p
            z1[j] = (b1[j, 0] + b1[j, 1]) * p / (1.0 + a1[j])
            y1[j] = np.tanh(z1[j])
        for j in range(6):
            p = 0.0
            for i in range(m):
                p += wu[j, i] * u[s, 0, i]
            for i in range(3):
                p += w2[j, i] * y1[i]
            phi2p[j] = p
        for k in range(n_steps):
            for j in range(3):
                p = c1[j]
                for i in range(m):
                    p += w1[j, i] * u[s, k, i]
                z1[j] = b1[j, 0] * p + b1[j, 1] * phi1p[j] - a1[j] * z1[j]
                phi1p[j] = p
                y1[j] = np.tanh(z1[j])
            y = c3
            for j in range(6):
                p = 0.0
                for i in range(m):
                    p += wu[j, i] * u[s, k, i]
                for i in range(3):
                    p += w2[j, i] * y1[i]
                y += w3[j] * (b2[j, 0] * p + b2[j, 1] * phi2p[j])
                phi2p[j] = p
            out[s, k] = y
    return out


def simulate(params: NDArray[np.float64], u: NDArray[np.float64]) -> NDArray[np.float64]:
    """Scaled outputs ``(n_seq, T)`` for scaled inputs ``(n_seq, T, m)``, warm-started."""
    p = np.ascontiguousarray(params, dtype=np.float64)
    x = np.ascontiguousarray(u, dtype=np.float64)
    if x.ndim != 3 or p.shape != (n_params(x.shape[2]),):
        raise ValueError(
            f"need u (n_seq, T, m) and {n_params()} weights, got {x.shape} and {p.shape}"
        )
    return _simulate(p, x)


#: Per row: (phi1(k-1) (n, 3), z1(k-1) (n, 3), phi2(k-1) (n, 6)).
NetState = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]


def _matvec(w: NDArray[np.float64], x: NDArray[np.float64]) -> NDArray[np.float64]:
    """``x @ w.T`` row by row with a fixed summation order (the same bytes for any batch)."""
    return (x[:, None, :] * w[None, :, :]).sum(axis=-1)


class WarmStepNet:
    """Batched one-step numpy evaluation with the warm start."""

    def __init__(self, params: NDArray[np.float64]) -> None:
        self.params = np.asarray(params, dtype=np.float64)
        self.p = split(self.params)

    def equilibrium(self, u0: NDArray[np.float64]) -> NetState:
        """The filter states at the fixed point of the constant inputs ``u0`` ``(n, m)``."""
        p = self.p
        phi1 = _matvec(p["w1"], u0) + p["c1"]
        z1 = (p["b1"][:, 0] + p["b1"][:, 1]) * phi1 / (1.0 + p["a1"])
        phi2 = _matvec(p["w2"], np.tanh(z1)) + _matvec(p["wu"], u0)
        return phi1, z1, phi2

    def step(self, state: NetState, u: NDArray[np.float64]) -> tuple[NDArray[np.float64], NetState]:
        """Scaled outputs ``(n,)`` for scaled inputs ``u`` ``(n, m)`` and the next state."""
        p = self.p
        phi1_prev, z1_prev, phi2_prev = state
        phi1 = _matvec(p["w1"], u) + p["c1"]
        z1 = p["b1"][:, 0] * phi1 + p["b1"][:, 1] * phi1_prev - p["a1"] * z1_prev
        phi2 = _matvec(p["w2"], np.tanh(z1)) + _matvec(p["wu"], u)
        y2 = p["b2"][:, 0] * phi2 + p["b2"][:, 1] * phi2_prev
        return (y2 * p["w3"]).sum(axis=1) + p["c3"][0], (phi1, z1, phi2)

    def residuals(self, observations: NDArray[np.floating]) -> NDArray[np.float64]:
        """Residuals ``T - T_model`` (V) ``(n, T)`` of whole episodes ``(n, T, 5)``, stepping
        :meth:`step` exactly as the detector does."""
        obs = np.asarray(observations, dtype=np.float64)
        u = scaled_inputs(obs)
        state = self.equilibrium(u[:, 0])
        out = np.empty(obs.shape[:2])
        for k in range(obs.shape[1]):
            y, state = self.step(state, u[:, k])
            out[:, k] = obs[:, k, TACHOMETER] - y * OUTPUT_SCALE_V
        return out
