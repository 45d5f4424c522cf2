"""Pieces shared by the paper baselines (``baselines.nnarx``, ``baselines.dynamic_nn``).

* :mod:`baselines.common.lm`: Levenberg-Marquardt least squares on torch (Jacobians by
  ``torch.func``), with a mask for pruned weights.
* :mod:`baselines.common.pruning`: Optimal Brain Surgeon pruning on the Gauss-Newton Hessian.
* :mod:`baselines.common.windowing`: lagged regressors (NNARX inputs) and sliding windows.
* :mod:`baselines.common.thresholds`: thresholds from a fault-free residual distribution.
* :mod:`baselines.common.detector_io`: a leaderboard factory's argument checks, and the input
  checks of a batched ``predict`` (re-exported from :mod:`fdi_gym.detectors.batch`).
* :mod:`baselines.common.determinism`: single-threaded, deterministic torch for reproducible
  weight files.
* :mod:`baselines.common.plant_modules`: a plant's own detector module (the oracle's model,
  a CUSUM), found by the plant's spec name.
* :mod:`baselines.common.ranked_training`: the steps the ranked rows' training scripts share
  (their settings' checks, the labelled steps, the decision step); their wall-time laps and
  recorded command are :mod:`baselines.common.training_run`'s.

The names below are re-exported lazily (PEP 562): importing one submodule, say
``detector_io`` for a CUSUM that needs no torch, must not import torch (about 1 s per detector
process, which the leaderboard pays once per chunk).
"""

from __future__ import annotations

import importlib
from typing import Any

#: Re-exported name -> the submodule that defines it.
_EXPORTS = {
    "deterministic_torch": "determinism",
    "LMResult": "lm",
    "levenberg_marquardt": "lm",
    "per_sample_residuals": "lm",
    "OBSStep": "pruning",
    "obs_prune": "pruning",
    "obs_saliencies": "pruning",
    "ResidualThresholds": "thresholds",
    "false_alarm_rate": "thresholds",
    "fit_thresholds": "thresholds",
    "lagged_regressors": "windowing",
    "sliding_windows": "windowing",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
