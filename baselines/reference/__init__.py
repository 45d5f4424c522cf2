"""Reference detectors of the leaderboard (no learning, no labels).

* :mod:`baselines.reference.trivial` -- ``always_alarm`` and ``never_alarm``: the floor every
  detector must beat (both score about 0 or below on the ranking score).
* :mod:`baselines.reference.cusum` -- classical two-sided CUSUMs on physics-model residuals, one
  detector per env (a plant's own module ``cusum_<spec.name>``, as
  :mod:`baselines.reference.cusum_three_tanks`, is found by its name); their thresholds come
  from fault-free runs (:mod:`baselines.reference.calibration`).
* :mod:`baselines.reference.oracle` -- PRIVILEGED: the exact-model oracle, the board's ceiling
  estimate (given the true plant parameters; never ranked); a plant's model is
  ``oracle/<spec.name>.py``, which :mod:`baselines.reference.ekf_glr` shares.

A plant-specific detector's module declares the envs it serves (``SUPPORTED_ENVS``; none
declared: every env), which ``leaderboard/references.py`` reads (``docs/adding_a_plant.md``).

Each detector is a :class:`fdi_gym.detectors.BatchDetector` behind a factory for the
leaderboard's detector protocol (:class:`fdi_gym.detectors.Detector`), e.g.
``python -m leaderboard evaluate baselines.reference.cusum:cusum --env TwoTanks-Fault-v1``.
"""
