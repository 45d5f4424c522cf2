"""Tests for fdi_gym.metrics on hand-computed decision traces: patan2007 §5.4 (Fig. 4) indices
and their per-class and macro summaries in the metric registry."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fdi_gym import metrics
from fdi_gym.metrics import (
    METRICS,
    BenchmarkZone,
    Decisions,
    concat_indices,
    episode_indices,
    episode_values,
    summarise,
    summarise_values,
)

NAN = float("nan")


def trace(n_steps: int, alarms: dict[int, int] | list[int], cls: int = 1) -> np.ndarray:
    """1-D action trace of length n_steps; ``alarms`` maps step -> class (a list uses cls)."""
    a = np.zeros(n_steps, dtype=np.int64)
    items = alarms.items() if isinstance(alarms, dict) else ((s, cls) for s in alarms)
    for step, k in items:
        a[step] = k
    return a


def assert_indices(got: dict[str, np.ndarray], **expected: float | bool | int) -> None:
    """Exact comparison of scalar indices, NaN matching NaN."""
    for key, want in expected.items():
        value = got[key].item()
        if isinstance(want, float) and math.isnan(want):
            assert math.isnan(value), f"{key}: expected NaN, got {value}"
        else:
            assert value == want, f"{key}: expected {want}, got {value}"


# ---------------------------------------------------------------------------------------------
# Per-episode indices on hand-computed traces
# ---------------------------------------------------------------------------------------------


def test_fig4_flapping_alarm() -> None:
    # Zone [0, 19], onset t_from = 10, true class 2.
    # step:   0 1 2 3 4 5 6 7 8 9 | 10 11 12 13 14 15 16 17 18 19
    # alarm:  . . . . X . . . . . |  .  X  X  .  X  X  .  X  X  X
    # Pre-fault [0, 10): one alarm (step 4) out of 10 steps      -> r_fd = 1/10.
    # Post-fault [10, 19]: 2 + 2 + 3 = 7 alarms out of 10 steps  -> r_td = 7/10.
    # Last alarm-off step in [10, 19] is 16, so the permanent decision starts at 17
    #                                                             -> t_dt = 17 - 10 = 7.
    # First alarm after the onset is at 11                        -> first_alarm = 1.
    # Isolation: step 11 says class 1 (wrong), the other 6 post-onset alarms say class 2:
    #   isolation_accuracy = 6/10, r_ti = 6/7.
    alarms = {4: 2, 11: 1, 12: 2, 14: 2, 15: 2, 17: 2, 18: 2, 19: 2}
    got = episode_indices(trace(20, alarms), 2, 10, BenchmarkZone(0, 19))
    assert_indices(
        got,
        fault_class=2,
        onset_step=10,
        r_fd=1 / 10,
        r_td=(2 + 2 + 3) / 10,
        t_dt=7.0,
        detected=True,
        first_alarm=1.0,
        isolation_accuracy=6 / 10,
        r_ti=6 / 7,
    )


def test_alarm_only_at_last_step() -> None:
    # Zone [2, 14] of a 16-step episode, onset 6; only a[14] = a[t_hor] is on.
    # Post-fault zone [6, 14] has 9 steps, one alarm -> r_td = 1/9; t_dt = 14 - 6 = 8.
    t_on, t_hor, t_from = 2, 14, 6
    got = episode_indices(trace(16, [t_hor]), 1, t_from, BenchmarkZone(t_on, t_hor))
    assert_indices(
        got,
        r_fd=0.0,
        r_td=1 / (t_hor - t_from + 1),
        t_dt=float(t_hor - t_from),
        detected=True,
        first_alarm=float(t_hor - t_from),
        isolation_accuracy=1 / 9,
        r_ti=1.0,
    )


def test_onset_at_zone_start_has_undefined_false_detection_rate() -> None:
    # Zone [3, 12], onset 3 = t_on -> empty pre-fault zone -> r_fd NaN.
    # Alarm (class 1) on from step 5 on: post zone [3, 12] has 10 steps, 8 alarms.
    # The alarm at step 1 is outside the zone and must be ignored.
    got = episode_indices(trace(13, [1, *range(5, 13)]), 1, 3, BenchmarkZone(3, 12))
    assert_indices(
        got,
        r_fd=NAN,
        r_td=8 / 10,
        t_dt=2.0,
        detected=True,
        first_alarm=2.0,
        isolation_accuracy=8 / 10,
        r_ti=1.0,
    )


def test_alarm_raised_before_onset_and_held() -> None:
    # Zone [0, 9], onset 5; alarm on from step 3 to the end.
    # Pre-fault [0, 5): steps 3, 4 on -> r_fd = 2/5. Post [5, 9] all on -> r_td = 1, t_dt = 0.
    got = episode_indices(trace(10, range(3, 10)), 1, 5, BenchmarkZone(0, 9))
    assert_indices(
        got,
        r_fd=2 / 5,
        r_td=1.0,
        t_dt=0.0,
        detected=True,
        first_alarm=0.0,
        isolation_accuracy=1.0,
        r_ti=1.0,
    )


def test_alarm_on_everywhere_but_off_at_horizon_is_undetected() -> None:
    # Zone [0, 9], onset 4; alarm on at 4..8 but off at t_hor = 9 -> undetected.
    got = episode_indices(trace(10, range(4, 9)), 1, 4, BenchmarkZone(0, 9))
    assert_indices(
        got,
        r_fd=0.0,
        r_td=5 / 6,
        t_dt=NAN,
        detected=False,
        first_alarm=0.0,
        isolation_accuracy=5 / 6,
        r_ti=1.0,
    )


def test_onset_at_horizon() -> None:
    # Zone [0, 9], onset 9 = t_hor, alarm at 9 only -> single-step post zone, all perfect.
    got = episode_indices(trace(10, [9]), 1, 9, BenchmarkZone(0, 9))
    assert_indices(got, r_fd=0.0, r_td=1.0, t_dt=0.0, detected=True, first_alarm=0.0)


def test_nominal_episode() -> None:
    # Fault-free episode, zone [2, 11]: alarms at 2 and 7 inside, at 0 and 12 outside.
    # r_fd over the whole zone = 2/10; every other index undefined.
    got = episode_indices(trace(14, {0: 3, 2: 1, 7: 2, 12: 1}), 0, -1, BenchmarkZone(2, 11))
    assert_indices(
        got,
        fault_class=0,
        onset_step=-1,
        r_fd=2 / 10,
        r_td=NAN,
        t_dt=NAN,
        detected=False,
        first_alarm=NAN,
        isolation_accuracy=NAN,
        r_ti=NAN,
    )


def test_nominal_onset_is_ignored() -> None:
    a = trace(10, [3])
    zone = BenchmarkZone(0, 9)
    ref = episode_indices(a, 0, -1, zone)
    for onset in (0, 5, 9, 100, -7):
        got = episode_indices(a, 0, onset, zone)
        for key in metrics.FLOAT_INDEX_KEYS:
            np.testing.assert_array_equal(got[key], ref[key])


def test_decisions_outside_zone_are_ignored() -> None:
    zone = BenchmarkZone(3, 12)
    clean = trace(16, [6, 8, 9, 10, 11, 12])
    noisy = clean.copy()
    noisy[:3] = [1, 2, 3]  # before t_on
    noisy[13:] = [0, 4, 4]  # after t_hor
    ref = episode_indices(clean, 1, 7, zone)
    got = episode_indices(noisy, 1, 7, zone)
    for key in metrics.INDEX_KEYS:
        np.testing.assert_array_equal(got[key], ref[key])
    # Pre [3, 7): step 6 -> 1/4; post [7, 12]: 8..12 on -> 5/6, t_dt = 1, first_alarm = 1.
    assert_indices(got, r_fd=1 / 4, r_td=5 / 6, t_dt=1.0, first_alarm=1.0)

    # An alarm only after t_hor does not count as a detection.
    late = episode_indices(trace(16, [13, 14, 15]), 1, 7, zone)
    assert_indices(late, r_td=0.0, t_dt=NAN, detected=False, first_alarm=NAN, r_ti=NAN)


def test_wrong_class_alarms_detect_but_do_not_isolate() -> None:
    zone = BenchmarkZone(0, 9)
    # True class 2, detector says class 3 from the onset (5) on.
    wrong = episode_indices(trace(10, dict.fromkeys(range(5, 10), 3)), 2, 5, zone)
    assert_indices(
        wrong,
        r_fd=0.0,
        r_td=1.0,
        t_dt=0.0,
        detected=True,
        first_alarm=0.0,
        isolation_accuracy=0.0,
        r_ti=0.0,
    )
    # Mixed: post zone [5, 9] = 3, 2, 0, 2, 2 -> 4 alarms, 3 of them class 2.
    mixed = episode_indices(trace(10, {5: 3, 6: 2, 8: 2, 9: 2}), 2, 5, zone)
    assert_indices(
        mixed,
        r_td=4 / 5,
        t_dt=3.0,
        first_alarm=0.0,
        isolation_accuracy=3 / 5,
        r_ti=3 / 4,
    )
    # No alarm at all after the onset: r_ti undefined, isolation accuracy 0.
    silent = episode_indices(trace(10, []), 2, 5, zone)
    assert_indices(silent, r_td=0.0, isolation_accuracy=0.0, r_ti=NAN, detected=False)


# ---------------------------------------------------------------------------------------------
# Shapes, dtypes, vectorisation
# ---------------------------------------------------------------------------------------------


def test_single_episode_returns_0d_arrays_with_dtypes() -> None:
    got = episode_indices(trace(10, [7, 8, 9]), 1, 5, BenchmarkZone(0, 9))
    assert set(got) == set(metrics.INDEX_KEYS)
    for key, value in got.items():
        assert isinstance(value, np.ndarray), key
        assert value.shape == (), key
    assert got["detected"].dtype == np.bool_
    assert got["fault_class"].dtype.kind == "i"
    assert got["onset_step"].dtype.kind == "i"
    for key in metrics.FLOAT_INDEX_KEYS:
        assert got[key].dtype == np.float64, key


def test_vectorized_equals_per_episode() -> None:
    rng = np.random.default_rng(1234)
    n_episodes, n_steps = 200, 30
    zone = BenchmarkZone(4, 25)
    # Sticky random decisions so long runs (detections) and flapping both occur.
    raw = rng.integers(0, 4, size=(n_episodes, n_steps))
    hold = rng.random((n_episodes, n_steps)) < 0.7
    actions = raw.copy()
    for k in range(1, n_steps):
        actions[:, k] = np.where(hold[:, k], actions[:, k - 1], raw[:, k])
    fault_class = rng.integers(0, 4, size=n_episodes)
    onset = np.where(fault_class > 0, rng.integers(zone.t_on, zone.t_hor + 1, size=n_episodes), -1)

    batch = episode_indices(actions, fault_class, onset, zone)
    singles = [
        episode_indices(actions[e], int(fault_class[e]), int(onset[e]), zone)
        for e in range(n_episodes)
    ]
    joined = concat_indices(singles)
    for key in metrics.INDEX_KEYS:
        assert batch[key].shape == (n_episodes,)
        np.testing.assert_array_equal(batch[key], joined[key], err_msg=key)
        assert batch[key].dtype == joined[key].dtype, key
    # The random traces must actually exercise both detected and undetected cases.
    assert 0 < batch["detected"].sum() < (fault_class > 0).sum()


def test_integral_float_actions_accepted() -> None:
    a = trace(10, [6, 7, 8, 9])
    zone = BenchmarkZone(0, 9)
    ref = episode_indices(a, 1, 5, zone)
    got = episode_indices(a.astype(float), 1.0, 5.0, zone)
    for key in metrics.INDEX_KEYS:
        np.testing.assert_array_equal(got[key], ref[key])


# ---------------------------------------------------------------------------------------------
# Input validation
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("t_on", "t_hor", "match"),
    [
        (-1, 5, r"0 <= t_on <= t_hor.*t_on=-1, t_hor=5"),
        (6, 5, r"0 <= t_on <= t_hor.*t_on=6, t_hor=5"),
        (0.5, 5, r"must be integers"),
        (True, 5, r"must be integers"),
    ],
)
def test_benchmark_zone_validation(t_on: object, t_hor: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        BenchmarkZone(t_on, t_hor)  # type: ignore[arg-type]


def test_benchmark_zone_normalises_numpy_ints() -> None:
    zone = BenchmarkZone(np.int64(2), np.int32(7))  # type: ignore[arg-type]
    assert type(zone.t_on) is int
    assert type(zone.t_hor) is int
    assert zone == BenchmarkZone(2, 7)
    assert zone.length == 6


ZONE = BenchmarkZone(0, 9)
GOOD = np.zeros((2, 10), dtype=np.int64)


@pytest.mark.parametrize(
    ("actions", "fault_class", "onset", "zone", "match"),
    [
        (GOOD + 0.5, [1, 0], [3, -1], ZONE, r"actions must contain integers.*0\.5"),
        (GOOD.astype(bool), [1, 0], [3, -1], ZONE, r"actions must contain integers.*bool"),
        (np.array([["a"] * 10] * 2), [1, 0], [3, -1], ZONE, r"actions must contain integers"),
        (GOOD - 1, [1, 0], [3, -1], ZONE, r"actions must be >= 0.*-1 at episode 0, step 0"),
        (np.zeros((2, 10, 1), int), [1, 0], [3, -1], ZONE, r"1-D .* or 2-D .* got 3-D"),
        (np.zeros((2, 0), int), [1, 0], [3, -1], BenchmarkZone(0, 0), r"at least one step"),
        (GOOD, [1, 0, 0], [3, -1], ZONE, r"fault_class must have shape \(n_episodes,\) = \(2,\)"),
        (GOOD, [1, 0], [3], ZONE, r"onset_step must have shape \(n_episodes,\) = \(2,\)"),
        (GOOD, [1, -2], [3, -1], ZONE, r"fault_class must be >= 0.*-2 for episode 1"),
        (GOOD, [1, 0], [3.5, -1], ZONE, r"onset_step must contain integers"),
        (GOOD, [1, 0], [3, -1], BenchmarkZone(0, 10), r"t_hor must be <= n_steps - 1 = 9"),
        (GOOD, [0, 2], [-1, 10], ZONE, r"episode 1 \(fault_class 2\).*0 <= onset_step <= 9"),
        (GOOD, [1, 0], [-1, -1], ZONE, r"episode 0 .*onset_step -1 outside"),
        (GOOD, [1, 1], [2, 3], BenchmarkZone(3, 9), r"episode 0 .*3 <= onset_step <= 9"),
        (GOOD[0], [1], 3, ZONE, r"fault_class must be a scalar when actions is 1-D"),
        (GOOD[0], 1, [3], ZONE, r"onset_step must be a scalar when actions is 1-D"),
    ],
)
def test_bad_input_raises(
    actions: object, fault_class: object, onset: object, zone: BenchmarkZone, match: str
) -> None:
    with pytest.raises(ValueError, match=match):
        episode_indices(actions, fault_class, onset, zone)  # type: ignore[arg-type]


def test_ragged_actions_raise_value_error() -> None:
    with pytest.raises(ValueError, match=r"actions must be a rectangular array"):
        episode_indices([[0, 1, 0], [0, 1]], [0, 0], [-1, -1], BenchmarkZone(0, 1))


def test_zone_must_be_benchmark_zone() -> None:
    with pytest.raises(TypeError, match=r"zone must be a BenchmarkZone"):
        episode_indices(GOOD, [0, 0], [-1, -1], (0, 9))  # type: ignore[arg-type]


def test_concat_validates_keys() -> None:
    good = episode_indices(GOOD, [0, 0], [-1, -1], ZONE)
    broken = {k: v for k, v in good.items() if k != "r_ti"}
    with pytest.raises(ValueError, match=r"parts\[1\] is missing key\(s\) \['r_ti'\]"):
        concat_indices([good, broken])
    uneven = dict(good, r_td=np.zeros(3))
    with pytest.raises(ValueError, match=r"same length"):
        concat_indices([uneven])


def test_summarise_validates_values() -> None:
    values = episode_values(Decisions(GOOD, np.array([1, 0]), np.array([3, -1]), ZONE, 5))
    with pytest.raises(ValueError, match=r"values\['r_td'\] has shape \(3,\), expected \(2,\)"):
        summarise_values(dict(values, r_td=np.zeros(3)), [1, 0])


# ---------------------------------------------------------------------------------------------
# The patan2007 summaries (metric registry) and the trivial detectors
# ---------------------------------------------------------------------------------------------

# A small benchmark: 12 steps, zone [1, 10], three faulty episodes and two nominal ones.
N_STEPS = 12
AGG_ZONE = BenchmarkZone(1, 10)
CLASSES = np.array([1, 2, 1, 0, 0])
ONSETS = np.array([4, 6, 8, -1, -1])
#: A window as long as the zone: the windowed credit then covers the whole post-onset zone.
WINDOW = 10


def summary_of(
    actions: np.ndarray, classes=CLASSES, onsets=ONSETS, zone=AGG_ZONE, window: int = WINDOW
) -> dict:
    return summarise(
        Decisions(np.asarray(actions), np.asarray(classes), np.asarray(onsets), zone, window)
    )


def perfect_actions() -> np.ndarray:
    """Silent before the onset, the true class from the onset on; silent on nominal runs."""
    steps = np.arange(N_STEPS)[np.newaxis, :]
    return np.where((CLASSES[:, None] > 0) & (steps >= ONSETS[:, None]), CLASSES[:, None], 0)


def test_always_alarm_detector() -> None:
    actions = np.ones((len(CLASSES), N_STEPS), dtype=np.int64)
    idx = episode_indices(actions, CLASSES, ONSETS, AGG_ZONE)
    np.testing.assert_array_equal(idx["r_fd"], [1.0] * 5)
    np.testing.assert_array_equal(idx["r_td"], [1.0, 1.0, 1.0, NAN, NAN])
    np.testing.assert_array_equal(idx["t_dt"], [0.0, 0.0, 0.0, NAN, NAN])
    np.testing.assert_array_equal(idx["detected"], [True, True, True, False, False])
    np.testing.assert_array_equal(idx["isolation_accuracy"], [1.0, 0.0, 1.0, NAN, NAN])
    np.testing.assert_array_equal(idx["r_ti"], [1.0, 0.0, 1.0, NAN, NAN])

    agg = summary_of(actions)
    assert agg["n_episodes"] == 5
    assert list(agg["per_class"]) == ["0", "1", "2"]
    nominal = agg["per_class"]["0"]
    assert nominal["n_episodes"] == 2 and nominal["r_fd"] == 1.0
    for key in (
        "r_td",
        "detected_share",
        "t_dt_median",
        "first_alarm_median",
        "isolation_accuracy",
        "r_ti",
        "isolation_credit",
        "detection_credit",
    ):
        assert nominal[key] is None, key
    assert nominal["isolation_score"] == -1.0  # the class's term: -mean F0
    assert nominal["fault_free_alarm_share"] == 1.0
    assert agg["per_class"]["2"]["isolation_accuracy"] == 0.0
    macro = agg["macro"]
    assert macro["r_fd"] == 1.0
    assert macro["r_td"] == 1.0
    assert macro["detected_share"] == 1.0
    assert macro["t_dt_median"] == 0.0
    assert macro["isolation_accuracy"] == 0.5
    # Detection: credit 1 - F 1 in every class, minus F0 = 1. Isolation: class 1 earns
    # 1 - 1 = 0, class 2 0 - 1 = -1, mean -0.5, minus F0 = 1.
    assert macro["detection_score"] == -1.0
    assert macro["isolation_score"] == -1.5
    # One alarm raised per fault-free episode, over a zone of 10 steps.
    assert macro["false_alarms_per_1000_steps"] == 100.0


def test_never_alarm_detector() -> None:
    actions = np.zeros((len(CLASSES), N_STEPS), dtype=np.int64)
    idx = episode_indices(actions, CLASSES, ONSETS, AGG_ZONE)
    np.testing.assert_array_equal(idx["r_fd"], [0.0] * 5)
    np.testing.assert_array_equal(idx["r_td"], [0.0, 0.0, 0.0, NAN, NAN])
    np.testing.assert_array_equal(idx["detected"], [False] * 5)
    np.testing.assert_array_equal(idx["r_ti"], [NAN] * 5)

    macro = summary_of(actions)["macro"]
    assert macro["detection_score"] == 0.0
    assert macro["isolation_score"] == 0.0
    assert macro["r_fd"] == 0.0
    assert macro["detected_share"] == 0.0
    assert macro["t_dt_median"] is None
    assert macro["first_alarm_median"] is None
    assert macro["r_ti"] is None
    assert macro["fault_free_alarm_share"] == 0.0
    assert macro["false_alarms_per_1000_steps"] == 0.0


def test_perfect_detector() -> None:
    agg = summary_of(perfect_actions())
    macro = agg["macro"]
    assert macro["detection_score"] == 1.0
    assert macro["isolation_score"] == 1.0
    assert macro["r_fd"] == 0.0
    assert macro["r_td"] == 1.0
    assert macro["t_dt_median"] == 0.0
    assert macro["r_ti"] == 1.0
    assert agg["per_class"]["1"]["n_episodes"] == 2


def test_perfect_detector_with_empty_pre_fault_zone_scores_one() -> None:
    # Every onset at t_on: all r_fd are NaN, which the score treats as F = 0.
    steps = np.arange(10)
    actions = np.stack([np.where(steps >= 2, 1, 0), np.where(steps >= 2, 2, 0)])
    agg = summary_of(actions, [1, 2], [2, 2], BenchmarkZone(2, 9), window=8)
    assert agg["per_class"]["1"]["r_fd"] is None
    assert agg["macro"]["r_fd"] is None
    assert agg["macro"]["detection_score"] == 1.0
    assert agg["macro"]["isolation_score"] == 1.0


def test_summary_hand_computed() -> None:
    zone = BenchmarkZone(0, 9)
    actions = np.stack(
        [
            # Class 1, onset 5, alarms from 7 on -> r_fd 0, r_td 3/5, t_dt 2, first 2.
            trace(10, [7, 8, 9]),
            # Class 1, onset 2, alarm at 0 and 3, 4 only -> r_fd 1/2, r_td 2/8, undetected,
            # first 1, isolation 2/8, r_ti 1.
            trace(10, [0, 3, 4]),
            # Class 1, onset 0, alarm from 4 with class 3 -> r_fd NaN, r_td 6/10, t_dt 4,
            # first 4, isolation 0, r_ti 0.
            trace(10, dict.fromkeys(range(4, 10), 3)),
            # Class 3, onset 8, alarm class 3 from 6 on -> r_fd 2/8, r_td 1, t_dt 0, first 0.
            trace(10, dict.fromkeys(range(6, 10), 3)),
            # Nominal with 3 alarms -> r_fd 3/10.
            trace(10, [1, 2, 3]),
        ]
    )
    # Window 4: credit over [t0, min(t0 + 4, 10)).
    agg = summary_of(actions, [1, 1, 1, 3, 0], [5, 2, 0, 8, -1], zone, window=4)
    assert agg["n_episodes"] == 5
    c1 = agg["per_class"]["1"]
    assert c1["n_episodes"] == 3
    assert c1["r_td"] == pytest.approx((3 / 5 + 2 / 8 + 6 / 10) / 3)
    assert c1["r_fd"] == pytest.approx((0 + 1 / 2) / 2)
    assert c1["detected_share"] == pytest.approx(2 / 3)
    assert c1["t_dt_median"] == 3.0  # median of {2, 4}
    assert c1["first_alarm_median"] == 2.0  # median of {2, 1, 4}
    assert c1["isolation_accuracy"] == pytest.approx((3 / 5 + 2 / 8 + 0) / 3)
    assert c1["r_ti"] == pytest.approx((1 + 1 + 0) / 3)
    # Windows [5, 9), [2, 6), [0, 4): right class on 2, 2 and 0 of 4 steps. F: 0; one alarm
    # step in a pre-fault zone of 2 steps (1 / min(W, 2)) plus one raised alarm (rho = 0.1),
    # 0.6; 0 (no pre-fault zone).
    assert c1["isolation_credit"] == pytest.approx((2 / 4 + 2 / 4 + 0) / 3)
    assert c1["isolation_score"] == pytest.approx((2 / 4 + (2 / 4 - 0.6) + 0) / 3)
    c3 = agg["per_class"]["3"]
    assert {
        k: c3[k]
        for k in (
            "n_episodes",
            "r_td",
            "r_fd",
            "detected_share",
            "t_dt_median",
            "first_alarm_median",
            "isolation_accuracy",
            "r_ti",
        )
    } == {
        "n_episodes": 1,
        "r_td": 1.0,
        "r_fd": 2 / 8,
        "detected_share": 1.0,
        "t_dt_median": 0.0,
        "first_alarm_median": 0.0,
        "isolation_accuracy": 1.0,
        "r_ti": 1.0,
    }
    # Window [8, 10) clipped to the zone: 2 steps, both right.
    assert c3["isolation_credit"] == 1.0
    assert agg["per_class"]["0"]["r_fd"] == pytest.approx(3 / 10)

    macro = agg["macro"]
    assert macro["r_td"] == pytest.approx((c1["r_td"] + 1.0) / 2)
    assert macro["t_dt_median"] == pytest.approx((3.0 + 0.0) / 2)
    # All defined r_fd values: 0, 1/2, 2/8, 3/10 (the NaN one skipped).
    assert macro["r_fd"] == pytest.approx((0 + 1 / 2 + 2 / 8 + 3 / 10) / 4)
    # Class 3: I = 1, F = 2 alarm steps / min(W, 8) + one raised = 0.6; fault-free: F0 = 3 /
    # 10 + one raised = 0.4.
    assert macro["isolation_score"] == pytest.approx(
        (c1["isolation_score"] + (1.0 - 0.6)) / 2 - 0.4
    )
    assert macro["false_alarms_per_1000_steps"] == pytest.approx(100.0)  # one raised in 10


def test_summary_is_json_serialisable() -> None:
    actions = np.concatenate(
        [
            np.ones((len(CLASSES), N_STEPS), int),
            np.zeros((len(CLASSES), N_STEPS), int),
            trace(12, [3])[None],
        ]
    )
    agg = summary_of(actions, np.r_[CLASSES, CLASSES, 0], np.r_[ONSETS, ONSETS, -1])
    text = json.dumps(agg, allow_nan=False)  # raises if any NaN/inf slipped through
    assert json.loads(text) == agg
    assert agg["n_episodes"] == 11

    def walk(obj: object) -> None:
        if isinstance(obj, dict):
            for key, value in obj.items():
                assert isinstance(key, str)
                walk(value)
        else:
            assert obj is None or type(obj) in (int, float), repr(obj)

    walk(agg)


def test_summary_nominal_only_and_empty() -> None:
    agg = summary_of(np.zeros((2, 5), int), [0, 0], [-1, -1], BenchmarkZone(0, 4))
    assert list(agg["per_class"]) == ["0"]
    assert agg["macro"]["r_fd"] == 0.0
    assert agg["macro"]["detection_score"] is None
    assert agg["macro"]["isolation_score"] is None

    empty = summarise_values({m.record_key: [] for m in METRICS}, [])
    assert empty == {
        "per_class": {},
        "macro": dict.fromkeys(m.name for m in METRICS),
        "n_episodes": 0,
    }
    json.dumps(empty, allow_nan=False)
