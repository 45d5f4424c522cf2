"""Non-privileged model-based reference ``ekf-glr``: the oracle's EKF and GLR bank
(:mod:`baselines.reference.oracle`) run on the **nominal** plant parameters, with the episode's
drawn parameters estimated online in a fault-free adaptation period, and a GLR threshold
calibrated on fault-free calibration episodes.

It is an ordinary submission-style detector (sandboxed; the factory takes ``env_id``,
``observation_space`` and ``action_space`` only, like :func:`baselines.reference.cusum.cusum`).
What it knows of the plant is public: the env's plant and fault catalogue as the env builds
them (``gym.make(env_id).unwrapped.plant``: the nominal parameter values, the tolerance bands'
widths, the disturbances' laws, the catalogue's onset range and size bands). It never sees an
episode's drawn parameters, ``info`` or the evaluator's privileged data: the parameter rows
handed to the oracle's plant models are built from the nominal values
(:func:`nominal_rows`), and then from its own estimates.

Method
------

1. **Adaptation (steps ``0 .. adapt_steps - 1``).** An EKF on the oracle's plant model
   (:class:`~baselines.reference.oracle.core.PlantModel`: the same state, disturbances,
   integrator and noise laws), its state augmented with the relative deviations ``theta`` of the
   parameters whose tolerance band matters (:data:`ESTIMATED`: the two tanks' pump flows and
   four pipe sections; the DC motor's torque constant, inertia and frictions; the three tanks'
   outflow coefficients and pump gains). ``theta`` starts at 0 with the variance of its uniform
   band (``spread^2 / 3``) and is a random walk of :data:`THETA_WALK` per sample (the drawn
   parameters are constant; the walk only keeps the filter from locking up on a linearisation
   error). Its Jacobian is a finite difference of the oracle's own transition with the
   parameter moved. ``adapt_steps`` is the catalogue's first possible onset
   (``catalogue.onset_range[0]``: 600 on the two tanks, 1000 on the DC motor and the three
   tanks), public, so the adaptation data are fault-free by the env's promise.
2. **Detection (from ``adapt_steps`` on).** The plant model is rebuilt once with the estimated
   parameters (``nominal x (1 + theta)``, clipped to the tolerance band) and the oracle's
   :class:`~baselines.reference.oracle.core.GLRBankDetector` runs on it unchanged: the filter
   continues from the adapted state, the GLR bank's candidate onsets start at ``adapt_steps``,
   no alarm before it.

Why an adaptation period and not a state augmented for the whole episode: the parameters are
constant, so the data of the fault-free period identify them as well as the filter can;
keeping them in the state afterwards would let the filter absorb slow faults (a leak is an
outlet section change, a worn pump a pump-gain change, a Km drift a torque-constant change)
into the parameters -- the GLR would have to model that reaction too, for every mode -- and
would cost ``1 + q`` transitions per step for the whole episode instead of the adaptation
period. What it cannot do: a parameter the adaptation data do not excite (a valve that stayed
closed, a constant speed) stays near nominal, and the residual model error is left to the
threshold.

Threshold. ``G >= threshold`` with ``threshold`` from :data:`THRESHOLDS_FILE`, chosen by
``python -m baselines.reference.ekf_glr_calibrate``: the peaks of ``G`` over the benchmark zone
on 128 fault-free calibration episodes (:mod:`fdi_gym.benchmark.calibration`) give, for each
false-alarm rate ``alpha`` up to 5 %, the lowest threshold at which at most ``floor(alpha x
128)`` of them alarm; the rate whose replayed decisions score best on
the dev split is chosen (the test split is never used). See ``baselines/reference/README.md``.
"""

# The Kalman filter's matrices keep their textbook names (A, H, K, P, Q, R, S).
# ruff: noqa: N806
from __future__ import annotations

import importlib
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from baselines.reference.oracle import SETTINGS as ORACLE_SETTINGS
from baselines.reference.oracle import make_model, plant_module
from baselines.reference.oracle.core import GLRBankDetector, PlantModel
from fdi_gym.benchmark.privileged import episode_parameters


def oracle_module(name: str) -> Any:
    """The oracle's model module of the plant whose spec is named ``name``."""
    return importlib.import_module(plant_module(name))


__all__ = [
    "ESTIMATED",
    "SETTINGS",
    "SUPPORTED_ENVS",
    "THETA_WALK",
    "THRESHOLDS_FILE",
    "AdaptiveGLRDetector",
    "calibrated_threshold",
    "ekf_glr",
    "nominal_rows",
]

#: Per env: the ``plant.parameter_names`` estimated in the adaptation period, the ``ESTIMATED``
#: of the oracle's model module of the plant (``baselines/reference/oracle/<spec.name>.py``),
#: for every plant whose module declares it, in suite order.
ESTIMATED: dict[str, tuple[str, ...]] = {
    env_id: estimated
    for env_id, settings in ORACLE_SETTINGS.items()
    if (estimated := getattr(oracle_module(settings[0]), "ESTIMATED", None)) is not None
}
#: Per env: (onset spacing, slots, settling steps after the alarm or None): the oracle's
#: (``baselines.reference.oracle.SETTINGS``). The GLR threshold is :func:`calibrated_threshold`.
SETTINGS: dict[str, tuple[int, int, int | None]] = {
    env_id: settings[3:] for env_id, settings in ORACLE_SETTINGS.items()
}
#: The envs of the row (``leaderboard/references.py`` reads them): the oracle's with a list of
#: estimated parameters here, in suite order.
SUPPORTED_ENVS = tuple(env_id for env_id in ORACLE_SETTINGS if env_id in ESTIMATED)
#: The thresholds, written by ``python -m baselines.reference.ekf_glr_calibrate`` (fault-free
#: calibration episodes for the false-alarm rate, <= 5 %; the dev split to choose it), with the
#: calibration peaks and the table they were chosen from.
THRESHOLDS_FILE = Path(__file__).with_name("ekf_glr_thresholds.json")
#: Random walk of each relative parameter deviation per sample in the adaptation filter.
THETA_WALK = 1e-5
#: Relative step of a parameter for the finite-difference Jacobian.
THETA_EPS = 1e-3


def nominal_rows(plant: Any, values: np.ndarray) -> list[dict[str, Any]]:
    """Parameter rows in the format the oracle's plant models take (their ``plant_parameters``)
    holding ``values`` ``(n_parameters, B)``: the nominal values, or this detector's own
    estimates -- never an episode's drawn ones. :func:`fdi_gym.benchmark.privileged.
    episode_parameters` only lays the given values out (with the env's parameter dataclass)."""
    return episode_parameters(plant, values)


def calibrated_threshold(env_id: str) -> float:
    """The GLR threshold of ``env_id`` in :data:`THRESHOLDS_FILE` (a clear error without)."""
    data = json.loads(THRESHOLDS_FILE.read_text()) if THRESHOLDS_FILE.exists() else {}
    entry = data.get("envs", {}).get(env_id)
    if entry is None:
        raise ValueError(
            f"no calibrated ekf-glr threshold for {env_id} in {THRESHOLDS_FILE}: "
            f"run python -m baselines.reference.ekf_glr_calibrate --env {env_id}"
        )
    return float(entry["threshold"])


class AdaptiveGLRDetector(GLRBankDetector):
    """The oracle's GLR bank on a plant model whose parameters are estimated in a fault-free
    adaptation period (see the module docstring). Rows run in lockstep (as the evaluator runs
    them); the model is built for the batch's size when the batch starts.

    Args:
        env_id: the env (its plant, catalogue and onset range are read from ``gym.make``).
        threshold, onset_spacing, n_slots, settle_steps, record: as
            :class:`~baselines.reference.oracle.core.GLRBankDetector`.
        estimated: the ``plant.parameter_names`` estimated (empty: the nominal model).
        adapt_steps: length of the adaptation period (default: the catalogue's first onset).
    """

    def __init__(
        self,
        env_id: str,
        threshold: float,
        onset_spacing: int,
        n_slots: int,
        settle_steps: int | None,
        estimated: tuple[str, ...],
        adapt_steps: int | None = None,
        record: bool = False,
    ) -> None:
        env = gym.make(env_id).unwrapped
        self.env_id = env_id
        self.plant = env.plant
        self.n_signals = len(env.plant.observation_names)
        names = list(self.plant.parameter_names)
        unknown = [name for name in estimated if name not in names]
        if unknown:
            raise ValueError(f"{env_id} has no parameters {unknown} (it has {names})")
        self.columns = np.array([names.index(name) for name in estimated], dtype=np.int64)
        self.nominal = self.plant.nominal_parameter_values
        # The relative tolerance band of every parameter: the plant's, or the oracle model
        # module's ``parameter_spread(plant)`` where the bands live elsewhere (the three tanks').
        model_module = oracle_module(ORACLE_SETTINGS[env_id][0])
        if hasattr(model_module, "parameter_spread"):
            spread = np.asarray(model_module.parameter_spread(self.plant), dtype=np.float64)
        else:
            spread = np.asarray(self.plant.parameter_spread(), dtype=np.float64)
        self.spread = spread[self.columns]
        first_onset = int(env.catalogue.onset_range[0])
        self.adapt_steps = first_onset if adapt_steps is None else int(adapt_steps)
        if not 1 <= self.adapt_steps <= first_onset:
            raise ValueError(
                f"adapt_steps must be in 1..{first_onset} (the first possible "
                f"onset), got {self.adapt_steps}"
            )
        model = make_model(env_id, nominal_rows(self.plant, self.nominal[:, None]))
        super().__init__(
            model,
            threshold,
            self.adapt_steps,
            onset_spacing,
            n_slots,
            record=record,
            settle_steps=settle_steps,
        )

    # -- batch state ------------------------------------------------------------------------
    def start_batch(self, n_rows: int) -> None:
        values = np.repeat(self.nominal[:, None], n_rows, axis=1)
        self.model = make_model(self.env_id, nominal_rows(self.plant, values))

    def reset_rows(self, rows: np.ndarray) -> None:
        super().reset_rows(rows)
        q = len(self.columns)
        self.theta = np.zeros((self.n_rows, q))
        self.adapted = False

    # -- one step -----------------------------------------------------------------------------
    def update(self, samples: np.ndarray) -> np.ndarray:
        if int(self.step[0]) >= self.adapt_steps:
            if not self.adapted:
                self._switch(samples)
            return super().update(samples)
        if not self.filtering:
            x, P = self.model.start(samples)
            q = len(self.columns)
            n = self.model.n_state
            self.z = np.concatenate([x, np.zeros((len(x), q))], axis=1)
            self.Pz = np.zeros((len(x), n + q, n + q))
            self.Pz[:, :n, :n] = P
            self.Pz[:, n:, n:] = np.diag(self.spread**2 / 3.0)
            self.filtering = True
        self._adapt(samples)
        if self.record:
            self.history["statistic"].append(np.full(self.n_rows, -np.inf))
            self.history["class"].append(np.zeros(self.n_rows, dtype=np.int64))
        self.previous = samples.copy()
        self.step += 1
        self.tick += 1
        return self.decision

    def _physical(self, theta: np.ndarray) -> np.ndarray:
        physical = np.repeat(self.nominal[None, :], len(theta), axis=0)
        physical[:, self.columns] *= 1.0 + theta
        return physical

    def _adapt(self, obs: np.ndarray) -> None:
        """One step of the augmented EKF ``[x, theta]`` (no decision: no fault yet)."""
        model: PlantModel = self.model
        n, q = model.n_state, len(self.columns)
        b = len(obs)
        H = np.hstack([model.H, np.zeros((model.n_reading, q))])
        z, P = self.z, self.Pz
        nu = model.readings(obs) - z @ H.T
        S = H @ P @ H.T + model.R
        P[:, :n, :n] = model.correct(nu, S, P[:, :n, :n])
        S = H @ P @ H.T + model.R
        K = P @ H.T @ np.linalg.inv(S)
        z = z + np.einsum("bnp,bp->bn", K, nu)
        P = P - K @ H @ P
        P = 0.5 * (P + np.swapaxes(P, 1, 2))
        x, theta = z[:, :n], z[:, n:]
        # The Jacobian in theta: the oracle's transition with each parameter moved (its side
        # effects on the model, e.g. the DC motor's open-loop voltage, are undone).
        saved = dict(model.__dict__)
        moved = np.empty((b, n, q))
        for j in range(q):
            bumped = theta.copy()
            bumped[:, j] += THETA_EPS
            model.physical = self._physical(bumped)
            moved[:, :, j] = model.transition(x, obs, self.step)[0]
            model.__dict__.update(saved)
        model.physical = self._physical(theta)
        x_next, A, Q, _ = model.transition(x, obs, self.step)
        Az = np.zeros((b, n + q, n + q))
        Az[:, :n, :n] = A
        Az[:, :n, n:] = (moved - x_next[:, :, None]) / THETA_EPS
        Az[:, n:, n:] = np.eye(q)
        Qz = np.zeros((b, n + q, n + q))
        Qz[:, :n, :n] = Q
        Qz[:, n:, n:] = np.eye(q) * THETA_WALK**2
        self.z = np.concatenate([x_next, theta], axis=1)
        self.Pz = Az @ P @ np.swapaxes(Az, 1, 2) + Qz
        self.theta = theta

    def estimated_parameters(self) -> np.ndarray:
        """``(B, n_parameters)``: the rows' parameters as estimated (nominal before the
        adaptation; each estimate clipped to its tolerance band)."""
        theta = np.clip(self.theta, -self.spread, self.spread)
        return self._physical(theta)

    def _switch(self, samples: np.ndarray) -> None:
        """End of the adaptation: the oracle's model rebuilt with the estimates; the filter
        goes on from the adapted state."""
        n = self.model.n_state
        x, P = self.z[:, :n].copy(), self.Pz[:, :n, :n].copy()
        self.model = make_model(
            self.env_id, nominal_rows(self.plant, self.estimated_parameters().T)
        )
        self.model.start(samples)  # the model's own per-row memory (e.g. the DC brake CUSUM)
        self.x, self.P = x, P
        self.tick = 0  # the bank's first candidate onset is this step
        self.adapted = True


def ekf_glr(
    *,
    env_id: str,
    observation_space: spaces.Box,
    action_space: spaces.Discrete,
    threshold: float | None = None,
    adapt: bool = True,
    record: bool = False,
) -> AdaptiveGLRDetector:
    """The ``ekf-glr`` reference for ``env_id`` (one of :data:`SETTINGS`; another raises
    ``ValueError``): an ordinary factory (no plant parameters). ``threshold`` overrides the
    calibrated one and ``adapt=False`` keeps the nominal parameters (threshold studies);
    ``record`` keeps the statistic of every step."""
    if env_id not in SETTINGS:
        raise ValueError(
            f"the ekf-glr reference supports {list(SETTINGS)} only, not "
            f"{env_id!r} (it runs the oracle's plant models)"
        )
    spacing, slots, settle = SETTINGS[env_id]
    if threshold is None:
        threshold = calibrated_threshold(env_id)
    detector = AdaptiveGLRDetector(
        env_id, threshold, spacing, slots, settle, ESTIMATED[env_id] if adapt else (), record=record
    )
    if tuple(observation_space.shape or ()) != (detector.n_signals,):
        raise ValueError(
            f"the ekf-glr reference needs the {detector.n_signals} signals of one "
            f"sample (history=1), got observation shape {observation_space.shape}"
        )
    n_classes = max(cls for mode in detector.model.modes for cls, _, _ in mode.bands)
    if int(action_space.n) <= n_classes:
        raise ValueError(f"expected at least Discrete({n_classes + 1}) actions, got {action_space}")
    _warm_up(detector, env_id)
    return detector


def _warm_up(detector: AdaptiveGLRDetector, env_id: str) -> None:
    """Run a two-row batch over the adaptation's end on a fault-free public episode, inside the
    load time limit: the plants' integrators are compiled (numba) on their first call. The
    detector then starts afresh on the evaluator's first batch."""
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0, options={"scenario": "nominal"})
    record = detector.record
    detector.record = False
    start = np.array([True, True])
    batch = np.stack([obs, obs])
    detector.predict(batch, episode_start=start)
    detector.step[:] = detector.adapt_steps  # jump to the switch: its code path compiles too
    for _ in range(2):
        detector.predict(batch, episode_start=np.zeros(2, dtype=bool))
    detector.record = record
    detector.n_rows = None
    detector.history = {"statistic": [], "class": []}
