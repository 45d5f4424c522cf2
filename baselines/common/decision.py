"""One decision layer for score-based detectors: per-step class scores in, causal alarm and
class out, with a threshold, persistence and a held alarm, calibrated on fault-free data.

A score-based detector (a net's class posteriors, a bank of likelihoods) gives at every step a
row of class log-scores ``(batch, n_classes)``, column 0 the fault-free class. This module
turns them into the env's decisions (``0`` = no alarm, ``c >= 1`` = alarm with class ``c``).

## The rule

* **Fault score.** ``s[k] = logsumexp(log p[k, 1:]) - log p[k, 0]``: the log-odds of "some
  fault" against "no fault". Log-odds, not ``1 - p0``: an overconfident net saturates
  ``p0`` at 0 in float, its log-odds stay ordered.
* **Persistence.** The alarm is raised at the first step ``k >= earliest_step`` at which
  ``s`` has been above ``threshold`` for ``persistence`` consecutive steps.
* **Held.** Once raised, the alarm stays on to the end of the episode. The score charges
  every raised false alarm ``rho = 0.1`` on top of its steps, and nothing for holding a true
  one after the onset; an operator wants an alarm held until someone clears it; faults here
  are permanent.
* **Class.** While the alarm is on, the class is the fault class with the largest
  ``class_rule`` statistic: ``"raise"`` the posterior at the raise (then fixed),
  ``"cumulative"`` the posteriors summed since the raise (the evidence so far),
  ``"current"`` the posterior now. Changing the class of a held alarm raises nothing.
* **earliest_step.** No alarm before it: the env's public first possible onset
  (``catalogue.onset_range[0]``) is where a detector can know no fault has occurred.

## Calibration and tuning

:func:`calibrate_threshold` sets the threshold for a persistence on fault-free calibration
episodes (:mod:`fdi_gym.benchmark.calibration`) so that at most ``budget`` of them (default 5
%) would alarm at all: an episode-level false-alarm budget. :func:`tune` then picks the
persistence, a margin above the calibrated threshold (never below it) and the class rule for
the isolation score on dev episodes; every candidate it tries respects the budget on the
calibration episodes.

:func:`decide` runs a rule on whole episodes (vectorised, for calibration and tuning);
:class:`DecisionLayer` runs it step by step (a detector's ``predict``); both give the same
decisions (``tests/test_decision.py``).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fdi_gym.metrics.indices import BenchmarkZone
from fdi_gym.metrics.score import WindowSteps, episode_terms, score_from_terms

__all__ = [
    "CLASS_RULES",
    "DecisionLayer",
    "DecisionRule",
    "TuningResult",
    "calibrate_threshold",
    "decide",
    "fault_log_odds",
    "persistent_peaks",
    "tune",
]

#: How the class of a held alarm is chosen (see the module docstring, "Class").
CLASS_RULES = ("raise", "cumulative", "current")


@dataclass(frozen=True)
class DecisionRule:
    """The decision rule's settings (see the module docstring).

    Attributes:
        threshold: on the fault log-odds :func:`fault_log_odds`.
        persistence: consecutive steps above the threshold that raise the alarm (>= 1).
        earliest_step: no alarm before this step (>= 0).
        class_rule: one of :data:`CLASS_RULES`.
        budget: the episode-level false-alarm budget the threshold was calibrated to
            (recorded, not used by the rule).
    """

    threshold: float
    persistence: int = 1
    earliest_step: int = 0
    class_rule: str = "cumulative"
    budget: float = 0.05

    def __post_init__(self) -> None:
        if not np.isfinite(self.threshold):
            raise ValueError(f"threshold must be finite, got {self.threshold!r}")
        for name in ("persistence", "earliest_step"):
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, (int, np.integer))
                or value < (1 if name == "persistence" else 0)
            ):
                raise ValueError(
                    f"{name} must be an int >= {1 if name == 'persistence' else 0}, got {value!r}"
                )
        if self.class_rule not in CLASS_RULES:
            raise ValueError(f"class_rule must be one of {CLASS_RULES}, got {self.class_rule!r}")
        if not 0.0 <= self.budget < 1.0:
            raise ValueError(f"budget must be in [0, 1), got {self.budget!r}")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (:meth:`from_dict` reads it back)."""
        out = asdict(self)
        out["threshold"] = float(self.threshold)
        out["persistence"] = int(self.persistence)
        out["earliest_step"] = int(self.earliest_step)
        return out

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> DecisionRule:
        """The rule of a :meth:`to_dict` dict; an unknown or missing key raises ValueError."""
        names = {f for f in cls.__dataclass_fields__}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ValueError(f"unknown decision rule keys {unknown}; allowed: {sorted(names)}")
        return cls(**values)


def _log_scores(log_scores: ArrayLike) -> NDArray[np.float64]:
    scores = np.asarray(log_scores, dtype=np.float64)
    if scores.ndim < 2 or scores.shape[-1] < 2:
        raise ValueError(
            f"log_scores must be (..., n_classes) with n_classes >= 2 (column 0 "
            f"the fault-free class), got shape {scores.shape}"
        )
    if np.isnan(scores).any():
        raise ValueError("log_scores contain NaN")
    return scores


def fault_log_odds(log_scores: ArrayLike) -> NDArray[np.float64]:
    """``logsumexp(log_scores[..., 1:]) - log_scores[..., 0]``: the log-odds of a fault.

    ``log_scores`` are log-posteriors or unnormalised logits (the difference is the same)."""
    scores = _log_scores(log_scores)
    faults = scores[..., 1:]
    top = faults.max(axis=-1)
    return top + np.log(np.exp(faults - top[..., None]).sum(axis=-1)) - scores[..., 0]


def _softmax_faults(scores: NDArray[np.float64]) -> NDArray[np.float64]:
    """The posterior over the fault classes only (columns 1..), each row summing to 1."""
    faults = scores[..., 1:]
    e = np.exp(faults - faults.max(axis=-1, keepdims=True))
    return e / e.sum(axis=-1, keepdims=True)


def persistent_peaks(
    odds: ArrayLike, persistence: int, earliest_step: int = 0
) -> NDArray[np.float64]:
    """Per episode, the largest threshold a rule with ``persistence`` would cross:
    ``max over k >= earliest_step`` of ``min(odds[k - persistence + 1 .. k])`` (``-inf`` if
    no such step). ``odds`` is ``(n_episodes, n_steps)``; a threshold ``h`` raises an alarm in
    an episode iff its peak is ``> h``."""
    s = np.asarray(odds, dtype=np.float64)
    if s.ndim != 2:
        raise ValueError(f"odds must be (n_episodes, n_steps), got shape {s.shape}")
    if (
        isinstance(persistence, bool)
        or not isinstance(persistence, (int, np.integer))
        or persistence < 1
    ):
        raise ValueError(f"persistence must be an int >= 1, got {persistence!r}")
    low = s.copy()
    for lag in range(1, persistence):
        shifted = np.full_like(s, -np.inf)
        shifted[:, lag:] = s[:, :-lag]
        low = np.minimum(low, shifted)
    low[:, :earliest_step] = -np.inf
    return low.max(axis=1) if low.shape[1] else np.full(len(low), -np.inf)


def calibrate_threshold(
    odds: ArrayLike, persistence: int, budget: float = 0.05, earliest_step: int = 0
) -> float:
    """The lowest threshold at which at most ``floor(budget * n)`` of the ``n`` fault-free
    episodes ``odds`` ``(n, n_steps)`` would raise an alarm with ``persistence``.

    Raises:
        ValueError: ``budget`` outside ``[0, 1)``, or no episode.
    """
    if not 0.0 <= budget < 1.0:
        raise ValueError(f"budget must be in [0, 1), got {budget!r}")
    peaks = np.sort(persistent_peaks(odds, persistence, earliest_step))[::-1]
    if not len(peaks):
        raise ValueError("calibrate_threshold needs at least one fault-free episode")
    allowed = int(np.floor(budget * len(peaks) + 1e-9))
    # Alarm iff peak > h: with h the (allowed + 1)-th largest peak, at most `allowed` exceed it.
    value = float(peaks[allowed])
    return value if np.isfinite(value) else 0.0


def decide(log_scores: ArrayLike, rule: DecisionRule) -> NDArray[np.int64]:
    """The decisions ``(n_episodes, n_steps)`` of ``rule`` on whole episodes of log-scores
    ``(n_episodes, n_steps, n_classes)`` (the same as :class:`DecisionLayer` step by step)."""
    scores = _log_scores(log_scores)
    if scores.ndim != 3:
        raise ValueError(
            f"log_scores must be (n_episodes, n_steps, n_classes), got shape {scores.shape}"
        )
    return _decide(fault_log_odds(scores), _softmax_faults(scores), rule)


def _decide(
    odds: NDArray[np.float64], post: NDArray[np.float64], rule: DecisionRule
) -> NDArray[np.int64]:
    """:func:`decide` on precomputed fault log-odds ``(n, steps)`` and fault posteriors
    ``(n, steps, n_classes - 1)``."""
    n, steps = odds.shape
    above = odds > rule.threshold
    run = np.zeros((n, steps), dtype=np.int64)
    count = np.zeros(n, dtype=np.int64)
    for k in range(steps):
        count = np.where(above[:, k], count + 1, 0)
        run[:, k] = count
    ok = (run >= rule.persistence) & (np.arange(steps) >= rule.earliest_step)[None, :]
    raised = np.where(ok.any(axis=1), ok.argmax(axis=1), steps)
    on = np.arange(steps)[None, :] >= raised[:, None]
    if rule.class_rule == "current":
        stat = post
    elif rule.class_rule == "cumulative":
        stat = np.cumsum(np.where(on[..., None], post, 0.0), axis=1)
    else:
        at = np.minimum(raised, steps - 1)
        stat = np.broadcast_to(post[np.arange(n), at][:, None, :], post.shape)
    cls = stat.argmax(axis=-1) + 1
    return np.where(on, cls, 0).astype(np.int64)


class DecisionLayer:
    """:func:`decide`'s rule step by step, for a batch of episodes (a detector's
    ``predict``): :meth:`reset` the rows whose episode starts, then :meth:`step` with each
    step's log-scores ``(batch, n_classes)``."""

    def __init__(self, rule: DecisionRule, n_classes: int) -> None:
        if (
            isinstance(n_classes, bool)
            or not isinstance(n_classes, (int, np.integer))
            or n_classes < 2
        ):
            raise ValueError(f"n_classes must be an int >= 2, got {n_classes!r}")
        self.rule = rule
        self.n_classes = int(n_classes)
        self._batch = 0

    def reset(self, rows: ArrayLike, batch: int) -> None:
        """Start new episodes in ``rows`` of a batch of ``batch`` (a new batch size resets
        every row)."""
        if batch != self._batch:
            self._batch = batch
            self.step_index = np.zeros(batch, dtype=np.int64)
            self.run = np.zeros(batch, dtype=np.int64)
            self.on = np.zeros(batch, dtype=bool)
            self.stat = np.zeros((batch, self.n_classes - 1))
            rows = np.arange(batch)
        rows = np.asarray(rows, dtype=np.intp)
        self.step_index[rows] = 0
        self.run[rows] = 0
        self.on[rows] = False
        self.stat[rows] = 0.0

    def step(self, log_scores: ArrayLike) -> NDArray[np.int64]:
        """The decisions ``(batch,)`` at this step."""
        scores = _log_scores(log_scores)
        if scores.shape != (self._batch, self.n_classes):
            raise ValueError(
                f"log_scores must be ({self._batch}, {self.n_classes}) (call "
                f"reset first), got shape {scores.shape}"
            )
        rule = self.rule
        odds = fault_log_odds(scores)
        self.run = np.where(odds > rule.threshold, self.run + 1, 0)
        raising = (
            ~self.on & (self.run >= rule.persistence) & (self.step_index >= rule.earliest_step)
        )
        post = _softmax_faults(scores)
        if rule.class_rule == "current":
            self.stat = np.where(self.on[:, None] | raising[:, None], post, self.stat)
        elif rule.class_rule == "cumulative":
            self.stat = self.stat + np.where((self.on | raising)[:, None], post, 0.0)
        else:
            self.stat = np.where(raising[:, None], post, self.stat)
        self.on |= raising
        self.step_index += 1
        return np.where(self.on, self.stat.argmax(axis=1) + 1, 0).astype(np.int64)


@dataclass(frozen=True)
class TuningResult:
    """What :func:`tune` chose and everything it tried.

    Attributes:
        rule: the chosen rule (its threshold calibrated, plus the chosen margin).
        score: its isolation score on the tuning episodes.
        calibration_alarm_share: share of calibration episodes it alarms in.
        tried: one dict per candidate (persistence, margin, class_rule, threshold, score,
            calibration_alarm_share, fault_free_alarm_share on the tuning episodes).
    """

    rule: DecisionRule
    score: float
    calibration_alarm_share: float
    tried: list[dict[str, Any]] = field(default_factory=list)


def tune(
    log_scores: ArrayLike,
    fault_class: ArrayLike,
    onset_step: ArrayLike,
    zone: BenchmarkZone,
    window_steps: WindowSteps,
    calibration_odds: ArrayLike,
    *,
    budget: float = 0.05,
    earliest_step: int = 0,
    persistences: Sequence[int] = (1, 3, 10),
    margins: Sequence[float] = (0.0, 1.0, 2.0),
    class_rules: Sequence[str] = CLASS_RULES,
) -> TuningResult:
    """Calibrate then tune a :class:`DecisionRule` (see the module docstring).

    Args:
        log_scores: ``(n_episodes, n_steps, n_classes)`` of the tuning (dev) episodes.
        fault_class, onset_step, zone, window_steps: those episodes' truth and the env's
            scoring set-up, as for :func:`fdi_gym.metrics.score.episode_terms`.
        calibration_odds: :func:`fault_log_odds` ``(n_cal, n_steps)`` of fault-free
            calibration episodes (disjoint from the tuning ones).
        budget: the episode-level false-alarm budget on the calibration episodes.
        earliest_step: no alarm before this step.
        persistences, margins, class_rules: the grid; a margin (log-odds, >= 0) is added to
            the calibrated threshold, so every candidate keeps the budget.

    Returns:
        The best candidate by isolation score (ties: the earlier in the grid's order).
    """
    if any(m < 0 for m in margins):
        raise ValueError(
            f"margins must be >= 0 (a threshold below the calibrated one would "
            f"break the budget), got {list(margins)}"
        )
    scores = _log_scores(log_scores)
    fc = np.asarray(fault_class)
    onset = np.asarray(onset_step)
    cal = np.asarray(calibration_odds, dtype=np.float64)
    odds, post = fault_log_odds(scores), _softmax_faults(scores)
    tried: list[dict[str, Any]] = []
    best: tuple[float, DecisionRule, float] | None = None
    for persistence in persistences:
        base = calibrate_threshold(cal, persistence, budget, earliest_step)
        peaks = persistent_peaks(cal, persistence, earliest_step)
        for margin, class_rule in itertools.product(margins, class_rules):
            rule = DecisionRule(
                base + float(margin), int(persistence), int(earliest_step), class_rule, budget
            )
            actions = _decide(odds, post, rule)
            terms = episode_terms(actions, fc, onset, zone, window_steps)
            value = float(score_from_terms(terms["isolation_term"], fc))
            cal_share = float(np.mean(peaks > rule.threshold))
            ff = fc == 0
            tried.append(
                {
                    "persistence": int(persistence),
                    "margin": float(margin),
                    "class_rule": class_rule,
                    "threshold": rule.threshold,
                    "score": value,
                    "calibration_alarm_share": cal_share,
                    "fault_free_alarm_share": float(np.mean(terms["any_false_alarm"][ff]))
                    if ff.any()
                    else float("nan"),
                }
            )
            if best is None or value > best[0]:
                best = (value, rule, cal_share)
    if best is None:
        raise ValueError("tune needs a non-empty grid (persistences, margins, class_rules)")
    return TuningResult(best[1], best[0], best[2], tried)
