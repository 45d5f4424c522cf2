"""Input checks of a batched detector's ``predict`` (SB3's protocol) and of a leaderboard
factory's arguments, shared by the baselines.

The ``predict`` checks live in :mod:`fdi_gym.detectors.batch` (the installed package, which
a submission can import too; :class:`fdi_gym.detectors.BatchDetector` runs them) and are
re-exported here; :func:`check_factory_arguments` is the baselines' own.
"""

from __future__ import annotations

from typing import Any

from fdi_gym.detectors.batch import episode_start_mask, newest_samples, starting_rows

__all__ = ["check_factory_arguments", "episode_start_mask", "newest_samples", "starting_rows"]


def check_factory_arguments(
    detector: str,
    env_id: str,
    supported_env_id: str,
    observation_space: Any,
    n_signals: int,
    action_space: Any,
    highest_class: int,
) -> None:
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
