"""The ranking score's promises (fdi_gym.metrics.score), each on the official splits' real class,
onset and magnitude draws (the dev split and the public test split: the secret test split is
drawn from the same distribution), computed directly on decision arrays with the scorer."""

from __future__ import annotations

import dataclasses
from functools import cache

import gymnasium as gym
import numpy as np
import pytest

import fdi_gym
from fdi_gym.benchmark.splits import plan_split
from fdi_gym.metrics import BenchmarkZone, Decisions, blind_policy_bound, step_rewards, summarise
from fdi_gym.metrics.score import (
    check_detection_window,
    episode_terms,
    score_from_terms,
    step_reward,
)

ENVS = list(fdi_gym.SPECS)
SPLITS = ("dev", "test")


@dataclasses.dataclass(frozen=True)
class Split:
    env_id: str
    fault_class: np.ndarray
    onset: np.ndarray
    zone: BenchmarkZone
    window: int
    steps: int
    n_classes: int

    def score(self, actions: np.ndarray, metric: str = "isolation_score") -> float:
        return summarise(Decisions(actions, self.fault_class, self.onset, self.zone,
                                   self.window))["macro"][metric]

    def blind(self, decisions: np.ndarray) -> np.ndarray:
        """The same decision sequence in every episode."""
        return np.broadcast_to(decisions, (len(self.fault_class), self.steps))

    def perfect(self) -> np.ndarray:
        k = np.arange(self.steps)[None, :]
        faulty = self.fault_class[:, None] >= 1
        return np.where(faulty & (k >= self.onset[:, None]), self.fault_class[:, None], 0)


@cache
def official(env_id: str, split: str) -> Split:
    env = gym.make(env_id).unwrapped
    plan = plan_split(env_id, env.catalogue, split, public_test=True)
    assert plan.official
    return Split(env_id, np.array([e.scenario.fault_class for e in plan.episodes]),
                 np.array([e.scenario.onset_step for e in plan.episodes]), env.benchmark_zone,
                 type(env).detection_window_steps, fdi_gym.SPECS[env_id].episode_steps,
                 env.catalogue.n_classes)


CASES = [(e, s) for e in ENVS for s in SPLITS]


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_perfect_scores_one_and_never_alarm_zero(env_id: str, split: str) -> None:
    s = official(env_id, split)
    assert s.score(s.perfect()) == 1.0
    assert s.score(s.perfect(), "detection_score") == 1.0
    never = np.zeros((len(s.fault_class), s.steps), dtype=np.int64)
    assert s.score(never) == 0.0
    assert s.score(never, "detection_score") == 0.0


@pytest.mark.parametrize("env_id", ENVS)
def test_every_detection_window_fits_in_the_zone(env_id: str) -> None:
    env = gym.make(env_id).unwrapped
    window = type(env).detection_window_steps
    check_detection_window(env.catalogue.onset_range, env.benchmark_zone, window, env_id)
    last = env.catalogue.onset_range[1]
    assert last + window - 1 <= env.benchmark_zone.t_hor
    too_long = env.benchmark_zone.t_hor - last + 2
    with pytest.raises(ValueError, match=rf"{last} \+ {too_long} - 1 = .* <= t_hor"):
        check_detection_window(env.catalogue.onset_range, env.benchmark_zone, too_long, env_id)


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_no_observation_ignoring_policy_scores_above_zero(env_id: str, split: str) -> None:
    """Exact, for every decision sequence used in every episode: the best one, chosen knowing
    every onset, is silence."""
    s = official(env_id, split)
    bound = blind_policy_bound(s.fault_class, s.onset, s.zone, s.window)
    assert bound.isolation_score == 0.0
    assert not bound.isolation_decisions.any()


def _grid(s: Split, every: int) -> list[int]:
    return [*range(0, s.zone.t_hor + 1, every), 3001, s.zone.t_hor]


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_fixed_class_from_a_fixed_step_scores_below_zero(env_id: str, split: str) -> None:
    """Every class c from step T on, through the scorer, for a grid of T covering the zone
    (every 250 steps on dev, every 1000 on the larger test split; 3001 is the issue's
    "class 1 from step 3001"). Every T at once: the exact bound above."""
    s = official(env_id, split)
    step = np.arange(s.steps)
    grid = _grid(s, 250 if split == "dev" else 1000)
    for c in range(1, s.n_classes + 1):
        scores = [s.score(s.blind(np.where(step >= t, c, 0))) for t in grid]
        assert max(scores) < 0.0, (c, grid[int(np.argmax(scores))], max(scores))


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_always_alarm_after_t_scores_below_zero(env_id: str, split: str) -> None:
    """The always-alarm reference's class (1) from step T on, T every 50 steps (dev) or 250
    (test) through the scorer; and its suffix structure: the score is linear in the per-step
    decisions, so score(T) - score(T') is the score of alarming over [T, T') alone."""
    s = official(env_id, split)
    step = np.arange(s.steps)
    grid = _grid(s, 50 if split == "dev" else 250)
    scores = [s.score(s.blind(np.where(step >= t, 1, 0))) for t in grid]
    assert max(scores) < 0.0
    t1, t2 = 2000, 3001
    burst = s.score(s.blind(np.where((step >= t1) & (step < t2), 1, 0)))
    assert burst == pytest.approx(scores[grid.index(t1)] - scores[grid.index(t2)], abs=1e-12)


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_random_policies_score_below_zero(env_id: str, split: str) -> None:
    """Seeded random decisions, independent per episode and step (alarm share p, uniform
    class), and random held alarms (a random class from a random step, per episode)."""
    s = official(env_id, split)
    n = len(s.fault_class)
    step = np.arange(s.steps)[None, :]
    for seed in range(3):
        rng = np.random.default_rng(seed)
        for p in (0.001, 0.05, 0.5, 1.0):
            alarm = rng.random((n, s.steps)) < p
            classes = rng.integers(1, s.n_classes + 1, size=(n, s.steps))
            assert s.score(np.where(alarm, classes, 0)) < 0.0, (seed, p)
        start = rng.integers(0, s.steps, size=n)[:, None]
        held = np.where(step >= start, rng.integers(1, s.n_classes + 1, size=n)[:, None], 0)
        assert s.score(held) < 0.0, seed


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_false_alarms_in_fault_free_episodes_strictly_lower_the_score(env_id: str,
                                                                      split: str) -> None:
    s = official(env_id, split)
    nominal = np.flatnonzero(s.fault_class == 0)
    rng = np.random.default_rng(7)
    for actions in (s.perfect(), np.zeros((len(s.fault_class), s.steps), np.int64)):
        before = s.score(actions)
        for added in (1, 10, 1000):
            worse = actions.copy()
            row = nominal[rng.integers(nominal.size)]
            steps = rng.choice(np.arange(s.zone.t_on, s.zone.t_hor + 1), added, replace=False)
            worse[row, steps] = rng.integers(1, s.n_classes + 1, size=added)
            after = s.score(worse)
            assert after < before, (added, before, after)
            # Exactly the F0 charge: added alarm steps / zone length / fault-free episodes.
            assert before - after == pytest.approx(added / s.zone.length / nominal.size)
            assert s.score(worse, "detection_score") < s.score(actions, "detection_score")


@pytest.mark.parametrize("env_id", ENVS)
def test_credit_is_discounted_linearly_with_delay_and_ends_with_the_window(env_id: str) -> None:
    s = official(env_id, "dev")
    w, zone = s.window, s.zone
    onset = 1000
    for delay in (0, 1, w // 2, w - 1, w, 2 * w):
        actions = np.where(np.arange(s.steps) >= onset + delay, 3, 0)
        terms = episode_terms(actions, 3, onset, zone, w)
        assert terms["isolation_credit"] == pytest.approx(max(w - delay, 0) / w)
    # A late blanket alarm after the window earns nothing, however long it is held.
    late = np.where(np.arange(s.steps) >= onset + w, 3, 0)
    assert episode_terms(late, 3, onset, zone, w)["isolation_term"] == 0.0


@pytest.mark.parametrize(("env_id", "split"), CASES)
def test_the_detection_variant_is_not_protected(env_id: str, split: str) -> None:
    """What the score module documents: one blind alarm earns detection credit in every class
    at once, so an observation-ignoring policy scores above 0 on the detection variant (which
    is why it is never ranked); its best sequence is scored exactly by the bound."""
    s = official(env_id, split)
    bound = blind_policy_bound(s.fault_class, s.onset, s.zone, s.window)
    assert 0.05 < bound.detection_score < 0.2
    if (env_id, split) == ("TwoTanks-Fault-v1", "dev"):  # the docstring's example
        step = np.arange(s.steps)
        blind = s.blind(np.where((step >= 2800) & (step < 3800), 1, 0))
        assert s.score(blind, "detection_score") == pytest.approx(0.094, abs=0.005)
        assert s.score(blind) < 0.0


def test_nominal_as_one_more_macro_term_would_be_farmable() -> None:
    """The module docstring's counter-example, in expectation over the two tanks' onset
    distribution: a blind class-1 alarm over [3000, 3250) gains more than it costs if the
    fault-free term had weight 1 / (n + 1), and loses with weight 1."""
    env = gym.make("TwoTanks-Fault-v1").unwrapped
    zone, window, n = env.benchmark_zone, type(env).detection_window_steps, env.catalogue.n_classes
    first, last = env.catalogue.onset_range
    onsets = np.arange(first, last + 1)  # every onset once: the expectation, exactly
    steps = np.arange(5000)
    blind = np.where((steps >= 3000) & (steps < 3250), 1, 0)
    terms = episode_terms(np.broadcast_to(blind, (len(onsets), 5000)), np.ones_like(onsets),
                          onsets, zone, window)
    gain = terms["isolation_term"].mean() / n  # class 1's share of the macro mean
    cost = 250 / zone.length  # F0 of every fault-free episode
    assert gain - cost / (n + 1) == pytest.approx(0.0015, abs=0.0002)
    assert gain - cost < -0.01


# -- the bound itself, against the scorer -----------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_blind_bound_is_reached_and_never_beaten(seed: int) -> None:
    """On small random episode sets (where blind policies CAN gain): the bound's own sequence
    scores exactly the bound, and no random blind sequence scores more."""
    rng = np.random.default_rng(seed)
    zone, window, steps = BenchmarkZone(2, 39), int(rng.integers(3, 15)), 40
    n = int(rng.integers(3, 12))
    fault_class = rng.integers(0, 4, size=n)
    fault_class[0] = 1
    onset = np.where(fault_class > 0, rng.integers(zone.t_on, 30, size=n), -1)
    bound = blind_policy_bound(fault_class, onset, zone, window)

    def blind_score(decisions: np.ndarray, key: str = "isolation_term") -> float:
        terms = episode_terms(np.broadcast_to(decisions, (n, steps)), fault_class, onset, zone,
                              window)
        return float(score_from_terms(terms[key], fault_class))

    assert blind_score(bound.isolation_decisions) == pytest.approx(bound.isolation_score)
    for _ in range(300):
        decisions = np.where(rng.random(steps) < rng.random(), rng.integers(0, 4, steps), 0)
        assert blind_score(decisions) <= bound.isolation_score + 1e-12
        assert blind_score(decisions, "detection_term") <= bound.detection_score + 1e-12
    best_detection = np.zeros(steps, np.int64)
    best_detection[zone.t_on:] = 1
    assert bound.detection_score >= max(blind_score(np.zeros(steps, np.int64)), 0.0)


# -- the reward aligned with the score ---------------------------------------------------------
@pytest.mark.parametrize(("env_id", "p0"), [(e, p) for e in ENVS for p in (0.2, 0.5, 1.0)])
def test_step_rewards_sum_to_w_times_the_score_term(env_id: str, p0: float) -> None:
    s = official(env_id, "dev")
    rng = np.random.default_rng(3)
    n = len(s.fault_class)
    # A mix of behaviours: perfect, late, wrong class, flapping, false alarms.
    actions = s.perfect()
    late = rng.integers(0, 2 * s.window, size=n)[:, None]
    actions = np.where(np.arange(s.steps)[None, :] >= s.onset[:, None] + late, actions, 0)
    noise = rng.random((n, s.steps)) < 0.01
    actions = np.where(noise, rng.integers(0, s.n_classes + 1, size=(n, s.steps)), actions)
    rewards = step_rewards(actions, s.fault_class, s.onset, s.zone, s.window, p0)
    terms = episode_terms(actions, s.fault_class, s.onset, s.zone, s.window)
    faulty = s.fault_class >= 1
    expected = np.where(faulty, terms["isolation_term"],
                        terms["isolation_term"] * (1 - p0) / p0)
    np.testing.assert_allclose(rewards.sum(axis=1), s.window * expected, rtol=1e-12,
                               atol=1e-9)
    # Class-frequency weights: fault-free p0 / n_0, class c (1 - p0) / (n n_c).
    counts = np.bincount(s.fault_class)
    weights = np.where(faulty, (1 - p0) / (s.n_classes * counts[s.fault_class]),
                       p0 / counts[0])
    weighted_return = float(np.sum(weights * rewards.sum(axis=1)))
    assert weighted_return == pytest.approx(
        s.window * (1 - p0) * s.score(actions), abs=1e-9)


def test_step_rewards_values_and_errors() -> None:
    zone = BenchmarkZone(2, 11)
    actions = np.array([[1, 1, 1, 0, 0, 2, 2, 2, 2, 0, 0, 0],
                        [0, 0, 3, 0, 0, 0, 0, 0, 0, 0, 0, 3]])
    rewards = step_rewards(actions, [2, 0], [5, -1], zone, 3, 0.25)
    # Faulty: alarm at 2 in the pre-fault zone [2, 5) costs W / 3 = 1; the window [5, 8) pays 1
    # per right step; step 8 is after the window; steps 0-1 lie outside the zone.
    np.testing.assert_array_equal(rewards[0], [0, 0, -1, 0, 0, 1, 1, 1, 0, 0, 0, 0])
    # Fault-free: -W (1 - p0) / (p0 L) = -3 * 0.75 / (0.25 * 10) per alarm step in the zone.
    np.testing.assert_allclose(rewards[1], [0, 0, -0.9, 0, 0, 0, 0, 0, 0, 0, 0, -0.9])
    with pytest.raises(ValueError, match=r"nominal_probability must be in \(0, 1\]"):
        step_rewards(actions, [2, 0], [5, -1], zone, 3, 0.0)
    with pytest.raises(ValueError, match=r"window_steps must be an int >= 1"):
        step_rewards(actions, [2, 0], [5, -1], zone, 0, 0.2)
    with pytest.raises(ValueError, match=r"onset_step 1 outside"):
        step_rewards(actions, [2, 0], [1, -1], zone, 3, 0.2)


def test_one_step_at_a_time_equals_whole_episodes() -> None:
    """step_reward is what a (vector) env computes per step: the same as step_rewards."""
    s = official("TwoTanks-Fault-v1", "dev")
    rng = np.random.default_rng(11)
    actions = np.where(rng.random((len(s.fault_class), s.steps)) < 0.3, s.perfect(),
                       rng.integers(0, s.n_classes + 1, (len(s.fault_class), s.steps)))
    whole = step_rewards(actions, s.fault_class, s.onset, s.zone, s.window, 0.2)
    for k in (0, s.zone.t_on, 350, 2999, 3000, 3499, s.zone.t_hor):
        np.testing.assert_array_equal(
            step_reward(actions[:, k], np.full(len(actions), k), s.fault_class, s.onset,
                        s.zone, s.window, 0.2), whole[:, k])


@pytest.mark.parametrize("env_id", ENVS)
def test_the_docstring_bound_table_has_every_env_with_its_numbers(env_id: str) -> None:
    """The n R > L table of fdi_gym.metrics.score, recomputed from the env."""
    import fdi_gym.metrics.score as score_module

    env = gym.make(env_id).unwrapped
    n, (first, last) = env.catalogue.n_classes, env.catalogue.onset_range
    zone, span = env.benchmark_zone, last - first + 1

    def short(x: float) -> str:
        return f"{x:.2e}".replace("e-0", "e-")

    row = (f"| {env_id} | {n} | {span} ({first}..{last}) | {zone.length} ({zone.t_on}.."
           f"{zone.t_hor}) | {short(1 / (n * span))} | {short(1 / zone.length)} | "
           f"{n * span / zone.length:.1f}x |")
    assert row in score_module.__doc__
