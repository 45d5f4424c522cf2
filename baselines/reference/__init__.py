"""Reference detectors of the leaderboard (no learning, no labels).

* :mod:`baselines.reference.trivial` -- ``always_alarm`` and ``never_alarm``: the floor every
  detector must beat (both score about 0 or below on the ranking score).
* :mod:`baselines.reference.cusum` -- classical two-sided CUSUMs on physics-model residuals, one
  detector per env (the three tanks' in :mod:`baselines.reference.cusum_three_tanks`); their
  thresholds come from fault-free runs (:mod:`baselines.reference.calibration`).
* :mod:`baselines.reference.oracle` -- PRIVILEGED: the exact-model oracle, the board's ceiling
  estimate (given the true plant parameters; never ranked).

Each detector is a :class:`fdi_gym.detectors.BatchDetector` behind a factory for the
leaderboard's detector protocol (:class:`fdi_gym.detectors.Detector`), e.g.
``python -m leaderboard evaluate baselines.reference.cusum:cusum --env TwoTanks-Fault-v1``.
"""
