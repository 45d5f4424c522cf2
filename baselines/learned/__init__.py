"""The learned reference ``mlp-residual``: a per-step MLP on nominal-model residual features,
with the calibrated decision layer of :mod:`baselines.common.decision` (see
``baselines/learned/README.md``).

``make_detector`` is the leaderboard factory (``baselines.learned:make_detector``); it is
imported lazily so that ``import baselines.learned`` stays cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = ["make_detector"]


def make_detector(*, env_id: str, observation_space: Any, action_space: Any) -> Any:
    """The committed learned reference of ``env_id`` (:func:`baselines.learned.detector.
    make_detector`)."""
    from baselines.learned.detector import make_detector as factory

    return factory(env_id=env_id, observation_space=observation_space, action_space=action_space)
