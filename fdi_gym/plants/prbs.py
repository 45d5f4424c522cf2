"""Pseudo-random binary sequences with bounded run lengths (the tanks' P2/V2 disturbances)."""

from __future__ import annotations

import numpy as np

from fdi_gym._jit import jit


def prbs_block(
    rng: np.random.Generator,
    carry: tuple[int, int] | None,
    n_steps: int,
    run_length: tuple[int, int],
) -> tuple[np.ndarray, tuple[int, int]]:
    """Next ``n_steps`` samples of a binary signal that holds each value for a run length drawn
    uniformly from the integers ``run_length[0]..run_length[1]`` (in samples), then toggles.

    ``carry = (value, samples left in the current run)`` continues a sequence across blocks;
    ``None`` starts one with a random value and a random first run. Returns the block (uint8)
    and the carry for the next call.
    """
    low, high = run_length
    if not 1 <= low <= high:
        raise ValueError(f"run_length must satisfy 1 <= low <= high, got {run_length}")
    if carry is None:
        value = int(rng.integers(0, 2))
        left = int(rng.integers(low, high + 1))
    else:
        value, left = carry
    out = np.empty(n_steps, dtype=np.uint8)
    value, left = _fill(rng, out, int(value), int(left), low, high)
    return out, (value, left)


@jit
def _fill(rng, out, value, left, low, high):
    """Fill ``out`` run by run; returns the carry. Compiled, this draws from ``rng`` exactly
    as numpy does (numba's Generator methods use numpy's algorithms on the same bit
    generator; tests/test_vector.py checks it), about 10x faster than a Python loop."""
    filled = 0
    n_steps = out.shape[0]
    while filled < n_steps:
        if left == 0:
            value ^= 1
            left = rng.integers(low, high + 1)
        take = min(left, n_steps - filled)
        out[filled : filled + take] = value
        filled += take
        left -= take
    return value, left
