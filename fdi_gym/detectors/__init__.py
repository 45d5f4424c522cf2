"""What the suite knows about detectors: the contract a detector fulfils
(:class:`Detector`, :class:`DetectorFactory`), a base that does the shared part of a batched
``predict`` (:class:`BatchDetector`), and loading SB3 models safely (no unpickling,
:mod:`fdi_gym.detectors.sb3_safe`); shared by the leaderboard and the baselines."""

from fdi_gym.detectors.batch import (
    BatchDetector,
    episode_start_mask,
    newest_samples,
    starting_rows,
)
from fdi_gym.detectors.protocol import Detector, DetectorFactory

__all__ = [
    "BatchDetector",
    "Detector",
    "DetectorFactory",
    "episode_start_mask",
    "newest_samples",
    "starting_rows",
]
