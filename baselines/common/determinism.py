"""Deterministic torch settings: same seed -> bit-identical weights on the same machine."""

from __future__ import annotations

import torch


def deterministic_torch(seed: int) -> torch.Generator:
    """Make torch single-threaded and deterministic and return a generator seeded with ``seed``.

    One thread removes the run-to-run variation of parallel reductions (the order of a
    multi-threaded sum depends on scheduling); ``use_deterministic_algorithms`` makes torch
    raise instead of silently picking a non-deterministic kernel. Initial weights come from
    the returned generator, never from torch's global one, so other code cannot shift them.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    generator = torch.Generator()
    generator.manual_seed(seed)
    return generator
