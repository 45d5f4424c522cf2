"""NNARX residual detector of Messai et al. (2005) for ``TwoTanks-Fault-v1``.

* :mod:`baselines.nnarx.train`: ``python -m baselines.nnarx.train --seed 0`` retrains the
  committed paper-mode weights (``weights/paper/``) bit for bit.
* :mod:`baselines.nnarx.detector`: the paper-mode detector (the paper's per-step residual
  table), the reproduction report's.
* :mod:`baselines.nnarx.report`: ``python -m baselines.nnarx.report`` regenerates
  ``baselines/results/nnarx.md``, ``nnarx.json`` and the figures.
* :mod:`baselines.nnarx.ranked`: the board row ``nnarx-messai2005`` (``make_detector`` for the
  leaderboard): the NNARX residuals of nets identified on the ranked env's data, a classifier
  of the residuals, the shared calibrated decision layer; weights ``weights/ranked/``.
* :mod:`baselines.nnarx.train_ranked`: ``python -m baselines.nnarx.train_ranked --seed 0``
  retrains ``weights/ranked/`` in one command.
"""

from baselines.nnarx.detector import NNARXDetector, make_paper_detector
from baselines.nnarx.ranked import RankedNNARXDetector, make_detector

__all__ = ["NNARXDetector", "RankedNNARXDetector", "make_detector", "make_paper_detector"]
