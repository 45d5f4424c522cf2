"""Input checks of a batched detector's ``predict`` (SB3's protocol), shared by the baselines."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def newest_samples(observation: Any, n_signals: int) -> tuple[NDArray[np.float64], bool]:
    """``(rows, single)``: the newest sample of every row, float64 ``(n_envs, n_signals)``, of
    an observation ``(n_envs, n_signals * history)`` or one ``(n_signals * history,)``
    (``single`` True); a bad shape raises an error naming the allowed ones."""
    obs = np.asarray(observation, dtype=np.float64)
    single = obs.ndim == 1
    if single:
        obs = obs[None]
    if obs.ndim != 2 or obs.shape[1] % n_signals or obs.shape[1] == 0:
        raise ValueError(
            f"observation must be (n_envs, {n_signals} * history) or ({n_signals} * history,), "
            f"got shape {np.shape(observation)}"
        )
    return obs[:, -n_signals:], single


def episode_start_mask(episode_start: Any, n_rows: int) -> NDArray[np.bool_] | None:
    """``episode_start`` as a bool mask ``(n_rows,)``, or None if it was None."""
    if episode_start is None:
        return None
    start = np.asarray(episode_start, dtype=bool).reshape(-1)
    if start.shape != (n_rows,):
        raise ValueError(f"episode_start must have shape ({n_rows},), got {start.shape}")
    return start


def starting_rows(episode_start: Any, n_rows: int) -> NDArray[np.intp]:
    """Indices of the rows whose episode starts with this observation (none if
    ``episode_start`` is None); the shape is checked as by :func:`episode_start_mask`."""
    start = episode_start_mask(episode_start, n_rows)
    return np.flatnonzero(start) if start is not None else np.empty(0, dtype=np.intp)


def check_factory_arguments(
    detector: str, env_id: str, supported_env_id: str, observation_space: Any, n_signals: int,
    action_space: Any, highest_class: int,
) -> None:  # fmt: skip
    """A leaderboard factory's argument checks: ``env_id`` is the one the detector exists for,
    the observation space is a Box of shape ``(n_signals * history,)`` and the action space a
    Discrete with the classes up to ``highest_class``; a mismatch raises an error naming it."""
    if env_id != supported_env_id:
        raise ValueError(f"the {detector} exists for {supported_env_id!r} only, got {env_id!r}")
    shape = getattr(observation_space, "shape", None)
    if shape is None or len(shape) != 1 or shape[0] % n_signals or shape[0] == 0:
        raise ValueError(
            f"observation_space must be a Box of shape ({n_signals} * history,), got {shape}"
        )
    n_actions = getattr(action_space, "n", None)
    if n_actions is None or n_actions <= highest_class:
        raise ValueError(
            f"action_space must be the env's Discrete (classes up to {highest_class}), got "
            f"{action_space}"
        )
