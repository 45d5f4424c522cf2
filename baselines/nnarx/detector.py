"""The messai2005 NNARX residual detector as a batched, causal SB3-style policy.

Per step ``k`` and per tank ``i``: residual ``r_i(k) = y_i(k) - yhat_i(k)``, the measured level
minus the NNARX one-step prediction from samples ``k-1, k-2, k-3`` (the committed 21-8-1 nets;
a weight file trained on the second reading of the inputs, both levels, gives 24-8-1 nets:
its ``level_inputs`` metadata says which).
A residual *fires* when it leaves its fault-free interval ``[low_i, high_i]`` (0.5 % and 99.5 %
quantiles of fault-free residuals: 1 % per-step false-alarm probability per residual, so about
2 % for "either fires"). Decision, from which residual(s) fire (messai2005's isolation logic:
P1 faults are seen by NN1 only, V3 faults by both):

| NN1 | NN2 | action |
|-----|-----|--------|
| no  | no  | 0 (no alarm) |
| yes | no  | ``level1_bias`` |
| no  | yes | ``level2_bias`` |
| yes | yes | ``V3_stuck_at_0`` if V3 was commanded open at ``k-1``, else ``V3_stuck_at_1`` |

The last row's refinement is ours, not the paper's: a blocked valve only shows while its
command differs from the blocked value, and the command is observed. The first three steps of
an episode have no complete regressor: no residual, no alarm.

Unknown modes: the detector also abstains (no residual, no alarm) while any of the samples
``k-1, k-2, k-3`` is in a controller mode (the commands P1, V1, V3, V4) that never occurs in
the identification run. This is ours too. The env's episodes start at h1 = h2 = 0.5 m with all
controlled actuators closed, and the controller holds them there until a level leaves its band
(often for a few hundred seconds); the paper's identification run from h = 0 never visits that
mode, and a net extrapolating into it gives residuals several times the noise. messai2005
itself says the data must "represent all switching between the modes"; abstaining where they do
not is the honest alternative to thresholds wide enough to cover the extrapolation.

Weights: ``weights/paper/`` (trained on ``TwoTanks-Fault-Paper-v1``: the reproduction
report's; :func:`make_paper_detector`). ``python -m baselines.nnarx.train --variation realistic``
trains both readings on fault-free episodes of the ranked env's training set into
``weights/realistic/`` (not committed). The board row ``nnarx-messai2005`` is *not* this
per-step table: it is :mod:`baselines.nnarx.ranked` (the same residuals from nets identified on
the ranked env's data, a classifier of the residuals and the shared calibrated decision layer,
``weights/ranked/``). See :mod:`baselines.nnarx.train`.

A second reading of "the NNs ... were used in order to simulate the system behaviour"
(messai2005 §IV.C) is a free-running simulator: :meth:`NNARXDetector.simulated_residuals`
feeds the nets their own level predictions instead of the measured levels (the report runs it;
it is not the policy).

Inference is numpy only (the weights are loaded with ``safetensors.numpy``).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from safetensors import safe_open
from safetensors.numpy import load_file

from baselines.common.detector_io import check_factory_arguments
from baselines.common.thresholds import ResidualThresholds
from baselines.nnarx.data import LEVEL_INPUTS, controller_mode, level_columns
from baselines.nnarx.model import NetShape, Scaler, forward_numpy
from fdi_gym.detectors import BatchDetector
from fdi_gym.faults.two_tanks import two_tanks_catalogue
from fdi_gym.plants.two_tanks import TwoTanksPlant

ENV_ID = "TwoTanks-Fault-v1"
#: The paper's setting (unranked on the board), where the paper-mode detector was designed.
PAPER_ENV_ID = "TwoTanks-Fault-Paper-v1"
N_SIGNALS = 8  # level1, level2, P1, P2, V1, V2, V3, V4
N_LAGS = 3
_V3_COLUMN = 6
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
#: The committed weights (paper mode): the reproduction report's and the board row's.
PAPER_WEIGHTS = WEIGHTS_DIR / "paper" / "nnarx.safetensors"

#: Detector state: (last N_LAGS samples per row, oldest first, (n, 3, 8); samples seen, (n,)).
State = tuple[NDArray[np.float64], NDArray[np.int64]]


class TankModel:
    """One NNARX net with its scalers (numpy inference); ``level_columns`` are the observation
    columns of the levels in its regressor."""

    def __init__(
        self,
        tensors: dict[str, NDArray[np.float64]],
        prefix: str,
        level_columns: tuple[int, ...] = (0,),
    ) -> None:
        self.level_columns = tuple(level_columns)
        self.x_scaler = Scaler(tensors[prefix + "input_mean"], tensors[prefix + "input_std"])
        self.y_scaler = Scaler(tensors[prefix + "output_mean"], tensors[prefix + "output_std"])
        self.params = tensors[prefix + "params"]
        n_in = self.x_scaler.mean.shape[0]
        n_hidden = (self.params.shape[0] - 1) // (n_in + 2)
        self.shape = NetShape(n_in, n_hidden)
        if self.shape.n_params != self.params.shape[0]:
            raise ValueError(
                f"{prefix}params has {self.params.shape[0]} weights, which fits "
                f"no one-hidden-layer net with {n_in} inputs"
            )

    def predict(self, regressors: NDArray[np.float64]) -> NDArray[np.float64]:
        """Levels (m) ``(...,)`` from raw regressors ``(..., n_in)``."""
        z = forward_numpy(self.shape, self.params, self.x_scaler.transform(regressors))
        return self.y_scaler.inverse(z[..., None])[..., 0]


def regressors_from_lags(
    lags: NDArray[np.float64], columns: tuple[int, ...]
) -> NDArray[np.float64]:
    """NNARX regressor from the samples ``k-3, k-2, k-1`` (``(..., 3, 8)``, oldest first):
    ``[y(k-1), y(k-2), y(k-3), u(k-1), u(k-2), u(k-3)]`` as in training, ``y`` the levels of
    the observation ``columns`` (lag-major when there are two)."""
    newest_first = lags[..., ::-1, :]
    levels = newest_first[..., list(columns)].reshape(*lags.shape[:-2], N_LAGS * len(columns))
    actuators = newest_first[..., 2:].reshape(*lags.shape[:-2], 6 * N_LAGS)
    return np.concatenate([levels, actuators], axis=-1)


class NNARXDetector(BatchDetector):
    """Batched causal detector (:class:`fdi_gym.detectors.BatchDetector`); its state, the last
    :data:`N_LAGS` samples of every row, travels in ``predict``'s ``state`` (:data:`State`,
    SB3's recurrent style): ``state=None`` starts every row, a given state is never modified.
    ``observation`` may hold ``history`` samples; only the newest (its last 8 entries) is used,
    the older ones come from ``state``."""

    n_signals = N_SIGNALS

    def __init__(self, weights_path: str | Path = PAPER_WEIGHTS) -> None:
        tensors = load_file(str(weights_path))
        with safe_open(str(weights_path), framework="numpy") as f:
            config = json.loads((f.metadata() or {}).get("config", "{}"))
        #: Which levels the nets see (``baselines.nnarx.data.LEVEL_INPUTS``).
        self.level_inputs = config.get("level_inputs", "own")
        if self.level_inputs not in LEVEL_INPUTS:
            raise ValueError(
                f"{weights_path}: level_inputs {self.level_inputs!r} is not one of {LEVEL_INPUTS}"
            )
        #: The training mode of the weights ("paper" or "realistic").
        self.variation = config.get("variation", "paper")
        self.models = tuple(
            TankModel(tensors, f"nn{tank}.", level_columns(tank, self.level_inputs))
            for tank in (1, 2)
        )
        #: Controller modes (0..15, see ``controller_mode``) present in the identification run.
        self.known_modes = tensors["modes.seen"].astype(bool)
        self.thresholds = ResidualThresholds(
            tensors["thresholds.low"], tensors["thresholds.high"], 0.01
        )
        classes = two_tanks_catalogue(TwoTanksPlant()).class_names
        index = {name: i for i, name in enumerate(classes)}
        self.class_nn1_only = index["level1_bias"]
        self.class_nn2_only = index["level2_bias"]
        self.class_both_v3_open = index["V3_stuck_at_0"]
        self.class_both_v3_closed = index["V3_stuck_at_1"]
        #: Residuals (m) of the last ``predict`` call, ``(n, 2)``, NaN where undefined.
        self.last_residuals: NDArray[np.float64] | None = None

    # -- offline helpers (whole episodes; used by the report and the tests) ---------------
    def residuals(self, samples: NDArray[np.floating]) -> NDArray[np.float64]:
        """Residuals ``(T, 2)`` of one episode's samples ``(T, 8)``; NaN for ``k < 3`` and
        where the regressor holds an unknown mode."""
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != N_SIGNALS:
            raise ValueError(f"samples must be (T, {N_SIGNALS}), got shape {x.shape}")
        out = np.full((x.shape[0], 2), np.nan)
        if x.shape[0] > N_LAGS:
            windows = np.lib.stride_tricks.sliding_window_view(x[:-1], N_LAGS, axis=0)
            lags = np.moveaxis(windows, -1, 1)  # (T-3, 3, 8): samples k-3..k-1 for k = 3..T-1
            for tank, model in enumerate(self.models, start=1):
                out[N_LAGS:, tank - 1] = x[N_LAGS:, tank - 1] - model.predict(
                    regressors_from_lags(lags, model.level_columns)
                )
            out[N_LAGS:][~self.lags_known(lags)] = np.nan
        return out

    def simulated_residuals(
        self,
        samples: NDArray[np.floating],
        initial_level_m: tuple[float, float] | None = None,
    ) -> NDArray[np.float64]:
        """Free-running simulator residuals ``(..., T, 2)`` of episodes ``(..., T, 8)``: the nets
        driven by the measured actuator commands and by their *own* level predictions (each
        net's levels in its regressor from the simulated levels, never the measured ones),
        started at step 3 from the levels ``initial_level_m`` held for samples 0..2 (default:
        the measured samples 0..2). No abstention: the simulator runs through every mode, as a
        simulation of the system behaviour would; residual = measured level - simulated level,
        NaN for ``k < 3``."""
        x = np.asarray(samples, dtype=np.float64)
        if x.shape[-1] != N_SIGNALS or x.ndim < 2 or x.shape[-2] <= N_LAGS:
            raise ValueError(f"samples must be (..., T > {N_LAGS}, {N_SIGNALS}), got {x.shape}")
        sim = x[..., :2].copy()  # simulated levels; samples 0..2 seed the simulator
        if initial_level_m is not None:
            sim[..., :N_LAGS, :] = np.asarray(initial_level_m, dtype=np.float64)
        for k in range(N_LAGS, x.shape[-2]):
            lags = np.concatenate(
                [sim[..., k - N_LAGS : k, :], x[..., k - N_LAGS : k, 2:]], axis=-1
            )
            for tank, model in enumerate(self.models, start=1):
                sim[..., k, tank - 1] = model.predict(
                    regressors_from_lags(lags, model.level_columns)
                )
        out = x[..., :2] - sim
        out[..., :N_LAGS, :] = np.nan
        return out

    def lags_known(self, lags: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Are all samples of ``lags`` ``(..., 3, 8)`` in a known controller mode?"""
        return self.known_modes[controller_mode(lags)].all(axis=-1)

    def decide(
        self, residuals: NDArray[np.float64], v3_previous: NDArray[np.float64]
    ) -> NDArray[np.int64]:
        """Actions from residuals ``(..., 2)`` and the V3 command of step ``k-1`` ``(...)``."""
        fires = self.thresholds.fires(residuals)
        nn1, nn2 = fires[..., 0], fires[..., 1]
        both = np.where(v3_previous >= 0.5, self.class_both_v3_open, self.class_both_v3_closed)
        action = np.where(
            nn1 & nn2,
            both,
            np.where(nn1, self.class_nn1_only, np.where(nn2, self.class_nn2_only, 0)),
        )
        return action.astype(np.int64)

    def episode_actions(self, samples: NDArray[np.floating]) -> NDArray[np.int64]:
        """Decisions ``(T,)`` for one whole episode (equal to stepping :meth:`predict`)."""
        x = np.asarray(samples, dtype=np.float64)
        v3_previous = np.concatenate([[0.0], x[:-1, _V3_COLUMN]])
        return self.decide(self.residuals(x), v3_previous)

    # -- the policy interface (fdi_gym.detectors.BatchDetector) ----------------------------
    def resumes(self, state: State | None, n_rows: int) -> bool:
        """Load ``state`` (a copy) into the detector; False (start every row) if it is None.
        A state of another batch size raises ``ValueError``."""
        if state is None:
            return False
        lags, seen = np.array(state[0], dtype=np.float64), np.array(state[1], dtype=np.int64)
        if lags.shape != (n_rows, N_LAGS, N_SIGNALS) or seen.shape != (n_rows,):
            raise ValueError(
                f"state does not match {n_rows} observation row(s): expected shapes "
                f"({n_rows}, {N_LAGS}, {N_SIGNALS}) and ({n_rows},), got {lags.shape} and "
                f"{seen.shape}"
            )
        self.lags, self.seen = lags, seen
        return True

    def start_batch(self, n_rows: int) -> None:
        self.lags = np.zeros((n_rows, N_LAGS, N_SIGNALS))
        self.seen = np.zeros(n_rows, dtype=np.int64)

    def reset_rows(self, rows: NDArray[np.intp]) -> None:
        """An episode start clears the row's buffer."""
        self.lags[rows] = 0.0
        self.seen[rows] = 0

    def step_residuals(self, samples: NDArray[np.float64]) -> NDArray[np.float64]:
        """The residuals ``(n, 2)`` (m; NaN where undefined) of the newest samples ``(n, 8)``
        from the lags before them; then the lags move on by one sample (new arrays: the state
        returned last time stays as it was). Causal: step ``k``'s residual uses samples
        ``k-3 .. k`` only."""
        lags, seen = self.lags, self.seen
        residuals = np.full((len(samples), 2), np.nan)
        ready = seen >= N_LAGS
        ready[ready] = self.lags_known(lags[ready])
        if ready.any():
            for tank, model in enumerate(self.models, start=1):
                prediction = model.predict(regressors_from_lags(lags[ready], model.level_columns))
                residuals[ready, tank - 1] = samples[ready, tank - 1] - prediction
        self.lags = np.concatenate([lags[:, 1:], samples[:, None]], axis=1)
        self.seen = seen + 1
        self.last_residuals = residuals
        return residuals

    def update(self, samples: NDArray[np.float64]) -> NDArray[np.int64]:
        """The actions of the newest samples ``(n, 8)`` (the paper's per-step table, see the
        module docstring); the lags move on by one sample."""
        v3_previous = self.lags[:, -1, _V3_COLUMN]
        return self.decide(self.step_residuals(samples), v3_previous)

    def next_state(self, state: State | None) -> State:
        return self.lags, self.seen


def make_paper_detector(env_id: str, observation_space: Any, action_space: Any) -> NNARXDetector:
    """The paper-mode NNARX detector for ``TwoTanks-Fault-Paper-v1`` (the paper's setting)
    or ``TwoTanks-Fault-v1`` (any ``history``): the paper-mode weights (trained on
    ``TwoTanks-Fault-Paper-v1``) and the paper's per-step rule (the spec
    ``baselines.nnarx.detector:make_paper_detector`` evaluates it). The board row's factory
    is :func:`baselines.nnarx.ranked.make_detector`, which gives this detector in the paper's
    setting."""
    detector = NNARXDetector(PAPER_WEIGHTS)
    check_factory_arguments(
        "NNARX baseline (messai2005)",
        env_id,
        PAPER_ENV_ID if env_id == PAPER_ENV_ID else ENV_ID,
        observation_space,
        N_SIGNALS,
        action_space,
        max(detector.class_both_v3_closed, detector.class_nn2_only),
    )
    return detector
