"""The oracle's shared core: an extended Kalman filter on the exact plant model and a bank of
generalized-likelihood-ratio (GLR) tests, one per fault mode and candidate onset.

A plant supplies a :class:`PlantModel`: its state (the physical state plus the unobserved
disturbances it knows the laws of, never their values), the one-sample transition from the
plant's own integrator with the episode's true parameters, its measurements, and the fault
modes of its catalogue as *directions*: how one unit of a mode's size changes the next state
(actuator and process faults) or the readings (sensor faults). This module does the rest.

Filter. ``x(k|k-1)``, innovation ``nu(k) = y(k) - H x(k|k-1)`` with covariance ``S(k)``, gain
``K(k)``; then the plant's transition ``x(k+1|k) = f(x(k|k), u(k))`` with its Jacobian ``A(k)``
and process covariance ``Q(k)``. Fault-free, ``nu`` is white with covariance ``S`` up to the
linearisation.

Signatures (Willsky and Jones' GLR for additive changes in a Kalman filter). A fault of mode
``m`` and size ``theta`` from step ``tau`` on adds ``theta b_m(k) p_m(k - tau)`` to the state
transition or ``theta d_m(k) p_m(k - tau)`` to the readings (``p`` = 1, or ``(k - tau) /
horizon`` for a drift). Its effect on the innovations is ``theta rho(k; tau)``, with::

    rho(k)   = H phi(k) + d_m(k) p_m(k - tau)                       (0 before tau)
    phi(k+1) = A(k) (phi(k) - K(k) rho(k)) + b_m(k) p_m(k - tau)      (phi(tau) = 0)

the filter's own reaction included (it absorbs part of any fault into its state). Given the
innovations since ``tau``, the log-likelihood ratio of "mode m, size theta, onset tau" to "no
fault" is ``theta a - theta^2 c / 2`` with ``a = sum rho' S^-1 nu`` and ``c = sum rho' S^-1 rho``:
the size is fitted by maximum likelihood within the mode's size bands (the catalogue's
magnitude ranges: the best point of their union is the one nearest ``a / c``; a blocked
actuator has the one size 1), and the statistic ``G = 2 log LR - k log N`` (BIC: ``k`` = 1 for
a fitted size, 0 for a fixed one, ``N`` samples since ``tau``) is maximised over the candidate
onsets and the modes.

Candidate onsets: every ``onset_spacing`` steps a slot of the bank starts a new ``tau`` (the
oldest is recycled), so the onsets of the last ``n_slots x onset_spacing`` steps are tested;
after the alarm a row keeps the onsets it had (none later than the alarm).

Decision. The alarm is raised when the largest ``G`` reaches the threshold and is held (the
faults are permanent); its class is the best mode's, re-evaluated at every step as the data
accumulate (a mode with several classes, e.g. the DC motor's tachometer gain changes, names the
class of the band that holds the fitted size) -- for ever, or (``settle_steps``) until a
settling horizon after the alarm, past which the sums stop and the class is final: a large
actuator fault drives the no-fault filter far from the true state, the signatures linearised
about that state degrade with the time since the onset, and the class fitted early is then the
better one (the two tanks: a blocked pump and a blocked outlet both fill or empty tank 1).
Rules that are exact for a class (a frozen sensor repeats its reading bit for bit; a dropout
reads exactly 0 V) take precedence.
"""

# The Kalman filter's matrices keep their textbook names (A, H, K, P, Q, R, S).
# ruff: noqa: N803, N806
from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from fdi_gym.detectors import BatchDetector

__all__ = ["FaultMode", "GLRBankDetector", "PlantModel"]


@dataclass(frozen=True)
class FaultMode:
    """One family of faults with a linear signature: which part it enters, its time profile,
    and the classes its size maps to.

    Attributes:
        name: a label (the first class's name for a one-class mode).
        enters: ``"state"`` (the transition) or ``"reading"`` (the measurements).
        bands: ``(class id, low, high)`` per class: the sizes the class covers (units of the
            plant's direction for this mode); ``low == high`` for a fixed size.
        ramp_steps: ``None`` for a step from the onset; else the size is reached this many
            steps after the onset (a linear drift, 0 at the onset).
    """

    name: str
    enters: str
    bands: tuple[tuple[int, float, float], ...]
    ramp_steps: int | None = None

    def __post_init__(self) -> None:
        if self.enters not in ("state", "reading"):
            raise ValueError(f"FaultMode.enters must be 'state' or 'reading', got {self.enters!r}")
        if not self.bands or any(lo > hi for _, lo, hi in self.bands):
            raise ValueError(
                f"FaultMode {self.name}: bands must be (class, low <= high), got {self.bands!r}"
            )

    @property
    def fixed(self) -> bool:
        """Whether the size is known (one band of zero width)."""
        return len(self.bands) == 1 and self.bands[0][1] == self.bands[0][2]


class PlantModel(ABC):
    """What a plant supplies to the oracle (batched over episode rows ``B``).

    The state has ``n_state`` entries, the readings ``n_reading``; ``H`` (``(n_reading,
    n_state)``) and ``R`` (``(n_reading, n_reading)``) are constant. ``modes`` lists the fault
    modes, the ``"state"`` ones first (in the order of :meth:`transition`'s directions), then the
    ``"reading"`` ones (in the order of :meth:`reading_directions`).
    """

    n_state: int
    n_reading: int
    H: np.ndarray
    R: np.ndarray
    modes: tuple[FaultMode, ...]

    @abstractmethod
    def readings(self, observation: np.ndarray) -> np.ndarray:
        """The readings ``y(k)`` ``(B, n_reading)`` in the observation ``(B, n_obs)``."""

    @abstractmethod
    def start(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x(0|-1), P(0|-1))`` of every row from its first observation."""

    @abstractmethod
    def transition(
        self, x: np.ndarray, observation: np.ndarray, step: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(x(k+1|k), A(k), Q(k), directions)`` from ``x(k|k)`` ``(B, n_state)``, the
        observation of step ``k`` (its commands drive the sample) and the rows' step ``k``
        ``(B,)``; ``directions`` ``(B, n_state, n_state_modes)`` is the change of ``x(k+1)`` per
        unit size of each ``"state"`` mode."""

    def reading_directions(self, x: np.ndarray, observation: np.ndarray) -> np.ndarray:
        """``(B, n_reading, n_reading_modes)``: the change of the readings ``y(k)`` per unit
        size of each ``"reading"`` mode at the predicted state ``x(k|k-1)``. Default: mode
        ``j`` adds to reading :meth:`reading_of` ``(j)``."""
        batch = x.shape[0]
        modes = [m for m in self.modes if m.enters == "reading"]
        out = np.zeros((batch, self.n_reading, len(modes)))
        for j in range(len(modes)):
            out[:, self.reading_of(j), j] = 1.0
        return out

    def reading_of(self, j: int) -> int:  # pragma: no cover - plants with reading modes define it
        raise NotImplementedError

    def correct(self, innovation: np.ndarray, S: np.ndarray, P: np.ndarray) -> np.ndarray:
        """A hook to inflate ``P(k|k-1)`` before the update (e.g. a known-to-jump unobserved
        input that just jumped); returns ``P``. Default: unchanged."""
        return P

    @abstractmethod
    def rules(
        self, observation: np.ndarray, previous: np.ndarray | None, memory: dict[str, Any]
    ) -> np.ndarray:
        """Class ids ``(B,)`` decided by exact rules at this step (0 = none)."""


class GLRBankDetector(BatchDetector):
    """The oracle detector of one env: an EKF and a GLR bank per episode row (see the module
    docstring), a :class:`fdi_gym.detectors.BatchDetector` whose rows run in lockstep: every
    row starts together (as the leaderboard's evaluator runs them); a row starting alone
    raises ``ValueError``.

    Args:
        model: the plant model of the rows (its parameters are the episodes' own).
        threshold: alarm when the GLR statistic ``G`` (2 log LR - BIC penalty) reaches it.
        first_alarm_step: no alarm before this step (the benchmark zone's start).
        onset_spacing, n_slots: candidate onsets every ``onset_spacing`` steps over the last
            ``onset_spacing x n_slots`` steps.
        record: keep the statistic and the class of every step (``self.history``), for
            threshold studies.
        settle_steps: ``None``: the class is re-chosen at every step for ever; else a row's GLR
            sums stop this many steps after its alarm (its class is then final).
    """

    def __init__(
        self,
        model: PlantModel,
        threshold: float,
        first_alarm_step: int,
        onset_spacing: int,
        n_slots: int,
        record: bool = False,
        settle_steps: int | None = None,
    ) -> None:
        if onset_spacing < 1 or n_slots < 1:
            raise ValueError(
                f"onset_spacing and n_slots must be >= 1, got {onset_spacing}, {n_slots}"
            )
        self.model = model
        self.threshold = float(threshold)
        self.first_alarm_step = int(first_alarm_step)
        self.spacing = int(onset_spacing)
        self.n_slots = int(n_slots)
        self.record = record
        if settle_steps is not None and settle_steps < 0:
            raise ValueError(f"settle_steps must be None or >= 0, got {settle_steps}")
        self.settle_steps = settle_steps
        modes = model.modes
        self.state_modes = [i for i, m in enumerate(modes) if m.enters == "state"]
        self.reading_modes = [i for i, m in enumerate(modes) if m.enters == "reading"]
        if self.state_modes + self.reading_modes != list(range(len(modes))):
            raise ValueError("PlantModel.modes must list the 'state' modes first")
        self.n_modes = len(modes)
        self.ramp = np.array([m.ramp_steps or 0 for m in modes], dtype=np.float64)
        self.free = np.array([0.0 if m.fixed else 1.0 for m in modes])
        # Band edges per mode, padded to the largest band count (padding repeats a band).
        width = max(len(m.bands) for m in modes)
        self.band_low = np.array(
            [[m.bands[min(j, len(m.bands) - 1)][1] for j in range(width)] for m in modes]
        )
        self.band_high = np.array(
            [[m.bands[min(j, len(m.bands) - 1)][2] for j in range(width)] for m in modes]
        )
        self.band_class = np.array(
            [[m.bands[min(j, len(m.bands) - 1)][0] for j in range(width)] for m in modes],
            dtype=np.int64,
        )
        self.history: dict[str, list[np.ndarray]] = {"statistic": [], "class": []}

    # -- state (fdi_gym.detectors.BatchDetector) -------------------------------------------
    def reset_rows(self, rows: np.ndarray) -> None:
        """Every row starts afresh (the model's rows are the batch's episodes); the filter
        starts from the first observation, in :meth:`update`."""
        if len(rows) != self.n_rows:
            raise ValueError(
                "the oracle runs rows in lockstep: every row starts at step 0 "
                "together (as the leaderboard's evaluator runs them)"
            )
        n, m, t = self.model.n_state, self.n_modes, self.n_slots
        batch = len(rows)
        self.step = np.zeros(batch, dtype=np.int64)
        self.tick = 0
        self.x = np.zeros((batch, n))
        self.P = np.zeros((batch, n, n))
        self.filtering = False  # the filter starts from the first observation
        self.phi = np.zeros((batch, n, m, t))
        self.tau = np.full((batch, t), -1, dtype=np.int64)
        self.a = np.zeros((batch, m, t))
        self.c = np.zeros((batch, m, t))
        self.decision = np.zeros(batch, dtype=np.int64)
        self.alarmed = np.zeros(batch, dtype=bool)
        self.alarm_step = np.zeros(batch, dtype=np.int64)
        self.ruled = np.zeros(batch, dtype=bool)
        self.pending = None  # (A, K, rho, state directions) of the last step, for phi
        self.previous: np.ndarray | None = None
        self.memory: dict[str, Any] = {}

    def _profile(self, step: np.ndarray) -> np.ndarray:
        """``(B, M, T)``: each mode's profile at ``step`` for each slot, 0 where inactive."""
        elapsed = (step[:, None] - self.tau)[:, None, :].astype(np.float64)  # (B, 1, T)
        active = (self.tau >= 0)[:, None, :] & (elapsed >= 0)
        ramp = self.ramp[None, :, None]
        value = np.where(ramp > 0, elapsed / np.where(ramp > 0, ramp, 1.0), 1.0)
        return np.where(active, value, 0.0)

    def update(self, samples: np.ndarray) -> np.ndarray:
        """One decision per episode for a ``(B, n_obs)`` batch."""
        if not self.filtering:
            self.x, self.P = self.model.start(samples)
            self.filtering = True
        self._advance(samples)
        self.previous = samples.copy()
        self.step += 1
        self.tick += 1
        return self.decision

    def _advance(self, obs: np.ndarray) -> None:
        model = self.model
        step = self.step
        b, n, m, t = self.phi.shape
        if self.pending is not None:
            A, K, rho, directions, profile = self.pending
            flat = self.phi.reshape(b, n, m * t) - K @ rho.reshape(b, -1, m * t)
            self.phi = (A @ flat).reshape(b, n, m, t)
            if self.state_modes:
                s = len(self.state_modes)
                self.phi[:, :, :s] += directions[:, :, :, None] * profile[:, None, :s, :]
        # A new candidate onset at this step (the oldest slot is recycled).
        # After an alarm a row keeps its candidate onsets (those before the alarm): its class
        # is re-estimated on them as the data accumulate.
        if self.tick % self.spacing == 0:
            slot = (self.tick // self.spacing) % self.n_slots
            rows = ~self.alarmed
            self.tau[rows, slot] = step[rows]
            self.phi[rows, :, :, slot] = 0.0
            self.a[rows, :, slot] = 0.0
            self.c[rows, :, slot] = 0.0
        y = model.readings(obs)
        nu = y - self.x @ model.H.T
        P = self.P
        S = model.H @ P @ model.H.T + model.R
        P = model.correct(nu, S, P)
        S = model.H @ P @ model.H.T + model.R
        S_inv = np.linalg.inv(S)
        K = P @ model.H.T @ S_inv
        profile = self._profile(step)
        p = model.n_reading
        rho = (model.H @ self.phi.reshape(b, n, m * t)).reshape(b, p, m, t)
        if self.reading_modes:
            s = len(self.state_modes)
            d = model.reading_directions(self.x, obs)  # (B, p, Mr)
            rho[:, :, s:] += d[:, :, :, None] * profile[:, None, s:, :]
        weighted = (S_inv @ rho.reshape(b, p, m * t)).reshape(b, p, m, t)
        if self.settle_steps is not None:
            # Past the settling horizon after its alarm a row's sums (and class) stay put.
            settled = self.alarmed & (step > self.alarm_step + self.settle_steps)
            weighted[settled] = 0.0
        self.a += np.einsum("bpmt,bp->bmt", weighted, nu)
        self.c += (weighted * rho).sum(axis=1)
        x_post = self.x + np.einsum("bnp,bp->bn", K, nu)
        P_post = P - K @ model.H @ P
        P_post = 0.5 * (P_post + np.swapaxes(P_post, 1, 2))
        x_next, A, Q, directions = model.transition(x_post, obs, step)
        self.x = x_next
        self.P = A @ P_post @ np.swapaxes(A, 1, 2) + Q
        self.pending = (A, K, rho, directions, profile)
        self._decide(obs, step)

    def penalised(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(G, size, band)`` per row, mode and candidate onset ``(B, M, T)``: the penalised
        GLR statistic (``-inf`` where the onset is not valid yet), the fitted size and the
        index of the mode's band that holds it."""
        a, c = self.a, self.c
        valid = (c > 0) & (self.tau >= 0)[:, None, :]
        c_safe = np.where(valid, c, 1.0)
        estimate = a / c_safe  # (B, M, T)
        # The point of the union of bands nearest the estimate (the likelihood is a concave
        # parabola in the size): per band the clipped estimate, then the nearest.
        lo, hi = self.band_low[None, :, None, :], self.band_high[None, :, None, :]
        clipped = np.clip(estimate[..., None], lo, hi)  # (B, M, T, nb)
        nearest = np.argmin(np.abs(clipped - estimate[..., None]), axis=-1)
        size = np.take_along_axis(clipped, nearest[..., None], axis=-1)[..., 0]
        gain = 2.0 * size * a - size * size * c
        samples = np.maximum(self.step[:, None] - self.tau + 1, 1)[:, None, :]
        g = np.where(valid, gain - self.free[None, :, None] * np.log(samples), -np.inf)
        return g, size, nearest

    def statistic(self) -> tuple[np.ndarray, np.ndarray]:
        """``(G, class)`` per row: the largest penalised GLR statistic over modes and onsets,
        and the class of the best mode at its fitted size."""
        g, _, nearest = self.penalised()
        flat = g.reshape(len(g), -1)
        best = np.argmax(flat, axis=1)
        value = flat[np.arange(len(g)), best]
        mode, slot = np.divmod(best, self.n_slots)
        band = nearest[np.arange(len(g)), mode, slot]
        return value, self.band_class[mode, band]

    def _decide(self, obs: np.ndarray, step: np.ndarray) -> None:
        ruled = self.model.rules(obs, self.previous, self.memory)
        value, cls = self.statistic()
        if self.record:
            self.history["statistic"].append(value.copy())
            self.history["class"].append(np.where(ruled > 0, ruled, cls))
        monitoring = step >= self.first_alarm_step
        new_rule = monitoring & (ruled > 0) & ~self.ruled
        self.decision[new_rule] = ruled[new_rule]
        self.ruled |= new_rule
        newly = ~self.alarmed & (new_rule | (monitoring & (value >= self.threshold)))
        self.alarm_step[newly] = step[newly]
        self.alarmed |= newly
        update = self.alarmed & ~self.ruled
        self.decision[update] = cls[update]
