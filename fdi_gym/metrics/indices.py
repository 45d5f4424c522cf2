"""FDI performance indices of the DAMADICS benchmark (patan2007, §5.4, eqs. 24-25, Fig. 4).

A detector is scored on episodes, each a sequence of per-step integer decisions ``a[0..n-1]``:
action ``0`` means "no fault / no alarm" and action ``k >= 1`` means "alarm, fault class k".
Every episode has a ground truth: its ``fault_class`` (``0`` for a fault-free, nominal episode)
and, for faulty episodes, its ``onset_step`` ``t_from`` (the first step at which the fault is
active; nominal episodes ignore it and callers conventionally pass ``-1``).

Only decisions inside the benchmark zone ``[t_on, t_hor]`` (inclusive, in steps counted from 0)
are scored. For a faulty episode of class ``c`` the per-episode indices are

``r_fd``
    false detection rate (eq. 24): share of the steps in ``[t_on, t_from)`` with the alarm on;
    NaN when the pre-fault zone is empty (``t_from == t_on``).
``r_td``
    true detection rate (eq. 25): share of the steps in ``[t_from, t_hor]`` with the alarm on
    (any class).
``t_dt``
    detection time: start of the *permanent* true decision minus ``t_from``. The permanent
    decision is the final run of alarm-on steps that lasts up to and including ``t_hor``,
    clipped to start no earlier than ``t_from``; alarms that flap on and off before it do not
    count (Fig. 4). NaN if the alarm is off at ``t_hor`` (fault undetected).
``detected``
    ``t_dt`` is defined.
``first_alarm``
    first alarm-on step in ``[t_from, t_hor]`` minus ``t_from``; NaN if there is none.
``isolation_accuracy``
    share of the steps in ``[t_from, t_hor]`` whose action is exactly ``c`` (no alarm is wrong).
``r_ti``
    true isolation rate, i.e. isolation given detection (the paper's recognition accuracy R):
    among alarm-on steps in ``[t_from, t_hor]``, the share whose action is ``c``; NaN if there
    is no alarm-on step there.

For a nominal episode ``r_fd`` is the share of the whole zone ``[t_on, t_hor]`` with the alarm
on; every other index is NaN and ``detected`` is False.

All times are in steps; callers convert to seconds with their own step length.

Typical use::

    zone = BenchmarkZone(t_on=0, t_hor=n_steps - 1)
    idx = concat_indices([episode_indices(a, c, t0, zone) for a, c, t0 in batches])

Per-class and macro summaries of these indices, and the benchmark's ranking score, are metric
objects in :mod:`fdi_gym.metrics.registry` (``summarise``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "FLOAT_INDEX_KEYS",
    "INDEX_KEYS",
    "BenchmarkZone",
    "as_int_array",
    "concat_indices",
    "episode_indices",
]

#: Keys of the dict returned by :func:`episode_indices`, in order.
INDEX_KEYS: tuple[str, ...] = (
    "fault_class",
    "onset_step",
    "r_fd",
    "r_td",
    "t_dt",
    "detected",
    "first_alarm",
    "isolation_accuracy",
    "r_ti",
)

#: The per-episode indices stored as float64 (NaN = undefined).
FLOAT_INDEX_KEYS: tuple[str, ...] = (
    "r_fd",
    "r_td",
    "t_dt",
    "first_alarm",
    "isolation_accuracy",
    "r_ti",
)


def _is_int_scalar(value: object) -> bool:
    # bool is a subclass of int, but BenchmarkZone(True, 5) is almost surely a bug.
    return isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_))


@dataclass(frozen=True)
class BenchmarkZone:
    """Inclusive step range ``[t_on, t_hor]`` over which decisions are scored.

    Attributes:
        t_on: first scored step (``>= 0``).
        t_hor: last scored step, the benchmark horizon (``>= t_on``; must also be at most
            ``n_steps - 1`` of the episodes it is applied to, checked by
            :func:`episode_indices`).
    """

    t_on: int
    t_hor: int

    def __post_init__(self) -> None:
        """Validate the bounds and normalise numpy integers to plain ``int``."""
        if not (_is_int_scalar(self.t_on) and _is_int_scalar(self.t_hor)):
            raise ValueError(
                "BenchmarkZone bounds must be integers (steps), got "
                f"t_on={self.t_on!r}, t_hor={self.t_hor!r}"
            )
        if not 0 <= self.t_on <= self.t_hor:
            raise ValueError(
                f"BenchmarkZone needs 0 <= t_on <= t_hor, got t_on={self.t_on}, t_hor={self.t_hor}"
            )
        # Frozen dataclass: go through object.__setattr__ so np.int64 becomes int (hashable,
        # JSON-friendly and identical in repr to a zone built from plain ints).
        object.__setattr__(self, "t_on", int(self.t_on))
        object.__setattr__(self, "t_hor", int(self.t_hor))

    @property
    def length(self) -> int:
        """Number of steps in the zone, ``t_hor - t_on + 1``."""
        return self.t_hor - self.t_on + 1


def as_int_array(value: ArrayLike, name: str) -> NDArray[np.int64]:
    """Convert ``value`` to an int64 array, rejecting anything that is not integer-valued.

    Integral floats (e.g. actions stored in a float buffer) are accepted; bools are not,
    because an alarm flag is not a fault class and silently mapping True to class 1 would
    hide a caller bug.
    """
    try:
        arr = np.asarray(value)
    except ValueError as exc:  # ragged nested lists
        raise ValueError(f"{name} must be a rectangular array of integers: {exc}") from exc
    if arr.dtype.kind == "f":
        bad = ~np.isfinite(arr) | (arr != np.trunc(arr))
        if np.any(bad):
            raise ValueError(
                f"{name} must contain integers, got non-integer value(s) such as "
                f"{arr[bad].flat[0]!r}"
            )
    elif arr.dtype.kind not in "iu":
        raise ValueError(f"{name} must contain integers, got dtype {arr.dtype}")
    return arr.astype(np.int64, copy=False)


def checked_episodes(
    actions: ArrayLike,
    fault_class: ArrayLike,
    onset_step: ArrayLike,
    zone: BenchmarkZone,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], bool]:
    """Validate the arguments of :func:`episode_indices` (same rules, same errors) and return
    ``(actions (n_episodes, n_steps), fault_class (n,), onset_step (n,), single)`` as int64,
    ``single`` telling whether ``actions`` was one 1-D episode. Every scorer of decision
    arrays (:mod:`fdi_gym.metrics.score` too) checks its input here.

    Raises:
        TypeError: ``zone`` is not a :class:`BenchmarkZone`.
        ValueError: see :func:`episode_indices`.
    """
    if not isinstance(zone, BenchmarkZone):
        raise TypeError(f"zone must be a BenchmarkZone, got {type(zone).__name__}")

    acts = as_int_array(actions, "actions")
    fc = as_int_array(fault_class, "fault_class")
    onset = as_int_array(onset_step, "onset_step")

    if acts.ndim not in (1, 2):
        raise ValueError(
            "actions must be 1-D (n_steps,) for one episode or 2-D (n_episodes, n_steps), "
            f"got {acts.ndim}-D with shape {acts.shape}"
        )
    single = acts.ndim == 1
    if single:
        for name, arr in (("fault_class", fc), ("onset_step", onset)):
            if arr.ndim != 0:
                raise ValueError(
                    f"{name} must be a scalar when actions is 1-D (one episode), "
                    f"got shape {arr.shape}"
                )
        acts = acts[np.newaxis, :]
        fc = fc.reshape(1)
        onset = onset.reshape(1)
    n_episodes, n_steps = acts.shape
    for name, arr in (("fault_class", fc), ("onset_step", onset)):
        if arr.shape != (n_episodes,):
            raise ValueError(
                f"{name} must have shape (n_episodes,) = ({n_episodes},) to match actions "
                f"of shape {acts.shape}, got shape {arr.shape}"
            )
    if n_steps == 0:
        raise ValueError("actions must have at least one step per episode, got n_steps = 0")

    if np.any(acts < 0):
        e, k = (int(i) for i in np.argwhere(acts < 0)[0])
        raise ValueError(
            "actions must be >= 0 (0 = no alarm, k >= 1 = alarm for fault class k), "
            f"got {acts[e, k]} at episode {e}, step {k}"
        )
    if np.any(fc < 0):
        e = int(np.flatnonzero(fc < 0)[0])
        raise ValueError(f"fault_class must be >= 0 (0 = nominal), got {fc[e]} for episode {e}")
    if zone.t_hor > n_steps - 1:
        raise ValueError(
            f"benchmark zone [{zone.t_on}, {zone.t_hor}] extends beyond the episodes: "
            f"t_hor must be <= n_steps - 1 = {n_steps - 1}"
        )

    faulty = fc >= 1
    outside = faulty & ((onset < zone.t_on) | (onset > zone.t_hor))
    if np.any(outside):
        e = int(np.flatnonzero(outside)[0])
        raise ValueError(
            f"episode {e} (fault_class {fc[e]}) has onset_step {onset[e]} outside the "
            f"benchmark zone: faulty episodes need {zone.t_on} <= onset_step <= {zone.t_hor} "
            f"({int(outside.sum())} episode(s) affected)"
        )

    return acts, fc, onset, single


def episode_indices(
    actions: ArrayLike,
    fault_class: ArrayLike,
    onset_step: ArrayLike,
    zone: BenchmarkZone,
) -> dict[str, np.ndarray]:
    """Compute the per-episode FDI indices (see the module docstring for definitions).

    Args:
        actions: integer decisions, shape ``(n_episodes, n_steps)``, or ``(n_steps,)`` for a
            single episode. ``0`` = no alarm, ``k >= 1`` = alarm for fault class ``k``.
        fault_class: true class per episode, shape ``(n_episodes,)`` (a scalar for 1-D
            ``actions``); ``0`` = nominal.
        onset_step: fault onset ``t_from`` per episode, same shape as ``fault_class``. Must
            satisfy ``zone.t_on <= onset_step <= zone.t_hor`` for faulty episodes; ignored
            (conventionally ``-1``) for nominal ones.
        zone: benchmark zone; ``zone.t_hor`` must be ``<= n_steps - 1``.

    Returns:
        A dict with keys :data:`INDEX_KEYS`: ``fault_class`` and ``onset_step`` as int64 echoes
        of the inputs, ``detected`` as bool, the other indices as float64 with NaN for
        "undefined". Arrays have shape ``(n_episodes,)``; for 1-D ``actions`` every array is
        0-d (shape ``()``), which :func:`concat_indices` accepts.

    Raises:
        TypeError: ``zone`` is not a :class:`BenchmarkZone`.
        ValueError: non-integer or negative actions or classes, wrong dimensions, mismatched
            lengths, a zone extending beyond the episode, or a faulty episode whose onset lies
            outside the zone.
    """
    acts, fc, onset, single = checked_episodes(actions, fault_class, onset_step, zone)
    n_episodes = acts.shape[0]
    faulty = fc >= 1

    # Work only on the zone: decisions outside it must not influence any index.
    z = acts[:, zone.t_on : zone.t_hor + 1]
    n_zone = z.shape[1]
    alarm = z != 0

    # Onset relative to the zone start. Nominal onsets are arbitrary (e.g. -1), so pin them to
    # 0 to keep the masks well-formed; their fault-specific results are overwritten with NaN.
    f = np.where(faulty, onset - zone.t_on, 0)
    post = np.arange(n_zone)[np.newaxis, :] >= f[:, np.newaxis]  # steps in [t_from, t_hor]

    n_pre = f
    n_post = n_zone - f  # >= 1 because t_from <= t_hor
    alarm_post = alarm & post
    n_alarm_pre = np.count_nonzero(alarm & ~post, axis=1)
    n_alarm_post = np.count_nonzero(alarm_post, axis=1)
    n_alarm_zone = n_alarm_pre + n_alarm_post
    # fc >= 1 for faulty rows, so an exact class match is always also an alarm.
    n_correct_post = np.count_nonzero((z == fc[:, np.newaxis]) & post, axis=1)

    nan = np.full(n_episodes, np.nan)

    r_fd = np.where(
        faulty,
        _safe_ratio(n_alarm_pre, n_pre),  # NaN when the pre-fault zone is empty
        n_alarm_zone / n_zone,  # nominal: the whole zone is "pre-fault"
    )
    r_td = np.where(faulty, n_alarm_post / n_post, nan)
    isolation_accuracy = np.where(faulty, n_correct_post / n_post, nan)
    r_ti = np.where(faulty, _safe_ratio(n_correct_post, n_alarm_post), nan)

    # First alarm after onset: argmax returns the first True; rows without one are masked.
    has_post_alarm = alarm_post.any(axis=1)
    first_idx = np.argmax(alarm_post, axis=1)
    first_alarm = np.where(faulty & has_post_alarm, first_idx - f, nan)

    # Permanent decision = the final alarm-on run ending at t_hor. Its start is one past the
    # last alarm-off step of the zone (argmax on the reversed row finds that last step), and
    # it is clipped to t_from so an alarm raised before the onset and held gives t_dt = 0.
    off = ~alarm
    last_off = np.where(off.any(axis=1), n_zone - 1 - np.argmax(off[:, ::-1], axis=1), -1)
    run_start = np.maximum(last_off + 1, f)
    detected = faulty & alarm[:, -1]
    t_dt = np.where(detected, run_start - f, nan)

    out: dict[str, np.ndarray] = {
        "fault_class": fc,
        "onset_step": onset,
        "r_fd": r_fd.astype(np.float64),
        "r_td": r_td.astype(np.float64),
        "t_dt": t_dt.astype(np.float64),
        "detected": detected.astype(bool),
        "first_alarm": first_alarm.astype(np.float64),
        "isolation_accuracy": isolation_accuracy.astype(np.float64),
        "r_ti": r_ti.astype(np.float64),
    }
    if single:
        out = {key: np.squeeze(value, axis=0) for key, value in out.items()}
    return out


def _safe_ratio(num: NDArray[Any], den: NDArray[Any]) -> NDArray[np.float64]:
    """``num / den`` elementwise, NaN where ``den == 0`` (without a runtime warning)."""
    out = np.full(np.shape(num), np.nan)
    np.divide(num, den, out=out, where=den > 0)
    return out


def _coerce_indices(indices: Mapping[str, ArrayLike], where: str) -> dict[str, np.ndarray]:
    """Check the keys of an index dict and return 1-D arrays with the canonical dtypes."""
    missing = [k for k in INDEX_KEYS if k not in indices]
    if missing:
        raise ValueError(
            f"{where} is missing key(s) {missing}; expected the output of episode_indices "
            f"with keys {list(INDEX_KEYS)}"
        )
    out: dict[str, np.ndarray] = {}
    for key in INDEX_KEYS:
        arr = np.atleast_1d(np.asarray(indices[key]))
        if arr.ndim != 1:
            raise ValueError(f"{where}[{key!r}] must be 1-D (or 0-d), got shape {arr.shape}")
        if key in ("fault_class", "onset_step"):
            out[key] = as_int_array(arr, f"{where}[{key!r}]")
        elif key == "detected":
            out[key] = arr.astype(bool)
        else:
            out[key] = arr.astype(np.float64)
    lengths = {key: len(arr) for key, arr in out.items()}
    if len(set(lengths.values())) > 1:
        raise ValueError(f"{where} arrays must all have the same length, got {lengths}")
    return out


def concat_indices(parts: Sequence[Mapping[str, ArrayLike]]) -> dict[str, np.ndarray]:
    """Concatenate several :func:`episode_indices` outputs along the episode axis.

    Single-episode (0-d) outputs are accepted. An empty sequence gives empty arrays with the
    canonical dtypes.
    """
    coerced = [_coerce_indices(p, f"parts[{i}]") for i, p in enumerate(parts)]
    out: dict[str, np.ndarray] = {}
    for key in INDEX_KEYS:
        if coerced:
            out[key] = np.concatenate([p[key] for p in coerced])
        elif key in ("fault_class", "onset_step"):
            out[key] = np.zeros(0, dtype=np.int64)
        elif key == "detected":
            out[key] = np.zeros(0, dtype=bool)
        else:
            out[key] = np.zeros(0, dtype=np.float64)
    return out
