"""The board row ``nnarx-messai2005`` on the ranked ``TwoTanks-Fault-v1``: messai2005's NNARX
residuals, a neural classifier of those residuals, the shared decision layer.

messai2005 generates one residual per tank, the measured level minus the one-step NNARX
prediction, and isolates from *which* residual leaves its fault-free band (P1 and sensor-1
faults: NN1 only; sensor-2 faults: NN2 only; V3: both). The paper-mode detector
(:class:`baselines.nnarx.detector.NNARXDetector`, the reproduction report's) applies that table
per step at a 1 % per-residual false-alarm probability. On the ranked env, where every episode
is another plant of the parameter spread and 15 fault classes are scored, that per-step rule
alarms in nearly every fault-free episode. This module applies the method as a user of the
benchmark would, with the benchmark's own data:

1. **Residuals**: the paper's 21-8-1 NNARX nets per tank (own level lags, six actuator
   commands, n_a = n_b = 3, n_k = 1, Levenberg-Marquardt from random starts), identified on
   fault-free episodes of the ranked env's training set (:mod:`baselines.nnarx.data`,
   ``realistic``), ``r_i(k) = y_i(k) - yhat_i(k)``, causal (samples ``k-3 .. k``).
2. **Classifier of the residuals** (ours: the paper's isolation is the table above, not a
   trained model; a table of two signs cannot tell 15 classes apart). Per step, from the two
   residuals only (in units of the 0.01 m sensor noise; 0 where the nets abstain) and the
   commands the nets saw: :data:`RAW_NAMES`, the residuals, their products with the six
   commands of step ``k-1`` (a blocked actuator shows only while its command differs from the
   blocked value: the paper's "detection times depend on the current mode"), their squares (a
   frozen sensor's residual loses the sensor noise) and "the residuals are defined"; then
   exponential running means over :data:`TIME_CONSTANTS` steps **minus the episode's own
   baseline** (the running mean up to the env's first possible onset, public: each rig of
   the spread biases the average model's residuals its own way). An MLP
   (:mod:`baselines.learned.model`'s, torch to train, numpy to run) maps them to the 15 class
   logits. Trained on the ``two_tanks_ranked`` dataset (every class, drawn like the splits,
   seeds disjoint from dev, test and the calibration episodes).
3. **Decision**: :mod:`baselines.common.decision` -- fault log-odds above a threshold
   calibrated on fault-free calibration episodes (:mod:`fdi_gym.benchmark.calibration`) to at
   most 5 % alarmed episodes, held, with the persistence, margin and class rule tuned on the
   dev split (``decision.json``).

Weights: ``weights/ranked/`` (``nnarx.safetensors``, ``classifier.safetensors``,
``decision.json``, ``training_log.json``, ``training_run.json``), retrained by one command,
:mod:`baselines.nnarx.train_ranked`. No torch is imported here.

Measured (figures in the files, not here): on the dev split, and on the test split's public
seeds, through the real evaluator (sandboxed, default limits), into one store of its own::

    python -m leaderboard evaluate baselines.nnarx:make_detector --name nnarx-messai2005 \
        --env TwoTanks-Fault-v1 --split dev --store STORE \
        --json baselines/nnarx/results/dev_ranked.json
    python -m leaderboard evaluate baselines.nnarx:make_detector --name nnarx-messai2005 \
        --env TwoTanks-Fault-v1 --split test --public-test --store STORE
    python -m leaderboard show --store STORE --markdown baselines/nnarx/results/board_ranked.md

``results/dev_ranked.json`` holds the dev split's per-episode records,
``results/board_ranked.md`` both runs' isolation scores with their 95 % intervals, the
fault-free episodes alarmed and the per-class terms. The dev score is optimistic for this
row: its persistence, margin and class rule were chosen on dev (``decision.json``: every
candidate tried); the ranked figure is the secret test split's. The threshold is the
calibration rule's (:func:`baselines.common.decision.calibrate_threshold`: at most 10 of the
200 calibration episodes alarm), so about 5 % of new fault-free episodes are expected to
alarm, a few more or fewer on a finite split.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.common.decision import DecisionLayer, DecisionRule
from baselines.common.detector_io import check_factory_arguments
from baselines.learned.features import baseline_relative_means
from baselines.learned.model import forward_numpy, load_weights, standardise
from baselines.nnarx.detector import N_SIGNALS, PAPER_ENV_ID, NNARXDetector, make_paper_detector
from fdi_gym.detectors import BatchDetector

ENV_ID = "TwoTanks-Fault-v1"
RANKED_DIR = Path(__file__).resolve().parent / "weights" / "ranked"
#: The envs of the board row (``leaderboard/references.py`` reads them): the ranked env and
#: the paper's setting (unranked), each with the training log of its committed weights.
SUPPORTED_ENVS = (ENV_ID, PAPER_ENV_ID)
TRAINING_LOGS = {
    ENV_ID: "baselines/nnarx/weights/ranked/training_run.json",
    PAPER_ENV_ID: "baselines/nnarx/weights/paper/training_run.json",
}
NNARX_FILE = "nnarx.safetensors"
CLASSIFIER_FILE = "classifier.safetensors"
DECISION_FILE = "decision.json"
#: The residuals' unit in the features: the level sensors' noise sigma (m).
NOISE_STD_M = 0.01
#: Time constants (steps) of the residual features' running means.
TIME_CONSTANTS = (4, 16, 64, 256)
ACTUATORS = ("P1", "P2", "V1", "V2", "V3", "V4")
#: The per-step raw signals, all from the two residuals and the commands the nets saw.
RAW_NAMES = (
    ["r1", "r2"] + [f"r{i}*{a}" for i in (1, 2) for a in ACTUATORS] + ["r1^2", "r2^2", "defined"]
)


class ResidualFeatures:
    """Streaming causal features of the two NNARX residuals, a batch of episodes at a time
    (module docstring, step 2).

    Args:
        commission_end: the step from which each episode's baseline is frozen (the env's first
            possible onset).
    """

    def __init__(self, commission_end: int) -> None:
        self.commission_end = int(commission_end)
        self.alphas = np.array([1.0 / tau for tau in TIME_CONSTANTS])
        self._batch = 0

    @property
    def n_features(self) -> int:
        return len(RAW_NAMES) * (1 + len(TIME_CONSTANTS))

    @property
    def feature_names(self) -> list[str]:
        return list(RAW_NAMES) + [
            f"ema{tau}({n})-base" for tau in TIME_CONSTANTS for n in RAW_NAMES
        ]

    def reset(self, rows: Any, batch: int) -> None:
        """Start new episodes in ``rows`` (a new batch size resets every row)."""
        n_raw = len(RAW_NAMES)
        if batch != self._batch:
            self._batch = batch
            self.step_index = np.zeros(batch, dtype=np.int64)
            self.ema = np.zeros((batch, len(TIME_CONSTANTS), n_raw))
            self.base_sum = np.zeros((batch, n_raw))
            self.base_count = np.zeros(batch)
            rows = np.arange(batch)
        rows = np.asarray(rows, dtype=np.intp)
        self.step_index[rows] = 0
        self.ema[rows] = 0.0
        self.base_sum[rows] = 0.0
        self.base_count[rows] = 0.0

    @staticmethod
    def raw(residuals_m: NDArray[np.float64], commands: NDArray[np.float64]) -> NDArray[np.float64]:
        """:data:`RAW_NAMES` ``(batch, 17)`` from residuals ``(batch, 2)`` (m, NaN where
        undefined) and the commands of step ``k-1`` ``(batch, 6)``."""
        defined = np.isfinite(residuals_m).all(axis=1)
        r = np.where(defined[:, None], residuals_m, 0.0) / NOISE_STD_M
        products = (r[:, :, None] * commands[:, None, :]).reshape(len(r), -1)
        return np.concatenate([r, products, r * r, defined[:, None].astype(np.float64)], axis=1)

    def step(
        self, residuals_m: NDArray[np.float64], commands: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        """The features ``(batch, n_features)`` float32 of this step."""
        if residuals_m.shape != (self._batch, 2):
            raise ValueError(
                f"residuals must be ({self._batch}, 2) (call reset first), got "
                f"shape {residuals_m.shape}"
            )
        raw = self.raw(residuals_m, commands)
        self.ema, relative = baseline_relative_means(
            self.ema,
            self.base_sum,
            self.base_count,
            raw,
            self.step_index,
            self.commission_end,
            self.alphas,
        )
        self.step_index += 1
        return np.concatenate([raw, relative], axis=1).astype(np.float32)


class RankedNNARXDetector(BatchDetector):
    """The ranked row's detector (module docstring): NNARX residuals -> residual features ->
    classifier logits -> :class:`~baselines.common.decision.DecisionLayer`, step by step,
    batched, causal (step ``k`` uses samples up to ``k``). State lives in the detector (the
    :class:`~fdi_gym.detectors.BatchDetector` default).

    Args:
        nnarx: the residual generator (its lag buffer is driven by this detector).
        classifier: the MLP tensors and the feature ``mean`` / ``std``
            (:func:`baselines.learned.model.load_weights`).
        rule: the decision rule.
        n_classes: the env's classes, fault-free included.
        first_onset: the env's first possible onset.
    """

    n_signals = N_SIGNALS

    def __init__(
        self,
        nnarx: NNARXDetector,
        classifier: dict[str, NDArray[np.float32]],
        rule: DecisionRule,
        n_classes: int,
        first_onset: int,
    ) -> None:
        self.nnarx = nnarx
        self.features = ResidualFeatures(first_onset)
        self.classifier = classifier
        if classifier["mean"].shape != (self.features.n_features,):
            raise ValueError(
                f"the classifier standardises {classifier['mean'].shape} "
                f"features, the residual features are {self.features.n_features}"
            )
        self.decision = DecisionLayer(rule, n_classes)

    def start_batch(self, n_rows: int) -> None:
        self.nnarx.start_batch(n_rows)

    def reset_rows(self, rows: NDArray[np.intp]) -> None:
        assert self.n_rows is not None  # the base sets it before the first reset
        self.nnarx.reset_rows(rows)
        self.features.reset(rows, self.n_rows)
        self.decision.reset(rows, self.n_rows)

    def step_logits(self, samples: NDArray[np.float64]) -> NDArray[np.float32]:
        """Class logits ``(n, n_classes)`` of this step's samples ``(n, 8)`` (the state
        advances by one step)."""
        commands = self.nnarx.lags[:, -1, 2:]  # step k-1's commands, before the lags move on
        residuals = self.nnarx.step_residuals(samples)
        feats = self.features.step(residuals, commands)
        return forward_numpy(
            self.classifier, standardise(feats, self.classifier["mean"], self.classifier["std"])
        )

    def update(self, samples: NDArray[np.float64]) -> NDArray[np.int64]:
        return self.decision.step(self.step_logits(samples))

    def episode_logits(self, observations: NDArray[Any], chunk: int = 64) -> NDArray[np.float32]:
        """Logits ``(n, steps, n_classes)`` of whole episodes ``(n, steps, 8)``, the same
        arithmetic as :meth:`predict` step by step (for calibration and tuning); the
        detector's batch state is left reset."""
        obs = np.asarray(observations, dtype=np.float64)
        out = []
        for start in range(0, len(obs), chunk):
            part = obs[start : start + chunk]
            self.n_rows = len(part)
            self.start_batch(len(part))
            self.reset_rows(np.arange(len(part)))
            out.append(
                np.stack([self.step_logits(part[:, k]) for k in range(part.shape[1])], axis=1)
            )
        self.n_rows = None
        return np.concatenate(out)


def load_ranked_detector(folder: str | Path | None = None) -> RankedNNARXDetector:
    """The ranked detector of the files in ``folder`` (default: the committed
    ``weights/ranked/``); a missing file raises an error naming the training command."""
    import gymnasium as gym

    import fdi_gym  # noqa: F401  (registers the envs)

    folder = RANKED_DIR if folder is None else Path(folder)
    for name in (NNARX_FILE, CLASSIFIER_FILE, DECISION_FILE):
        if not (folder / name).is_file():
            raise FileNotFoundError(
                f"{folder / name} is missing: it is written by "
                "python -m baselines.nnarx.train_ranked"
            )
    nnarx = NNARXDetector(folder / NNARX_FILE)
    classifier, _ = load_weights(folder / CLASSIFIER_FILE)
    rule = DecisionRule.from_dict(json.loads((folder / DECISION_FILE).read_text())["rule"])
    env = gym.make(ENV_ID).unwrapped
    return RankedNNARXDetector(
        nnarx, classifier, rule, len(env.catalogue.class_names), int(env.catalogue.onset_range[0])
    )


def make_detector(
    env_id: str, observation_space: Any, action_space: Any
) -> RankedNNARXDetector | NNARXDetector:
    """Leaderboard factory (``baselines.nnarx:make_detector``) of the row
    ``nnarx-messai2005``, by env: on ``TwoTanks-Fault-v1`` (ranked) the ranked row's detector
    (any ``history``), from the committed ``weights/ranked/``; on ``TwoTanks-Fault-Paper-v1``
    (the paper's setting, unranked) the paper-mode detector of the reproduction report,
    :func:`baselines.nnarx.detector.make_paper_detector`."""
    if env_id == PAPER_ENV_ID:
        return make_paper_detector(env_id, observation_space, action_space)
    check_factory_arguments(
        "NNARX baseline (messai2005)", env_id, ENV_ID, observation_space, N_SIGNALS, action_space, 1
    )
    detector = load_ranked_detector()
    n = getattr(action_space, "n", None)
    if n != detector.decision.n_classes:
        raise ValueError(
            f"action_space must be the env's Discrete({detector.decision.n_classes})"
            f", got {action_space}"
        )
    return detector
