"""Metrics as objects: each has a name, a direction, a per-episode value and an aggregate.

The evaluator stores every metric's per-episode value in the episode records (under
:attr:`Metric.record_key`) and its aggregate in the run summary; the board reads the same
registry to render columns and to bootstrap intervals. Adding a metric is one subclass added
to :data:`METRICS`.

Aggregates are vectorised over leading axes: ``values`` of shape ``(..., n_episodes)`` give
``(...)``, so the board can aggregate 2000 bootstrap resamples in one call
(:mod:`fdi_gym.metrics.uncertainty`).
"""

from __future__ import annotations

import math
import warnings
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from fdi_gym.metrics import score as _score
from fdi_gym.metrics.indices import BenchmarkZone, as_int_array, episode_indices

__all__ = [
    "METRICS",
    "RANKING_METRIC",
    "Decisions",
    "Metric",
    "episode_values",
    "metric",
    "summarise",
    "summarise_values",
]


@dataclass(frozen=True)
class Decisions:
    """A detector's decisions on a set of episodes, with their ground truth.

    Attributes:
        actions: ``(n_episodes, n_steps)`` integer decisions (0 = no alarm, c = class c).
        fault_class: ``(n_episodes,)`` true class, 0 = fault-free.
        onset_step: ``(n_episodes,)`` fault onset, -1 for fault-free episodes.
        zone: the scored zone.
        detection_window_steps: the env's detection window: ``W`` (steps) for every class, or
            the window of every class id (``env.class_window_steps``).
    """

    actions: np.ndarray
    fault_class: np.ndarray
    onset_step: np.ndarray
    zone: BenchmarkZone
    detection_window_steps: _score.WindowSteps

    @cached_property
    def indices(self) -> dict[str, np.ndarray]:
        """patan2007's per-episode indices (:func:`~fdi_gym.metrics.indices.episode_indices`)."""
        return episode_indices(self.actions, self.fault_class, self.onset_step, self.zone)

    @cached_property
    def terms(self) -> dict[str, np.ndarray]:
        """The score's per-episode terms (:func:`~fdi_gym.metrics.score.episode_terms`)."""
        return _score.episode_terms(
            self.actions,
            self.fault_class,
            self.onset_step,
            self.zone,
            self.detection_window_steps,
            indices=self.indices,
        )


def _faulty_macro(class_values: Mapping[int, np.ndarray]) -> np.ndarray:
    """Mean over the fault classes present of their values, skipping undefined (NaN) ones."""
    faulty = [value for c, value in class_values.items() if c >= 1]
    if not faulty:
        return np.array(np.nan)
    stacked = np.stack(faulty)
    defined = ~np.isnan(stacked)
    count = defined.sum(axis=0)
    return np.divide(
        np.where(defined, stacked, 0.0).sum(axis=0),
        count,
        out=np.full(count.shape, np.nan),
        where=count > 0,
    )


def _class_medians(values: np.ndarray, fault_class: np.ndarray) -> dict[int, np.ndarray]:
    """Median of the defined values per class present (NaN where none is defined)."""
    out = {}
    with warnings.catch_warnings():
        # nanmedian warns on all-NaN slices; those are undefined (NaN) by design.
        warnings.simplefilter("ignore", RuntimeWarning)
        for c in np.unique(fault_class):
            out[int(c)] = np.asarray(np.nanmedian(values[..., fault_class == c], axis=-1))
    return out


class Metric(ABC):
    """One metric of the benchmark.

    Class attributes:
        name: stable identifier (summary key, board column id).
        label: short column header.
        higher_is_better: the direction.
        record_key: the per-episode field of the episode records that holds its value.
        description: one sentence for the board and docs.
        precision: decimals shown.
    """

    name: ClassVar[str]
    label: ClassVar[str]
    higher_is_better: ClassVar[bool]
    record_key: ClassVar[str]
    description: ClassVar[str]
    precision: ClassVar[int] = 3

    @abstractmethod
    def per_episode(self, decisions: Decisions) -> np.ndarray:
        """float64 ``(n_episodes,)``, NaN where the metric does not apply to an episode."""

    def class_values(self, values: np.ndarray, fault_class: np.ndarray) -> dict[int, np.ndarray]:
        """The metric within each class present (default: the mean of the defined values)."""
        return _score.class_means(values, fault_class)

    @abstractmethod
    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        """The metric over all episodes: ``values`` ``(..., n)`` -> ``(...)``, NaN if
        undefined."""


class _FaultClassMacro(Metric):
    """Mean over the fault classes of the class values (fault-free episodes excluded)."""

    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        return _faulty_macro(self.class_values(values, fault_class))


class _FaultFreeMean(Metric):
    """The value over the fault-free episodes (class 0)."""

    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        fault_free = np.asarray(fault_class) == 0
        if not fault_free.any():
            return np.full(np.shape(values)[:-1], np.nan)
        part = np.asarray(values)[..., fault_free]
        return self.class_values(part, np.zeros(part.shape[-1], np.int64))[0]


class _IndexMetric(Metric):
    """A patan2007 index of :func:`~fdi_gym.metrics.indices.episode_indices`."""

    def per_episode(self, decisions: Decisions) -> np.ndarray:
        return np.asarray(decisions.indices[self.record_key], dtype=np.float64)


class _TermMetric(Metric):
    """A term of :func:`~fdi_gym.metrics.score.episode_terms`."""

    def per_episode(self, decisions: Decisions) -> np.ndarray:
        return np.asarray(decisions.terms[self.record_key], dtype=np.float64)


# -- the ranking score and its detection variant ---------------------------------------------
class IsolationScore(_TermMetric):
    name = "isolation_score"
    label = "isolation score"
    higher_is_better = True
    record_key = "isolation_term"
    description = (
        "the ranking score: mean over fault classes of (windowed isolation credit "
        "- pre-fault false-alarm charge) - fault-free false-alarm charge, each alarm "
        "charged by its steps and once more per raised alarm (fdi_gym.metrics.score)"
    )

    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        return _score.score_from_terms(values, fault_class)


class DetectionScore(_TermMetric):
    name = "detection_score"
    label = "detection score"
    higher_is_better = True
    record_key = "detection_term"
    description = (
        "the isolation score with any alarm in place of the right class; not "
        "ranked (an observation-ignoring policy can score above 0 on it)"
    )

    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        return _score.score_from_terms(values, fault_class)


class IsolationCredit(_TermMetric, _FaultClassMacro):
    name = "isolation_credit"
    label = "isolation credit"
    higher_is_better = True
    record_key = "isolation_credit"
    description = "share of the detection window [t0, t0 + W_c) with the right class"


class DetectionCredit(_TermMetric, _FaultClassMacro):
    name = "detection_credit"
    label = "detection credit"
    higher_is_better = True
    record_key = "detection_credit"
    description = "share of the detection window [t0, t0 + W_c) with an alarm"


# -- the operator's figures ------------------------------------------------------------------
class FaultFreeAlarmShare(_TermMetric, _FaultFreeMean):
    name = "fault_free_alarm_share"
    label = "fault-free episodes with an alarm"
    higher_is_better = False
    record_key = "any_false_alarm"
    description = "share of fault-free episodes with any alarm in the zone"


class FalseAlarmsPer1000Steps(_TermMetric, _FaultFreeMean):
    name = "false_alarms_per_1000_steps"
    label = "false alarms / 1000 fault-free steps"
    higher_is_better = False
    record_key = "false_alarms_per_1000_steps"
    description = "alarms raised (off-to-on switches) per 1000 zone steps of fault-free episodes"
    precision = 2


class _AllEpisodesMean(Metric):
    """The mean over every episode where the value is defined (faulty and fault-free)."""

    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        return _score.class_means(values, np.zeros(np.shape(fault_class), np.int64))[0]


class FalseAlarmCharge(_TermMetric, _AllEpisodesMean):
    name = "false_alarm_charge"
    label = "false-alarm charge"
    higher_is_better = False
    record_key = "false_alarm_charge"
    description = (
        "what the score charges an episode for its false alarms (before the onset, "
        "or anywhere if fault-free): steps plus rho per raised alarm, capped at 1; "
        "mean over all episodes"
    )


class RaisedFalseAlarms(_TermMetric, _AllEpisodesMean):
    name = "raised_false_alarms"
    label = "raised false alarms / episode"
    higher_is_better = False
    record_key = "raised_false_alarms"
    description = (
        "alarms raised before the onset, or anywhere if fault-free (each one an "
        "operator answers); mean over all episodes"
    )
    precision = 2


# -- patan2007 §5.4 ---------------------------------------------------------------------------
class FalseDetectionRate(_IndexMetric):
    name = "r_fd"
    label = "r_fd"
    higher_is_better = False
    record_key = "r_fd"
    description = (
        "false detection rate (patan2007 eq. 24): alarm share before the onset, "
        "whole zone if fault-free; mean over all episodes"
    )

    def aggregate(self, values: np.ndarray, fault_class: np.ndarray) -> np.ndarray:
        return _score.class_means(values, np.zeros(np.shape(fault_class), np.int64))[0]


class TrueDetectionRate(_IndexMetric, _FaultClassMacro):
    name = "r_td"
    label = "r_td"
    higher_is_better = True
    record_key = "r_td"
    description = "true detection rate (patan2007 eq. 25): alarm share from the onset on"


class DetectedShare(_IndexMetric, _FaultClassMacro):
    name = "detected_share"
    label = "detected"
    higher_is_better = True
    record_key = "detected"
    description = "share of faulty episodes with the alarm on at t_hor (a permanent decision)"
    precision = 2

    def per_episode(self, decisions: Decisions) -> np.ndarray:
        detected = decisions.indices["detected"].astype(np.float64)
        return np.where(np.asarray(decisions.fault_class) >= 1, detected, np.nan)


class DetectionTimeMedian(_IndexMetric, _FaultClassMacro):
    name = "t_dt_median"
    label = "median t_dt (steps)"
    higher_is_better = False
    record_key = "t_dt"
    description = (
        "detection time (patan2007 Fig. 4): steps from the onset to the permanent "
        "alarm; median over detected episodes"
    )
    precision = 0

    def class_values(self, values: np.ndarray, fault_class: np.ndarray) -> dict[int, np.ndarray]:
        return _class_medians(values, fault_class)


class FirstAlarmMedian(_IndexMetric, _FaultClassMacro):
    name = "first_alarm_median"
    label = "median first alarm (steps)"
    higher_is_better = False
    record_key = "first_alarm"
    description = "steps from the onset to the first alarm after it; median"
    precision = 0

    def class_values(self, values: np.ndarray, fault_class: np.ndarray) -> dict[int, np.ndarray]:
        return _class_medians(values, fault_class)


class IsolationAccuracy(_IndexMetric, _FaultClassMacro):
    name = "isolation_accuracy"
    label = "isolation accuracy"
    higher_is_better = True
    record_key = "isolation_accuracy"
    description = "share of the post-onset zone with the right class"


class TrueIsolationRate(_IndexMetric, _FaultClassMacro):
    name = "r_ti"
    label = "r_ti"
    higher_is_better = True
    record_key = "r_ti"
    description = "true isolation rate: the right class among post-onset alarm steps"
    precision = 2


#: Every metric, in display order. The first is the ranking score.
METRICS: tuple[Metric, ...] = (
    IsolationScore(),
    DetectionScore(),
    IsolationCredit(),
    DetectionCredit(),
    FaultFreeAlarmShare(),
    FalseAlarmsPer1000Steps(),
    FalseAlarmCharge(),
    RaisedFalseAlarms(),
    FalseDetectionRate(),
    TrueDetectionRate(),
    DetectedShare(),
    DetectionTimeMedian(),
    FirstAlarmMedian(),
    IsolationAccuracy(),
    TrueIsolationRate(),
)
#: The metric the board ranks by.
RANKING_METRIC: Metric = METRICS[0]


def metric(name: str) -> Metric:
    """The registered metric called ``name``; an unknown name lists the valid ones."""
    for candidate in METRICS:
        if candidate.name == name:
            return candidate
    raise ValueError(f"unknown metric {name!r}; registered: {[m.name for m in METRICS]}")


def episode_values(decisions: Decisions) -> dict[str, np.ndarray]:
    """Every metric's per-episode values, keyed by :attr:`Metric.record_key`."""
    return {m.record_key: m.per_episode(decisions) for m in METRICS}


def _json_number(value: Any) -> float | None:
    value = float(value)
    return None if math.isnan(value) else value


def summarise_values(
    values: Mapping[str, ArrayLike], fault_class: ArrayLike, metrics: Sequence[Metric] = METRICS
) -> dict[str, Any]:
    """The run summary from per-episode values (``{record_key: (n,) values}``, None or NaN
    where undefined, e.g. read back from episode records).

    Returns a JSON-serialisable dict (plain floats, None where undefined)::

        {"n_episodes": int,
         "per_class": {"<class id>": {"n_episodes": int, "<metric name>": value, ...}, ...},
         "macro": {"<metric name>": aggregate, ...}}

    ``per_class`` keys are sorted numerically; a class's value of a score metric is its term
    of the score (for class ``0``: ``-mean F0``).
    """
    fc = as_int_array(np.atleast_1d(np.asarray(fault_class)), "fault_class")
    arrays = {}
    for m in metrics:
        raw = values[m.record_key]
        arr = np.array([np.nan if v is None else v for v in np.atleast_1d(raw)], dtype=np.float64)
        if arr.shape != fc.shape:
            raise ValueError(
                f"values[{m.record_key!r}] has shape {arr.shape}, expected "
                f"{fc.shape} (one value per episode)"
            )
        arrays[m.name] = arr
    per_class: dict[str, dict[str, Any]] = {}
    classes = [int(c) for c in np.unique(fc)]
    class_values = {m.name: m.class_values(arrays[m.name], fc) for m in metrics}
    for c in classes:
        entry: dict[str, Any] = {"n_episodes": int(np.count_nonzero(fc == c))}
        for m in metrics:
            entry[m.name] = _json_number(class_values[m.name][c])
        per_class[str(c)] = entry
    macro = {
        m.name: _json_number(m.aggregate(arrays[m.name], fc)) if fc.size else None for m in metrics
    }
    return {"n_episodes": int(fc.size), "per_class": per_class, "macro": macro}


def summarise(decisions: Decisions) -> dict[str, Any]:
    """:func:`summarise_values` of the decisions' :func:`episode_values`."""
    return summarise_values(episode_values(decisions), decisions.fault_class)
