"""The benchmark's ranking score: windowed isolation credit, every false alarm charged.

This module is the one place where the ranking score is defined and argued. The patan2007
indices (``t_dt``, ``r_fd``, ``r_td``, :mod:`fdi_gym.metrics.indices`) are the papers' numbers
and stay as they are; this score is ours.

## Definition

Decisions ``a[k]`` (``0`` = no alarm, ``c >= 1`` = alarm with class ``c``) are scored inside
the benchmark zone ``[t_on, t_hor]`` (``L = t_hor - t_on + 1`` steps). ``W`` is the env's
detection window (``detection_window_steps``: 500 steps for the two tanks, 250 for the DC
motor). Per faulty episode of class ``c`` with onset ``t0``:

* isolation credit ``I`` = share of the detection window ``[t0, t0 + W)`` whose decision is
  exactly ``c``. Detecting and isolating at delay ``d`` and holding it earns ``(W - d) / W``
  (a linear delay discount); nothing after the window counts.
* detection credit ``D`` = the same with any alarm instead of the right class.
* ``F`` = patan2007's ``r_fd``: the alarm share of the pre-fault zone ``[t_on, t0)`` (0 when
  that zone is empty; the official onsets are at least 200 steps after ``t_on``).

Per fault-free episode: ``F0`` = ``r_fd`` over the whole zone. With ``n`` the number of fault
classes present and ``mean_c`` the mean over the episodes of class ``c``::

    isolation_score = mean over fault classes c of (mean_c I - mean_c F) - mean over fault-free F0
    detection_score = mean over fault classes c of (mean_c D - mean_c F) - mean over fault-free F0

(``- mean F0`` is taken as 0 when no fault-free episode is present.) A perfect detector
(silent before the onset and in fault-free episodes, the right class from the onset on) scores
1; a detector that never alarms scores 0. Per episode the score's term is ``Q = I - F``
(faulty) or ``Q = -F0`` (fault-free) -- :func:`episode_terms` -- and the score is
:func:`score_from_terms` of those terms.

On shortened (unofficial) episodes the window is clipped to the zone (``W_e = min(W, t_hor -
t0 + 1)`` steps, credit = share of those); on the official splits every window fits
(:func:`check_detection_window`, enforced by the evaluator).

## Why fault-free false alarms carry weight 1, and why the window

The score is linear in the per-step decisions: it is a sum over steps ``k`` of what the
decision at ``k`` contributes. Consider a policy that ignores its observations (the same
decision sequence in every episode; a random policy's expected score is a mixture of those).
Its alarm with class ``c`` at a zone step ``k`` earns isolation credit only in the class-``c``
episodes whose window covers ``k``. With onsets uniform over ``R`` steps, that happens with
probability at most ``W / R`` per episode, for ``1 / W`` of its credit, averaged over ``n``
classes: **at most ``1 / (n R)`` in expectation**. The same alarm costs **``1 / L``** through
``F0`` (every fault-free episode sees it), plus its ``F`` share in episodes whose onset is
later. So every observation-ignoring policy scores ``<= 0`` in expectation whenever
``n R > L``, for every ``W``:

| env | n | R (onset range) | L (zone) | 1 / (n R) | 1 / L | margin |
|---|---|---|---|---|---|---|
| TwoTanks-Fault-v1 | 15 | 3001 (600..3600) | 4900 (100..4999) | 2.22e-5 | 2.04e-4 | 9.2x |
| DCMotor-Fault-v1 | 12 | 2501 (1000..3500) | 4800 (200..4999) | 3.33e-5 | 2.08e-4 | 6.3x |
| ThreeTanks-Fault-v0 | 16 | 3001 (1000..4000) | 4800 (200..4999) | 2.08e-5 | 2.08e-4 | 10.0x |

The bound holds only in that range (``n R > L``); an env with few classes or a short onset
range needs a larger weight on ``F0``. On a given split the exact best score of any
observation-ignoring policy (chosen with hindsight, knowing every onset) is
:func:`blind_policy_bound`; the evaluator refuses an official plan on which it is above 0, so
the statement holds on every official split, the secret one included, not only on average.

Why not "the nominal class as one more macro term" (weight ``1 / (n + 1)`` on ``F0``): the
cost per alarm step drops to ``1 / ((n + 1) L)``, below the gain near the end of the onset
range, where no episode is still in its pre-fault zone. On the two tanks an alarm with one
class over ``[3000, 3250)`` in every episode then earns about ``+0.0015`` in expectation (a
blanket alarm over ``[3000, 3500)`` roughly breaks even), for a policy that looks at nothing.

Without the window (credit over all of ``[t0, t_hor]``), late blanket alarms earn credit:
"class 1 from step 3001" is right for the whole post-onset zone of every class-1 episode.
With the window, credit ends ``W`` steps after the onset, and the window's linear discount
rewards early decisions.

The detection variant does **not** have the observation-ignoring bound: one blind alarm earns
detection credit in every class at once, ``1 / R`` in expectation against the same ``1 / L``
cost, and ``R < L`` on both envs: on the two tanks' dev split, an alarm over steps
``[2800, 3800)`` in every episode scores 0.094 on it (:func:`blind_policy_bound`'s
``detection_score`` is the exact best, 0.10..0.17 on the official splits of the v1 envs). It
is shown next to the isolation score so that their difference is the cost of wrong classes
(both charge the same false alarms), and it is never used for ranking.

## The env reward aligned with the score

:func:`step_rewards` gives a per-step reward whose episode sum is ``W`` times the episode's
term ``Q_e`` of the isolation score, with ``Q_e = -((1 - p0) / p0) F0_e`` for a fault-free
episode, ``p0`` being the probability that a training episode is fault-free (the env's
``nominal_probability``). With fault classes drawn uniformly, the expected return is then
``W (1 - p0)`` times the expected score: maximising the return maximises the score.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from fdi_gym.metrics.indices import BenchmarkZone, checked_episodes, episode_indices

__all__ = [
    "TERM_KEYS",
    "BlindPolicyBound",
    "RewardSchedule",
    "blind_policy_bound",
    "check_detection_window",
    "class_means",
    "episode_terms",
    "score_from_terms",
    "step_reward",
    "step_rewards",
]

#: Keys of the dict returned by :func:`episode_terms`.
TERM_KEYS: tuple[str, ...] = (
    "isolation_credit",
    "detection_credit",
    "false_alarm_share",
    "isolation_term",
    "detection_term",
    "any_false_alarm",
    "false_alarms_per_1000_steps",
)


def _check_window_steps(window_steps: object) -> int:
    if isinstance(window_steps, (bool, np.bool_)) or not isinstance(
        window_steps, (int, np.integer)
    ) or window_steps < 1:
        raise ValueError(f"window_steps must be an int >= 1 (steps), got {window_steps!r}")
    return int(window_steps)


def check_detection_window(onset_range: tuple[int, int], zone: BenchmarkZone,
                           window_steps: int, what: str = "the env") -> None:
    """Refuse a set-up whose latest detection window does not fit in the zone.

    Every onset in ``onset_range`` (inclusive) must lie in the zone and have its window
    ``[t0, t0 + window_steps)`` inside it: ``last onset + window_steps - 1 <= zone.t_hor``.

    Raises:
        ValueError: naming ``what``, the onsets, the window and the zone.
    """
    window = _check_window_steps(window_steps)
    first, last = (int(v) for v in onset_range)
    if first < zone.t_on or last + window - 1 > zone.t_hor:
        raise ValueError(
            f"{what}: onsets {first}..{last} with a detection window of {window} steps need "
            f"t_on <= {first} and {last} + {window} - 1 = {last + window - 1} <= t_hor, but "
            f"the benchmark zone is [{zone.t_on}, {zone.t_hor}]; shorten the window, move the "
            "onsets earlier or the horizon later")


def _window_bounds(fc: NDArray[np.int64], onset: NDArray[np.int64], zone: BenchmarkZone,
                   window: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Zone-relative window start and exclusive end per episode (0, 0 for fault-free ones)."""
    faulty = fc >= 1
    start = np.where(faulty, onset - zone.t_on, 0)
    end = np.where(faulty, np.minimum(start + window, zone.length), 0)
    return start, end


def episode_terms(actions: ArrayLike, fault_class: ArrayLike, onset_step: ArrayLike,
                  zone: BenchmarkZone, window_steps: int,
                  indices: dict[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """Per-episode terms of the score (see the module docstring), float64, NaN where a term
    does not apply to the episode.

    Args:
        actions, fault_class, onset_step, zone: as for
            :func:`~fdi_gym.metrics.indices.episode_indices` (same checks, same errors).
        window_steps: the detection window ``W`` (steps, >= 1).
        indices: the episodes' :func:`~fdi_gym.metrics.indices.episode_indices`, if already
            computed (``F`` and ``F0`` are its ``r_fd``).

    Returns:
        A dict with keys :data:`TERM_KEYS`, arrays of shape ``(n_episodes,)`` (0-d for 1-D
        ``actions``):

        * ``isolation_credit`` ``I``, ``detection_credit`` ``D``, ``false_alarm_share`` ``F``:
          faulty episodes only;
        * ``isolation_term`` ``I - F`` (faulty) or ``-F0`` (fault-free), ``detection_term``
          ``D - F`` or ``-F0``;
        * ``any_false_alarm`` (1.0 if a fault-free episode alarms anywhere in the zone, else
          0.0) and ``false_alarms_per_1000_steps`` (alarm *onsets*, i.e. off-to-on switches,
          counting an alarm already on at ``t_on`` as one, per 1000 zone steps): fault-free
          episodes only. Onsets, not alarm steps: an operator answers each raised alarm once,
          however long it is held; the held share is ``F0`` already.
    """
    window = _check_window_steps(window_steps)
    acts, fc, onset, single = checked_episodes(actions, fault_class, onset_step, zone)
    if indices is None:
        indices = episode_indices(acts, fc, onset, zone)
    r_fd = np.atleast_1d(np.asarray(indices["r_fd"], dtype=np.float64))
    if r_fd.shape != fc.shape:
        raise ValueError(f"indices['r_fd'] has shape {r_fd.shape}, expected {fc.shape}")
    faulty = fc >= 1
    z = acts[:, zone.t_on: zone.t_hor + 1]
    alarm = z != 0
    steps = np.arange(z.shape[1])[np.newaxis, :]
    start, end = _window_bounds(fc, onset, zone, window)
    in_window = (steps >= start[:, None]) & (steps < end[:, None])
    length = np.maximum(end - start, 1)  # >= 1 for faulty episodes (t0 <= t_hor)
    nan = np.full(fc.shape, np.nan)
    isolation = np.where(faulty, np.count_nonzero(in_window & (z == fc[:, None]), axis=1)
                         / length, nan)
    detection = np.where(faulty, np.count_nonzero(in_window & alarm, axis=1) / length, nan)
    # F: r_fd of the pre-fault zone; an empty pre-fault zone has no false alarm to charge.
    false_share = np.where(faulty, np.nan_to_num(r_fd, nan=0.0), nan)
    f0 = np.where(faulty, nan, r_fd)
    raised = alarm & ~np.concatenate([np.zeros((len(fc), 1), bool), alarm[:, :-1]], axis=1)
    out = {
        "isolation_credit": isolation,
        "detection_credit": detection,
        "false_alarm_share": false_share,
        "isolation_term": np.where(faulty, isolation - false_share, -f0),
        "detection_term": np.where(faulty, detection - false_share, -f0),
        "any_false_alarm": np.where(faulty, nan, alarm.any(axis=1).astype(np.float64)),
        "false_alarms_per_1000_steps": np.where(
            faulty, nan, np.count_nonzero(raised, axis=1) * 1000.0 / zone.length),
    }
    if single:
        out = {key: np.squeeze(value, axis=0) for key, value in out.items()}
    return out


def class_means(values: ArrayLike, fault_class: ArrayLike) -> dict[int, np.ndarray]:
    """Mean of ``values`` (shape ``(..., n_episodes)``) over the episodes of each class present,
    ignoring NaN (all-NaN gives NaN, without a warning): ``{class id: array (...)}``.

    One pass over the values whatever the number of classes (episodes grouped by class, then
    ``np.add.reduceat``): the board aggregates thousands of bootstrap resamples at once."""
    vals = np.asarray(values, dtype=np.float64)
    fc = np.asarray(fault_class)
    if vals.shape[-1:] != fc.shape:
        raise ValueError(f"values end in {vals.shape[-1:]} episodes, fault_class has "
                         f"shape {fc.shape}")
    if fc.size == 0:
        return {}
    order = np.argsort(fc, kind="stable")
    grouped = fc[order]
    if np.any(order != np.arange(fc.size)):
        vals = vals[..., order]
    starts = np.flatnonzero(np.r_[True, grouped[1:] != grouped[:-1]])
    defined = ~np.isnan(vals)
    if defined.all():  # the common case: no undefined value, plain segment sums
        totals = np.add.reduceat(vals, starts, axis=-1)
        counts = np.diff(np.r_[starts, fc.size])
    else:
        totals = np.add.reduceat(np.where(defined, vals, 0.0), starts, axis=-1)
        counts = np.add.reduceat(defined.astype(np.int64), starts, axis=-1)
    means = np.divide(totals, counts, out=np.full(totals.shape, np.nan), where=counts > 0)
    return {int(c): means[..., i] for i, c in enumerate(grouped[starts])}


def score_from_terms(terms: ArrayLike, fault_class: ArrayLike) -> np.ndarray:
    """The score of per-episode terms (``isolation_term`` or ``detection_term`` of
    :func:`episode_terms`), vectorised over leading axes: ``terms`` ``(..., n_episodes)`` gives
    ``(...)``. Mean over the fault classes present of their mean term, plus the mean term of
    the fault-free episodes (``-mean F0``; 0 if there are none). NaN if no faulty episode is
    present."""
    means = class_means(terms, fault_class)
    faulty = [value for c, value in means.items() if c >= 1]
    nominal = means.get(0)
    if not faulty:
        shape = np.shape(terms)[:-1]
        return np.full(shape, np.nan)
    total = np.mean(np.stack(faulty), axis=0)
    return total + nominal if nominal is not None else total


def _check_probability(nominal_probability: float) -> float:
    p0 = float(nominal_probability)
    if not 0.0 < p0 <= 1.0:
        raise ValueError(f"nominal_probability must be in (0, 1], got {nominal_probability!r}")
    return p0


@dataclass(frozen=True)
class RewardSchedule:
    """The reward of every decision of a batch of episodes, from their ground truth (the one
    statement of the reward's values; :func:`step_reward` and :func:`step_rewards` use it, and
    so do the envs, which build one per reset and then only look up steps).

    Per row: the detection window ``[window_start, window_end)`` (clipped to the zone), what a
    right decision in it earns (``correct``), what an alarm before it costs in a faulty episode
    (``pre_cost``, the pre-fault zone being ``[t_on, window_start)``) and what an alarm in the
    zone costs in a fault-free one (``nominal_cost``). Arrays of the batch's shape.
    """

    fault_class: np.ndarray
    window_start: np.ndarray
    window_end: np.ndarray
    correct: np.ndarray
    pre_cost: np.ndarray
    nominal_cost: float
    zone: BenchmarkZone
    #: The same rules per row as the two spans :meth:`reward` tests: a right decision earns
    #: ``correct`` in ``[window_start, credit_end)`` (the window; empty for a fault-free row),
    #: an alarm earns ``alarm_reward`` in ``[zone.t_on, cost_end)`` (before the window in a
    #: faulty row, ``-pre_cost``; in the whole zone in a fault-free one, ``-nominal_cost``).
    credit_end: np.ndarray
    cost_end: np.ndarray
    alarm_reward: np.ndarray

    @classmethod
    def build(cls, fault_class: ArrayLike, onset_step: ArrayLike, zone: BenchmarkZone,
              window_steps: int, nominal_probability: float) -> RewardSchedule:
        window = _check_window_steps(window_steps)
        p0 = _check_probability(nominal_probability)
        c, t0 = np.asarray(fault_class), np.asarray(onset_step)
        faulty = c >= 1
        start = np.where(faulty, t0, zone.t_on)
        end = np.minimum(start + window, zone.t_hor + 1)  # clipped on shortened zones
        pre_cost = window / np.maximum(start - zone.t_on, 1)
        nominal_cost = window * (1.0 - p0) / (p0 * zone.length)
        return cls(
            fault_class=c, window_start=start, window_end=end,
            correct=window / np.maximum(end - start, 1), pre_cost=pre_cost,
            nominal_cost=nominal_cost, zone=zone, credit_end=np.where(faulty, end, start),
            cost_end=np.where(faulty, start, zone.t_hor + 1),
            alarm_reward=np.where(faulty, -pre_cost, -nominal_cost),
        )

    def reward(self, action: ArrayLike, step: ArrayLike) -> np.ndarray:
        """The reward of ``action`` at ``step`` (broadcast against the schedule's rows): in a
        faulty row, ``correct`` for its class in the window minus ``pre_cost`` for an alarm
        before it; in a fault-free row, ``-nominal_cost`` for an alarm in the zone; else 0
        (the two spans of a row never overlap, so at most one term is not 0)."""
        a, k = np.asarray(action), np.asarray(step)
        costed = (a != 0) & (k >= self.zone.t_on) & (k < self.cost_end)
        credited = (a == self.fault_class) & (k >= self.window_start) & (k < self.credit_end)
        return np.asarray(np.where(credited, self.correct,
                                   np.where(costed, self.alarm_reward, 0.0)), dtype=np.float64)


def step_reward(action: ArrayLike, step: ArrayLike, fault_class: ArrayLike,
                onset_step: ArrayLike, zone: BenchmarkZone, window_steps: int,
                nominal_probability: float) -> np.ndarray:
    """The reward of one decision, elementwise over broadcastable arrays (e.g. one step of a
    vector env: ``action``, ``fault_class`` and ``onset_step`` of shape ``(B,)``, ``step`` the
    step index of each row). See :func:`step_rewards` for the values and why, and
    :class:`RewardSchedule` for the statement of them. Actions are not validated here (the env
    does)."""
    schedule = RewardSchedule.build(fault_class, onset_step, zone, window_steps,
                                    nominal_probability)
    return schedule.reward(action, step)


def step_rewards(actions: ArrayLike, fault_class: ArrayLike, onset_step: ArrayLike,
                 zone: BenchmarkZone, window_steps: int,
                 nominal_probability: float) -> np.ndarray:
    """Per-step rewards of whole episodes, aligned with the isolation score (see the module
    docstring); :func:`step_reward` is the same one step at a time.

    Per step ``k`` and episode (``W`` = ``window_steps``, ``L`` = zone length, ``p0`` =
    ``nominal_probability``, the probability that a training episode is fault-free):

    * faulty episode of class ``c``, onset ``t0``: ``+1`` for ``k`` in ``[t0, t0 + W)`` when
      the decision is ``c`` (``+W / W_e`` when a shortened zone clips the window to ``W_e``
      steps), ``-W / (t0 - t_on)`` for an alarm at ``k`` in ``[t_on, t0)``;
    * fault-free episode: ``-W (1 - p0) / (p0 L)`` for an alarm in the zone;
    * every other step: 0.

    The sum over an episode is exactly ``W`` times its term ``Q_e`` (``I - F``, or
    ``-((1 - p0) / p0) F0``). Over episodes drawn fault-free with probability ``p0`` and
    otherwise of a uniformly drawn fault class, ``E[Q] = (1 - p0) * score``; over a given set
    of episodes, weighting fault-free ones by ``p0 / n_fault_free`` and those of class ``c``
    by ``(1 - p0) / (n_classes n_c)``, the weighted mean return is ``W (1 - p0)`` times
    :func:`score_from_terms` of the same decisions (tested). An RL detector rewarded this way
    optimises the ranking score: early, right, held isolation pays until the window ends, and
    every false alarm costs what it costs in the score.

    Args:
        actions, fault_class, onset_step, zone: as for
            :func:`~fdi_gym.metrics.indices.episode_indices` (same checks, same errors).
        window_steps: the detection window ``W``.
        nominal_probability: ``p0`` in ``(0, 1]``.

    Returns:
        float64 rewards with the shape of ``actions``.
    """
    _check_window_steps(window_steps)
    _check_probability(nominal_probability)
    acts, fc, onset, single = checked_episodes(actions, fault_class, onset_step, zone)
    steps = np.arange(acts.shape[1])[np.newaxis, :]
    rewards = step_reward(acts, steps, fc[:, None], onset[:, None], zone, window_steps,
                          nominal_probability)
    return rewards[0] if single else rewards


@dataclass(frozen=True)
class BlindPolicyBound:
    """The best any observation-ignoring policy can score on a given set of episodes.

    Attributes:
        isolation_score: the highest isolation score of a decision sequence that is the same in
            every episode, chosen knowing every episode's class and onset (0 when silence is
            best). Random policies that ignore their observations score this at most in
            expectation.
        detection_score: the same for the detection variant.
        isolation_decisions: a decision sequence (shape ``(t_hor + 1,)``, int64) that reaches
            ``isolation_score`` when used in every episode.
    """

    isolation_score: float
    detection_score: float
    isolation_decisions: np.ndarray


def blind_policy_bound(fault_class: ArrayLike, onset_step: ArrayLike, zone: BenchmarkZone,
                       window_steps: int) -> BlindPolicyBound:
    """The exact best score of an observation-ignoring policy on these episodes.

    The score is a sum over steps of what each step's decision contributes, so the best
    sequence used in every episode picks, at every zone step, the class whose alarm
    contributes most (its isolation credit in that class minus the false-alarm charges of
    the step in pre-fault zones and fault-free episodes), or silence when none contributes
    more than 0. See the module docstring for why this is below 0 on the official splits.
    """
    window = _check_window_steps(window_steps)
    fc = np.atleast_1d(np.asarray(fault_class, dtype=np.int64))
    onset = np.atleast_1d(np.asarray(onset_step, dtype=np.int64))
    dummy = np.zeros((len(fc), zone.t_hor + 1), dtype=np.int64)
    _, fc, onset, _ = checked_episodes(dummy, fc, onset, zone)
    classes = [int(c) for c in np.unique(fc) if c >= 1]
    n_zone = zone.length
    if not classes:
        return BlindPolicyBound(float("nan"), float("nan"),
                                np.zeros(zone.t_hor + 1, dtype=np.int64))
    start, end = _window_bounds(fc, onset, zone, window)
    gain = np.zeros((len(classes), n_zone + 1))
    pre_cost = np.zeros(n_zone + 1)
    for row, c in enumerate(classes):
        members = np.flatnonzero(fc == c)
        weight = 1.0 / (len(classes) * len(members))
        np.add.at(gain[row], start[members], weight / (end[members] - start[members]))
        np.add.at(gain[row], end[members], -weight / (end[members] - start[members]))
        charged = members[start[members] > 0]
        np.add.at(pre_cost, 0, weight * np.sum(1.0 / start[charged]))
        np.add.at(pre_cost, start[charged], -weight / start[charged])
    gain = np.cumsum(gain, axis=1)[:, :n_zone]
    cost = np.cumsum(pre_cost)[:n_zone] + (1.0 / n_zone if np.any(fc == 0) else 0.0)
    isolation_step = gain - cost[None, :]
    best_row = np.argmax(isolation_step, axis=0)
    best = isolation_step[best_row, np.arange(n_zone)]
    decisions = np.zeros(zone.t_hor + 1, dtype=np.int64)
    decisions[zone.t_on:] = np.where(best > 0, np.array(classes)[best_row], 0)
    detection_step = gain.sum(axis=0) - cost
    return BlindPolicyBound(float(np.sum(np.maximum(best, 0.0))),
                            float(np.sum(np.maximum(detection_step, 0.0))), decisions)
