"""Causal per-step features from the ``ekf-glr`` reference's EKF and GLR bank, for the learned
row ``mlp-ekf-glr``.

The bank of :class:`baselines.reference.ekf_glr.AdaptiveGLRDetector` runs unchanged (the nominal
model, its parameters estimated in the public fault-free adaptation period) but **never
alarms**: its candidate onsets keep sliding, and at every step this module reads off, per fault
mode of the oracle's plant model,

* ``glr(mode)``: the mode's largest penalised GLR statistic over its candidate onsets, as a
  signed ``log1p`` (0 before the adaptation ends);
* ``size(mode)``: the fitted size at that onset, relative to the largest size of the mode's
  bands (a bias of which sign, a leak of what area);
* ``gap(mode)``: how far the mode's statistic is below the best mode's (``G_best - G_mode``,
  clipped to 0..50, over 10): which mode explains the data best, on a linear scale;
* ``bank(class)``: 1 for the class ``ekf-glr`` would name now (the best mode's band at its
  fitted size), whatever its threshold;
* ``rule(class)``: 1 while an exact rule of the model (a frozen sensor repeats its reading,
  a dropout reads 0) holds for the class.

What the bank knows of the plant is public (see :mod:`baselines.reference.ekf_glr`); these
features depend on the observations up to the step only.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines.reference.ekf_glr import ESTIMATED, SETTINGS, AdaptiveGLRDetector
from baselines.reference.ekf_glr import _warm_up as warm_up_bank

__all__ = ["GLRFeatures"]


class _SilentBank(AdaptiveGLRDetector):
    """The ``ekf-glr`` bank that never alarms (its candidate onsets keep sliding) and keeps
    the classes its exact rules name at the step (``ruled_now``)."""

    def _decide(self, obs: np.ndarray, step: np.ndarray) -> None:
        self.ruled_now = self.model.rules(obs, self.previous, self.memory)


class GLRFeatures:
    """Streaming GLR-bank features of a batch of episodes (see the module docstring): the
    ``n_features``, ``feature_names``, ``reset`` and ``step`` of
    :class:`baselines.learned.features.FeatureExtractor`, a part of its
    :class:`~baselines.learned.features.CombinedExtractor`.

    Args:
        env_id: an env of :data:`baselines.reference.ekf_glr.SUPPORTED_ENVS`.
    """

    def __init__(self, env_id: str) -> None:
        if env_id not in SETTINGS or env_id not in ESTIMATED:
            raise ValueError(f"the ekf-glr bank supports {sorted(ESTIMATED)}, not {env_id!r}")
        spacing, slots, _ = SETTINGS[env_id]
        self.bank = _SilentBank(env_id, np.inf, spacing, slots, None, ESTIMATED[env_id])
        modes = self.bank.model.modes
        self.mode_names = [m.name for m in modes]
        import gymnasium as gym

        # The exact rules may name classes no mode's bands cover (the DC motor's dropout).
        env: Any = gym.make(env_id).unwrapped
        self.n_classes = len(env.catalogue.class_names)
        self.size_scale = np.array(
            [max(max(abs(lo), abs(hi)) for _, lo, hi in m.bands) or 1.0 for m in modes]
        )
        self._batch = 0
        # The bank's integrators compile on first use: the ekf-glr row's own warm-up (a
        # public fault-free episode over the adaptation's end; the bank starts afresh after).
        warm_up_bank(self.bank, env_id)

    @property
    def n_features(self) -> int:
        return 3 * len(self.mode_names) + 2 * (self.n_classes - 1)

    @property
    def feature_names(self) -> list[str]:
        return (
            [f"glr({n})" for n in self.mode_names]
            + [f"size({n})" for n in self.mode_names]
            + [f"gap({n})" for n in self.mode_names]
            + [f"bank({c})" for c in range(1, self.n_classes)]
            + [f"rule({c})" for c in range(1, self.n_classes)]
        )

    def reset(self, rows: Any, batch: int) -> None:
        """Start new episodes; the bank runs rows in lockstep, so every row starts afresh."""
        self._batch = batch
        self.bank.n_rows = batch
        self.bank.start_batch(batch)
        self.bank.reset_rows(np.arange(batch))

    def step(self, observation: NDArray[np.float64]) -> NDArray[np.float32]:
        """The features ``(batch, n_features)`` of this step's observations."""
        obs = np.asarray(observation, dtype=np.float64)
        bank = self.bank
        adapting = int(bank.step[0]) < bank.adapt_steps
        bank.update(obs)
        out = np.zeros((self._batch, self.n_features), dtype=np.float32)
        if adapting:
            return out
        g, size, named, valid = self._mode_statistics()
        m, c = len(self.mode_names), self.n_classes - 1
        out[:, :m] = np.sign(g) * np.log1p(np.abs(g))
        out[:, m : 2 * m] = size / self.size_scale
        out[:, 2 * m : 3 * m] = np.clip(g.max(axis=1, keepdims=True) - g, 0.0, 50.0) / 10.0
        rows = np.nonzero(valid.any(axis=1))[0]
        best = np.argmax(np.where(valid, g, -np.inf), axis=1)
        out[rows, 3 * m + named[rows, best[rows]] - 1] = 1.0
        ruled = np.asarray(bank.ruled_now, dtype=np.int64)
        rows = np.nonzero(ruled > 0)[0]
        out[rows, 3 * m + c + ruled[rows] - 1] = 1.0
        return out

    def _mode_statistics(
        self,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
        """``(G, size, class, valid)`` per row and mode ``(B, M)``: the largest penalised
        statistic over the mode's candidate onsets, the fitted size there and the class of the
        band that holds it (G and size 0 where no onset is valid, ``valid`` False)."""
        bank = self.bank
        g, size, nearest = bank.penalised()  # (B, M, T)
        best = np.argmax(g, axis=2)  # (B, M)
        g_best = np.take_along_axis(g, best[..., None], axis=2)[..., 0]
        size_best = np.take_along_axis(size, best[..., None], axis=2)[..., 0]
        band = np.take_along_axis(nearest, best[..., None], axis=2)[..., 0]
        named = bank.band_class[np.arange(len(bank.band_class))[None, :], band]
        ok = np.isfinite(g_best)
        return np.where(ok, g_best, 0.0), np.where(ok, size_best, 0.0), named, ok
