"""The learned reference ``mlp-residual``: a per-step MLP on nominal-model residual features,
with the calibrated decision layer of :mod:`baselines.common.decision` (see
``baselines/learned/README.md``).

``make_detector`` is the leaderboard factory (``baselines.learned:make_detector``); it is
imported lazily so that ``import baselines.learned`` stays cheap.
"""

from __future__ import annotations

from typing import Any

__all__ = ["SUPPORTED_ENVS", "TRAINING_LOGS", "make_detector"]


def __getattr__(name: str) -> Any:
    """``SUPPORTED_ENVS`` and ``TRAINING_LOGS``, what ``leaderboard/references.py`` reads: the
    envs with features (:data:`baselines.learned.features.ENV_PLANTS`) and the training log of
    each one's committed weights (``weights/<spec.name>/training_run.json``), resolved on first
    use so that the import stays cheap."""
    if name in ("SUPPORTED_ENVS", "TRAINING_LOGS"):
        from baselines.learned.features import ENV_PLANTS

        if name == "SUPPORTED_ENVS":
            return tuple(ENV_PLANTS)
        return {
            env_id: f"baselines/learned/weights/{plant}/training_run.json"
            for env_id, plant in ENV_PLANTS.items()
        }
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_detector(*, env_id: str, observation_space: Any, action_space: Any) -> Any:
    """The committed learned reference of ``env_id`` (:func:`baselines.learned.detector.
    make_detector`)."""
    from baselines.learned.detector import make_detector as factory

    return factory(env_id=env_id, observation_space=observation_space, action_space=action_space)
