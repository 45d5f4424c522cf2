"""Trivial reference detectors: they ignore their observations.

``always_alarm`` declares fault class 1 at every step; ``never_alarm`` never alarms. Both are
stateless and implement the SB3 ``predict`` signature, so they double as the smallest complete
examples of the leaderboard's detector protocol.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces


class ConstantDetector:
    """Answers ``action`` for every episode at every step."""

    def __init__(self, action: int, action_space: spaces.Discrete) -> None:
        if not 0 <= action < int(action_space.n):
            raise ValueError(f"action {action} outside 0..{int(action_space.n) - 1}")
        self.action = int(action)

    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """``(n_episodes,)`` int64 actions for a ``(n_episodes, obs_dim)`` batch."""
        return np.full(len(observation), self.action, dtype=np.int64), state


def always_alarm(*, env_id: str, observation_space: spaces.Space,
                 action_space: spaces.Discrete) -> ConstantDetector:
    """Alarm with fault class 1 from step 0 on."""
    return ConstantDetector(1, action_space)


def never_alarm(*, env_id: str, observation_space: spaces.Space,
                action_space: spaces.Discrete) -> ConstantDetector:
    """Never alarm."""
    return ConstantDetector(0, action_space)
