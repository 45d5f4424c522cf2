"""A policy on windows of the last ``history`` samples behind the one-sample detector protocol.

The leaderboard sends one sample per step (the env's observation with ``history=1``). A policy
trained on the env's ``history=H`` observations (the last ``H`` samples stacked, oldest first)
needs that window; :class:`WindowedDetector` keeps it per episode with the env's own stacking
(:class:`fdi_gym.envs.history.ObservationHistory`: filled with the first sample at an episode
start), so the policy sees exactly what it saw in training.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from fdi_gym.envs.history import ObservationHistory


class WindowedDetector:
    """``policy`` (an object with SB3's ``predict``, on ``history * n_signals`` inputs) fed the
    window of the last ``history`` samples of each episode.

    Args:
        policy: called as ``policy.predict(windows, None, None, deterministic=True)`` with
            float32 windows ``(batch, history * n_signals)``.
        history: samples per window, >= 1.
        n_signals: values per sample (the env's observation size at ``history=1``).
    """

    def __init__(self, policy: Any, history: int, n_signals: int) -> None:
        self.policy = policy
        self.history = history
        self.n_signals = n_signals
        self._window: ObservationHistory | None = None

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        sample = np.asarray(observation, dtype=np.float32).reshape(-1, self.n_signals)
        batch = len(sample)
        starting = (
            np.ones(batch, dtype=bool)
            if episode_start is None
            else np.asarray(episode_start, dtype=bool).reshape(batch)
        )
        if self._window is None or self._window.batch != batch:
            self._window = ObservationHistory(batch, self.history, self.n_signals)
            self._window.start(sample)
        else:
            self._window.push(sample)
            # An episode start fills the whole window with its first sample (the env's reset).
            self._window.start(sample, np.flatnonzero(starting))
        actions, _ = self.policy.predict(self._window.stacked(), None, None, deterministic=True)
        return np.asarray(actions, dtype=np.int64), None
