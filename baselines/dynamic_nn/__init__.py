"""Dynamic neural network detector of Patan, Korbicz and Glowacki (2007) for
``DCMotor-Fault-v1``.

* :mod:`baselines.dynamic_nn.train`: ``python -m baselines.dynamic_nn.train --seed 0``
  retrains the committed weights (``weights/``) bit for bit.
* :mod:`baselines.dynamic_nn.detector`: the detector (``make_detector`` for the leaderboard).
* :mod:`baselines.dynamic_nn.report`: ``python -m baselines.dynamic_nn.report`` regenerates
  ``baselines/results/dynamic_nn.md``, ``dynamic_nn.json`` and the figures.
"""

from baselines.dynamic_nn.detector import DynamicNNDetector, make_detector

__all__ = ["DynamicNNDetector", "make_detector"]
