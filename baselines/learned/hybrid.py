"""The learned row ``mlp-ekf-glr``: the MLP and decision layer of ``mlp-residual``
(:mod:`baselines.learned`) on its residual features **and** the ``ekf-glr`` reference's EKF and
GLR-bank statistics (:mod:`baselines.learned.glr_features`), trained on the same datasets.

The bank is a causal filter of the observations on the public nominal model (its parameters
estimated online in the fault-free adaptation period), so the row sees the observations only;
what it learns is how to read the bank's per-mode statistics together with the residual means
(which class a pattern of statistics means, when to trust it) instead of ``ekf-glr``'s fixed
rule (threshold on the largest statistic, its mode's class).

``make_detector`` is the leaderboard factory (``baselines.learned.hybrid:make_detector``);
the weights are ``baselines/learned/weights_ekf_glr/<plant>/``, trained by
``python -m baselines.learned.train --env ENV --front-end residual+ekf-glr``.
"""

from __future__ import annotations

from typing import Any

# SUPPORTED_ENVS and TRAINING_LOGS are resolved by the module __getattr__ below.
__all__ = ["FRONT_END", "SUPPORTED_ENVS", "TRAINING_LOGS", "make_detector"]  # noqa: F822

#: The features of this row (:data:`baselines.learned.features.FRONT_ENDS`).
FRONT_END = "residual+ekf-glr"


def __getattr__(name: str) -> Any:
    """``SUPPORTED_ENVS`` and ``TRAINING_LOGS`` (what ``leaderboard/references.py`` reads): the
    envs with both residual features and an ``ekf-glr`` bank, and the training log of each
    one's committed weights, resolved on first use."""
    if name in ("SUPPORTED_ENVS", "TRAINING_LOGS"):
        from baselines.learned.features import ENV_PLANTS
        from baselines.reference.ekf_glr import SUPPORTED_ENVS as BANKS

        envs = tuple(env_id for env_id in ENV_PLANTS if env_id in BANKS)
        if name == "SUPPORTED_ENVS":
            return envs
        return {
            env_id: f"baselines/learned/weights_ekf_glr/{ENV_PLANTS[env_id]}/training_run.json"
            for env_id in envs
        }
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_detector(*, env_id: str, observation_space: Any, action_space: Any) -> Any:
    """The committed ``mlp-ekf-glr`` detector of ``env_id``."""
    from baselines.learned.detector import make_detector as factory

    return factory(
        env_id=env_id,
        observation_space=observation_space,
        action_space=action_space,
        front_end=FRONT_END,
    )
