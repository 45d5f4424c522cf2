"""NNARX residual detector of Messai et al. (2005) for ``TwoTanks-Fault-v1``.

* :mod:`baselines.nnarx.train`: ``python -m baselines.nnarx.train --seed 0`` retrains the
  committed weights (``weights/``) bit for bit.
* :mod:`baselines.nnarx.detector`: the detector (``make_detector`` for the leaderboard).
* :mod:`baselines.nnarx.report`: ``python -m baselines.nnarx.report`` regenerates
  ``baselines/results/nnarx.md``, ``nnarx.json`` and the figures.
"""

from baselines.nnarx.detector import NNARXDetector, make_detector

__all__ = ["NNARXDetector", "make_detector"]
