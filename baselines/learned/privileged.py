"""PRIVILEGED: the ceiling row ``mlp-ekf-glr-privileged``, the ``mlp-ekf-glr`` design (the
MLP and decision layer of :mod:`baselines.learned` on the residual features and the ``ekf-glr``
bank's statistics) whose GLR bank is handed each episode's **true** plant parameters, in
training as on the board.

``mlp-ekf-glr`` (:mod:`baselines.learned.hybrid`) reads the ``ekf-glr`` bank, which runs on the
nominal model and estimates the drawn parameters in the fault-free adaptation period. Here the
bank's model after the adaptation is built with the episode's true parameters instead of the
estimates (the adaptation filter still runs, so the filter state it hands on and the features'
timing are those of ``mlp-ekf-glr``). The net is trained on these features: its training,
calibration and dev episodes get their true parameters from their seeds
(:func:`fdi_gym.benchmark.privileged.seeded_parameters`), as the evaluator gives them.

Why it exists: the exact-model oracle (``oracle-privileged``, :mod:`baselines.reference.oracle`)
decides by a fixed rule (a threshold on the largest GLR statistic, its mode's class), and a
learned reading of the non-privileged bank beats that rule where classes look alike (the two
tanks' P1 stuck on against V1 blocked). A ceiling that a non-privileged row beats is no
ceiling. The board's ceiling is the privileged row that scores best on the dev split
(:func:`leaderboard.board.tables.ceiling_runs`).

Trained by ``python -m baselines.learned.train --env ENV --front-end residual+ekf-glr
--privileged`` (weights ``baselines/learned/weights_ekf_glr_privileged/<plant>/``). It is
trusted code run in process (``leaderboard/references.py`` marks it privileged: never ranked,
never a submission); the factory signature is ``leaderboard.chunk.run_privileged_chunk``'s.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

import numpy as np

from baselines.learned.glr_features import GLRFeatures, _SilentBank
from baselines.learned.hybrid import FRONT_END as HYBRID_FRONT_END

# SUPPORTED_ENVS and TRAINING_LOGS are resolved by the module __getattr__ below.
__all__ = [  # noqa: F822
    "FRONT_END",
    "SUPPORTED_ENVS",
    "TRAINING_LOGS",
    "TrueParameterBank",
    "make_detector",
    "use_true_parameters",
]

#: The features of this row (those of ``mlp-ekf-glr``, the bank on the true parameters).
FRONT_END = HYBRID_FRONT_END


class TrueParameterBank(_SilentBank):
    """The silent ``ekf-glr`` bank whose model after the adaptation has the rows' true
    parameters ``physical`` ``(B, n_parameters)`` (``plant.parameter_names`` order)."""

    physical: np.ndarray

    def estimated_parameters(self) -> np.ndarray:
        if len(self.physical) != self.n_rows:
            raise ValueError(
                f"the true parameters hold {len(self.physical)} rows, the batch {self.n_rows}: "
                "the privileged bank runs a batch whole, its rows those of the parameters"
            )
        return self.physical.copy()


def use_true_parameters(extractor: Any, plant_parameters: Sequence[dict[str, Any]]) -> None:
    """Hand the GLR bank of ``extractor`` (a ``residual+ekf-glr``
    :class:`~baselines.learned.features.CombinedExtractor`) the true ``plant_parameters`` of the
    batch it runs next, one dict per row (as
    :func:`fdi_gym.benchmark.privileged.episode_parameters` builds them)."""
    glr = next(p for p in extractor.parts if isinstance(p, GLRFeatures))
    bank = glr.bank
    names = list(bank.plant.parameter_names)
    if not plant_parameters:
        raise ValueError("plant_parameters must hold one dict per batch row, got none")
    missing = [n for n in names if n not in plant_parameters[0]]
    if missing:
        raise ValueError(f"plant_parameters rows lack {missing} (needed: {names})")
    bank.__class__ = TrueParameterBank
    cast(TrueParameterBank, bank).physical = np.array(
        [[float(row[n]) for n in names] for row in plant_parameters], dtype=np.float64
    )


def __getattr__(name: str) -> Any:
    """``SUPPORTED_ENVS`` (those of ``mlp-ekf-glr``) and ``TRAINING_LOGS`` (this row's
    committed runs), resolved on first use."""
    if name in ("SUPPORTED_ENVS", "TRAINING_LOGS"):
        from baselines.learned.features import ENV_PLANTS
        from baselines.learned.hybrid import SUPPORTED_ENVS

        if name == "SUPPORTED_ENVS":
            return SUPPORTED_ENVS
        return {
            env_id: f"baselines/learned/weights_ekf_glr_privileged/{ENV_PLANTS[env_id]}/"
            "training_run.json"
            for env_id in SUPPORTED_ENVS
        }
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def make_detector(
    *,
    env_id: str,
    observation_space: Any,
    action_space: Any,
    plant_parameters: list[dict[str, Any]],
) -> Any:
    """PRIVILEGED factory: the committed ``mlp-ekf-glr-privileged`` detector of ``env_id``,
    its bank on the batch rows' true ``plant_parameters``."""
    from baselines.learned.detector import make_detector as factory

    detector = factory(
        env_id=env_id,
        observation_space=observation_space,
        action_space=action_space,
        front_end=FRONT_END,
        privileged=True,
    )
    use_true_parameters(detector.features, plant_parameters)
    return detector
