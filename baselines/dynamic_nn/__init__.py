"""Dynamic neural network detector of Patan, Korbicz and Glowacki (2007) for
``DCMotor-Fault-v1`` (``README.md`` beside this file: the two training modes).

* :mod:`baselines.dynamic_nn.train`: ``python -m baselines.dynamic_nn.train --seed 0``
  retrains the paper-mode weights (``weights/paper/``, the reproduction report's) bit for bit;
  ``--variation realistic`` the board row's (``weights/realistic/``, :mod:`.ranked`).
* :mod:`baselines.dynamic_nn.detector`: the detectors (``make_detector`` for the leaderboard:
  the ranked row, with the shared decision layer).
* :mod:`baselines.dynamic_nn.report`: ``python -m baselines.dynamic_nn.report`` regenerates
  ``baselines/results/dynamic_nn.md``, ``dynamic_nn.json`` and the figures (paper mode).
"""

from baselines.dynamic_nn.detector import (
    DynamicNNDetector,
    RankedDynamicNNDetector,
    make_detector,
)

__all__ = ["DynamicNNDetector", "RankedDynamicNNDetector", "make_detector"]
