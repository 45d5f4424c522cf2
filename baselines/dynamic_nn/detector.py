"""The patan2007 dynamic-network detectors as batched, causal SB3-style policies.

Two detectors, one per training mode:

* :class:`RankedDynamicNNDetector` (``make_detector``, the board row ``dynamic-nn-patan2007``
  on ``DCMotor-Fault-v1``): the network of :mod:`baselines.dynamic_nn.ranked_net` (inputs C_m,
  the load current I_g and the speed reference; started in the equilibrium of the episode's
  first sample, as the ranked env's motor starts in steady operation), trained on the ranked
  env's own data (:mod:`baselines.dynamic_nn.ranked`); its residual's class log-scores go
  through the shared decision layer (:mod:`baselines.common.decision`) with the committed
  rule ``weights/realistic/decision.json``.
* :class:`DynamicNNDetector` (paper mode, the reproduction report's, the paper's own window
  rule), described below.

Paper mode, per step ``k`` and row:

1. residual ``r(k) = T(k) - T_model(k)``: the measured tachometer signal minus the output of the
   committed dynamic network (eqs. 3-8) driven by the control signals ``C_m(0..k-1)`` of the
   episode so far, from the network's rest state, as the paper-mode motor starts at rest
   (1 s soft start);
2. ``r(k)`` *exceeds* when its shaped density falls below the threshold, ``q(r) < T_q``
   (eqs. 19-22, alpha = 0.05), i.e. ``r`` outside the cut-offs ``[x_l, x_r]``;
3. decision with a time window of ``n = 50`` steps: the alarm is on at ``k`` when ``r`` has
   exceeded on at least ``min_exceed`` of the last 50 steps ``k-49..k``. Two readings of "if
   during the following n time steps the residual exceeded the threshold then a fault was
   signalled" are implemented: ``min_exceed = 50`` (*all* steps of the window, the literal
   reading) and ``min_exceed = 26`` (*most* of them); the report gives Table 2 for both, and
   :class:`DynamicNNDetector` defaults to :data:`DEFAULT_MIN_EXCEED` (see the report for why;
   the report's "rule of ``make_detector``" is this paper-mode default). The paper dates
   the fault at the start of the window (its t_dt of 2000 for f12 and f22), a look-ahead; a
   causal detector can only signal at the end, so every detection time here includes the
   window;
4. class, while the alarm is on: the isolation MLP 1-15-7-4 maps ``r(k)`` to a 4-bit output,
   decoded to the nearest code (eq. 28) among the ten fault classes f11..f24 (env actions
   1..10). Restricting the decoding to faults while the detector says "fault" is ours; the
   classes 11 (Km drift) and 12 (tachometer dropout) are not in the paper and are never output.

Inference is numpy only (the weights are loaded with ``safetensors.numpy``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from safetensors import safe_open
from safetensors.numpy import load_file

from baselines.common.detector_io import check_factory_arguments
from baselines.dynamic_nn import classifier
from baselines.dynamic_nn import model as net
from baselines.dynamic_nn.data import CONTROL, PAPER_CLASSES, TACHOMETER
from baselines.dynamic_nn.density import DensityShaper
from fdi_gym.detectors import BatchDetector

ENV_ID = "DCMotor-Fault-v1"
#: The paper's setting (unranked on the board): the paper-mode detector runs there.
PAPER_ENV_ID = "DCMotor-Fault-Paper-v1"
N_SIGNALS = 5
#: Time window of the decision (patan2007 §6.2), steps.
WINDOW_STEPS = 50
#: Exceeding steps in the window that raise the alarm: all of them (literal) or most of them.
MIN_EXCEED_ALL, MIN_EXCEED_MOST = WINDOW_STEPS, WINDOW_STEPS // 2 + 1
DEFAULT_MIN_EXCEED = MIN_EXCEED_MOST
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
#: The paper-mode weights, trained on ``DCMotor-Fault-Paper-v1``: the reproduction report's.
PAPER_WEIGHTS = WEIGHTS_DIR / "paper" / "dynamic_nn.safetensors"
#: The ranked row's weights and decision rule, trained on ``DCMotor-Fault-v1``'s own data by
#: ``python -m baselines.dynamic_nn.train --variation realistic`` (:mod:`.ranked`).
RANKED_WEIGHTS_DIR = WEIGHTS_DIR / "realistic"
#: The envs of the board row (``leaderboard/references.py`` reads them): the ranked env and
#: the paper's setting (unranked), each with the training log of its committed weights.
SUPPORTED_ENVS = (ENV_ID, PAPER_ENV_ID)
TRAINING_LOGS = {
    ENV_ID: "baselines/dynamic_nn/weights/realistic/training_run.json",
    PAPER_ENV_ID: "baselines/dynamic_nn/weights/paper/training_run.json",
}

#: Per row: (phi1(k-1) (n, 3), z1(k-1) (n, 3), phi2(k-1) (n, 6), u(k) = C_m(k-1) / 10 (n,),
#: exceedance flags of the last WINDOW_STEPS steps, oldest first (n, WINDOW_STEPS)).
State = tuple[
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.float64],
    NDArray[np.bool_],
]


class DynamicNNDetector(BatchDetector):
    """Batched causal detector (:class:`fdi_gym.detectors.BatchDetector`); its state, the
    network's and the decision window's of every row, travels in ``predict``'s ``state``
    (:data:`State`, SB3's recurrent style): ``state=None`` starts every row at rest, a given
    state is never modified. ``observation`` may hold ``history`` samples; only the newest
    (its last 5 entries) is used, the past comes from ``state``."""

    n_signals = N_SIGNALS

    def __init__(
        self, weights_path: str | Path = PAPER_WEIGHTS, min_exceed: int = DEFAULT_MIN_EXCEED
    ) -> None:
        if not 1 <= min_exceed <= WINDOW_STEPS:
            raise ValueError(f"min_exceed must be in 1..{WINDOW_STEPS}, got {min_exceed}")
        tensors = load_file(str(weights_path))
        with safe_open(str(weights_path), framework="numpy") as f:
            self.model_name = (f.metadata() or {}).get("selected_model", "?")
        self.params = tensors["detector.model"]
        self.net = net.StepNet(self.params)
        w, b, alpha = tensors["density.w_b_alpha"]
        self.shaper = DensityShaper(float(w), float(b), float(alpha))
        self.classifier_scale = float(tensors["classifier.input_scale"][0])
        self.classifier_params = tensors["classifier.params"]
        self.min_exceed = int(min_exceed)
        #: Residuals (V) of the last ``predict`` call, ``(n,)``.
        self.last_residuals: NDArray[np.float64] | None = None

    # -- pieces shared by the offline and the step-wise paths ----------------------------
    def classify(self, residuals: NDArray[np.float64]) -> NDArray[np.int64]:
        """Fault class (1..10) of each residual (V), eq. (28) over the fault codes."""
        out = classifier.forward_numpy(self.classifier_params, residuals / self.classifier_scale)
        return classifier.nearest_code(out, PAPER_CLASSES)

    def residuals(self, samples: NDArray[np.floating]) -> NDArray[np.float64]:
        """Residuals (V) ``(T,)`` of one whole episode's samples ``(T, 5)``."""
        x = np.asarray(samples, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != N_SIGNALS:
            raise ValueError(f"samples must be (T, {N_SIGNALS}), got shape {x.shape}")
        model = net.simulate(self.params, net.scaled_input(x[:, CONTROL])[None])[0]
        return x[:, TACHOMETER] - model * net.OUTPUT_SCALE_V

    def episode_actions(self, samples: NDArray[np.floating]) -> NDArray[np.int64]:
        """Decisions ``(T,)`` for one whole episode (equal to stepping :meth:`predict`)."""
        r = self.residuals(samples)
        exceed = self.shaper.exceeds(r).astype(np.int64)
        counts = np.convolve(exceed, np.ones(WINDOW_STEPS, dtype=np.int64))[: r.shape[0]]
        alarm = counts >= self.min_exceed
        return np.where(alarm, self.classify(r), 0).astype(np.int64)

    # -- the policy interface (fdi_gym.detectors.BatchDetector) ----------------------------
    def resumes(self, state: State | None, n_rows: int) -> bool:
        """Load ``state`` (a copy) into the detector; False (start every row) if it is None.
        A state of another batch size raises ``ValueError``."""
        if state is None:
            return False
        if len(state) != 5:
            raise ValueError(f"state must be the 5-tuple predict returned, got {len(state)}")
        phi1, z1, phi2, u = (np.array(s, dtype=np.float64) for s in state[:4])
        window = np.array(state[4], dtype=bool)
        if (
            phi1.shape != (n_rows, net.V1)
            or phi2.shape != (n_rows, net.V2)
            or window.shape != (n_rows, WINDOW_STEPS)
        ):
            raise ValueError(
                f"state does not match {n_rows} observation row(s): got shapes "
                f"{phi1.shape}, {phi2.shape}, {window.shape}"
            )
        self.row_state = (phi1, z1, phi2, u, window)
        return True

    def start_batch(self, n_rows: int) -> None:
        phi1, z1, phi2 = net.StepNet.rest(n_rows)
        self.row_state = (
            phi1,
            z1,
            phi2,
            np.zeros(n_rows),
            np.zeros((n_rows, WINDOW_STEPS), dtype=bool),
        )

    def reset_rows(self, rows: NDArray[np.intp]) -> None:
        """An episode start puts the row's network at rest and empties its window."""
        for s in self.row_state:
            s[rows] = 0

    def update(self, samples: NDArray[np.float64]) -> NDArray[np.int64]:
        """The actions of the newest samples ``(n, 5)``; the state moves on by one step (new
        arrays: the state returned last time stays as it was)."""
        phi1, z1, phi2, u, window = self.row_state
        model, (phi1, z1, phi2) = self.net.step((phi1, z1, phi2), u)
        r = samples[:, TACHOMETER] - model * net.OUTPUT_SCALE_V
        window = np.concatenate([window[:, 1:], self.shaper.exceeds(r)[:, None]], axis=1)
        alarm = window.sum(axis=1) >= self.min_exceed
        actions = np.where(alarm, self.classify(r), 0).astype(np.int64)
        self.last_residuals = r
        self.row_state = (phi1, z1, phi2, samples[:, CONTROL] / net.INPUT_SCALE_V, window)
        return actions

    def next_state(self, state: State | None) -> State:
        return self.row_state


class RankedDynamicNNDetector(BatchDetector):
    """The ranked row's detector (:mod:`baselines.dynamic_nn.ranked`): per step and row the
    residual of the warm-started multi-input network (:mod:`baselines.dynamic_nn.ranked_net`),
    its class log-scores (density shaping and the isolation MLP,
    :func:`baselines.dynamic_nn.ranked.log_scores`) and the shared decision layer
    (:mod:`baselines.common.decision`) with the committed rule (``decision.json``). Causal,
    numpy only."""

    n_signals = N_SIGNALS

    def __init__(self, folder: str | Path = RANKED_WEIGHTS_DIR) -> None:
        import json

        from baselines.common.decision import DecisionLayer, DecisionRule
        from baselines.dynamic_nn import ranked
        from baselines.dynamic_nn import ranked_net as rnet

        folder = Path(folder)
        path, rule_path = folder / ranked.WEIGHTS_FILE, folder / ranked.DECISION_FILE
        for f in (path, rule_path):
            if not f.is_file():
                raise FileNotFoundError(
                    f"{f} is missing: python -m baselines.dynamic_nn.train "
                    "--variation realistic writes it"
                )
        tensors = load_file(str(path))
        if not np.array_equal(tensors["model.input_scales"], rnet.INPUT_SCALES):
            raise ValueError(
                f"{path} was trained with input scales "
                f"{tensors['model.input_scales']}, the code uses "
                f"{rnet.INPUT_SCALES}"
            )
        self._ranked, self._rnet = ranked, rnet
        self.net = rnet.WarmStepNet(tensors["model.params"])
        w, b, alpha = tensors["density.w_b_alpha"]
        self.shaper = DensityShaper(float(w), float(b), float(alpha))
        self.classifier_params = tensors["classifier.params"]
        self.classifier_scale = float(tensors["classifier.input_scale"][0])
        self.rule = DecisionRule.from_dict(json.loads(rule_path.read_text())["rule"])
        self.decision = DecisionLayer(self.rule, ranked.N_CLASSES)
        #: Residuals (V) of the last ``predict`` call, ``(n,)``.
        self.last_residuals: NDArray[np.float64] | None = None

    def log_scores(self, residuals: NDArray[np.float64]) -> NDArray[np.float64]:
        """Class log-scores ``(..., 13)`` of residuals (V)."""
        return self._ranked.log_scores(
            self.shaper, self.classifier_params, self.classifier_scale, residuals
        )

    def episode_actions(self, samples: NDArray[np.floating]) -> NDArray[np.int64]:
        """Decisions ``(n, T)`` of whole episodes ``(n, T, 5)`` (the training's offline path;
        equal to stepping :meth:`predict`)."""
        from baselines.common.decision import decide

        r = self.net.residuals(np.asarray(samples, dtype=np.float64))
        return decide(self.log_scores(r), self.rule)

    def start_batch(self, n_rows: int) -> None:
        self.state = self.net.equilibrium(np.zeros((n_rows, self._rnet.N_INPUTS)))
        self.u = np.zeros((n_rows, self._rnet.N_INPUTS))
        self.first = np.ones(n_rows, dtype=bool)

    def reset_rows(self, rows: NDArray[np.intp]) -> None:
        """An episode start: the row's network is warm-started at its first sample."""
        assert self.n_rows is not None
        self.first[rows] = True
        self.decision.reset(rows, self.n_rows)

    def update(self, samples: NDArray[np.float64]) -> NDArray[np.int64]:
        rnet = self._rnet
        x = samples[:, list(rnet.INPUT_COLUMNS)] / rnet.INPUT_SCALES
        if self.first.any():
            rows = np.flatnonzero(self.first)
            eq = self.net.equilibrium(x[rows])
            for s, e in zip(self.state, eq, strict=True):
                s[rows] = e
            self.u[rows] = x[rows]
            self.first[rows] = False
        y, self.state = self.net.step(self.state, self.u)
        r = samples[:, rnet.TACHOMETER] - y * rnet.OUTPUT_SCALE_V
        self.u = x
        self.last_residuals = r
        return self.decision.step(self.log_scores(r))


def make_detector(
    env_id: str, observation_space: Any, action_space: Any
) -> RankedDynamicNNDetector | DynamicNNDetector:
    """Leaderboard factory of the row ``dynamic-nn-patan2007``, by env:

    * ``DCMotor-Fault-v1`` (ranked): the detector trained on the ranked env's own data
      (``weights/realistic/``, :mod:`baselines.dynamic_nn.ranked`), with the calibrated
      decision rule of ``weights/realistic/decision.json``;
    * ``DCMotor-Fault-Paper-v1`` (the paper's setting, unranked): the paper-mode detector
      (:class:`DynamicNNDetector`: ``weights/paper/``, the paper's window rule), the
      reproduction report's, scored where it was designed.
    """
    if env_id == PAPER_ENV_ID:
        check_factory_arguments(
            "dynamic-network baseline (patan2007), paper mode",
            env_id,
            PAPER_ENV_ID,
            observation_space,
            N_SIGNALS,
            action_space,
            max(PAPER_CLASSES),
        )
        return DynamicNNDetector()
    check_factory_arguments(
        "dynamic-network baseline (patan2007)",
        env_id,
        ENV_ID,
        observation_space,
        N_SIGNALS,
        action_space,
        12,
    )
    return RankedDynamicNNDetector()
