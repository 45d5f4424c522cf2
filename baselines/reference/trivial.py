"""Trivial reference detectors: they ignore their observations.

``always_alarm`` declares fault class 1 at every step; ``never_alarm`` never alarms. Both are
stateless :class:`fdi_gym.detectors.BatchDetector` subclasses, so they double as the smallest
complete examples of the leaderboard's detector protocol (:class:`fdi_gym.detectors.Detector`).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from fdi_gym.detectors import BatchDetector


class ConstantDetector(BatchDetector):
    """Answers ``action`` for every episode at every step."""

    def __init__(self, action: int, action_space: spaces.Discrete) -> None:
        if not 0 <= action < int(action_space.n):
            raise ValueError(f"action {action} outside 0..{int(action_space.n) - 1}")
        self.action = int(action)

    def reset_rows(self, rows: np.ndarray) -> None:
        """Stateless: nothing to forget."""

    def update(self, samples: np.ndarray) -> np.ndarray:
        """``(n_episodes,)`` int64 actions for a ``(n_episodes, obs_dim)`` batch."""
        return np.full(len(samples), self.action, dtype=np.int64)


def always_alarm(
    *, env_id: str, observation_space: spaces.Space, action_space: spaces.Discrete
) -> ConstantDetector:
    """Alarm with fault class 1 from step 0 on."""
    return ConstantDetector(1, action_space)


def never_alarm(
    *, env_id: str, observation_space: spaces.Space, action_space: spaces.Discrete
) -> ConstantDetector:
    """Never alarm."""
    return ConstantDetector(0, action_space)
