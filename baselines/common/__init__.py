"""Pieces shared by the paper baselines (``baselines.nnarx``, ``baselines.dynamic_nn``).

* :mod:`baselines.common.lm`: Levenberg-Marquardt least squares on torch (Jacobians by
  ``torch.func``), with a mask for pruned weights.
* :mod:`baselines.common.pruning`: Optimal Brain Surgeon pruning on the Gauss-Newton Hessian.
* :mod:`baselines.common.windowing`: lagged regressors (NNARX inputs) and sliding windows.
* :mod:`baselines.common.thresholds`: thresholds from a fault-free residual distribution.
* :mod:`baselines.common.detector_io`: input checks of a batched detector's ``predict``.
* :mod:`baselines.common.determinism`: single-threaded, deterministic torch for reproducible
  weight files.
"""

from baselines.common.determinism import deterministic_torch
from baselines.common.lm import LMResult, levenberg_marquardt, per_sample_residuals
from baselines.common.pruning import OBSStep, obs_prune, obs_saliencies
from baselines.common.thresholds import ResidualThresholds, false_alarm_rate, fit_thresholds
from baselines.common.windowing import lagged_regressors, sliding_windows

__all__ = [
    "LMResult",
    "OBSStep",
    "ResidualThresholds",
    "deterministic_torch",
    "false_alarm_rate",
    "fit_thresholds",
    "lagged_regressors",
    "levenberg_marquardt",
    "obs_prune",
    "obs_saliencies",
    "per_sample_residuals",
    "sliding_windows",
]
