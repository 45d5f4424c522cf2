"""The oracle's thresholds: the false-alarm rate that maximises the isolation score on dev.

    python -m baselines.reference.oracle.calibrate [--env ENV_ID ...] [--episodes N]

Per env, in two runs of the oracle without a threshold (every step's statistic ``G`` and class
recorded, :class:`~baselines.reference.oracle.core.GLRBankDetector` with ``record=True``):

1. ``N`` fault-free calibration episodes (:mod:`fdi_gym.benchmark.calibration`'s seeds, disjoint
   from every split): each episode's peak of ``G`` over the benchmark zone. The threshold for a
   false-alarm rate ``alpha`` is the ``1 - alpha`` quantile of these peaks.
2. The official dev split: for each candidate ``alpha`` the decisions are replayed from the
   recorded statistic (alarm from the first zone step where ``G`` reaches the threshold, then
   the recorded class of every step), scored with :mod:`fdi_gym.metrics.score`.

It prints the table and the best ``alpha`` with its threshold, to be written into
:data:`baselines.reference.oracle.SETTINGS`. The replay is an approximation of the detector
with that threshold: after a real alarm a row keeps its candidate onsets (the replay keeps
recycling them), so the class after the alarm can differ; the leaderboard's run with the
written threshold is the figure that counts. The test split is never used.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

from baselines.reference.oracle import SETTINGS, oracle
from fdi_gym.benchmark.calibration import calibration_seeds
from fdi_gym.benchmark.privileged import episode_parameters
from fdi_gym.benchmark.splits import plan_split
from fdi_gym.faults.catalogue import Scenario
from fdi_gym.metrics.score import episode_terms, score_from_terms
from fdi_gym.simulation import BatchSimulation

#: Candidate false-alarm rates (share of fault-free calibration episodes with an alarm).
ALPHAS = (0.002, 0.005, 0.01, 0.02, 0.03, 0.05, 0.08, 0.12)


def recorded_run(
    env_id: str, seeds: list[int], scenarios: list[Scenario]
) -> tuple[np.ndarray, np.ndarray]:
    """``(G (n, steps), class (n, steps))`` of the oracle without a threshold on the episodes
    ``seeds`` / ``scenarios``, run as the evaluator runs a privileged reference."""
    env = gym.make(env_id).unwrapped
    sim = BatchSimulation(env.plant_spec, len(seeds), env.plant, env.catalogue)
    sim.reset_rows(np.arange(len(seeds)), [np_random(seed)[0] for seed in seeds], scenarios)
    detector = oracle(
        env_id=env_id,
        observation_space=env.observation_space,
        action_space=env.action_space,
        plant_parameters=episode_parameters(env.plant, sim.parameters),
        threshold=np.inf,
        record=True,
    )
    for step in range(env.episode_steps):
        detector.predict(
            sim.tick().astype(np.float32), episode_start=np.full(len(seeds), step == 0)
        )
    return (np.array(detector.history["statistic"]).T, np.array(detector.history["class"]).T)


def replay(
    statistic: np.ndarray, classes: np.ndarray, threshold: float, first_alarm_step: int
) -> np.ndarray:
    """Decisions of a threshold replayed from recorded statistics (see the module docstring)."""
    crossed = statistic >= threshold
    crossed[:, :first_alarm_step] = False
    alarmed = np.maximum.accumulate(crossed, axis=1)
    return np.where(alarmed, classes, 0)


def study(env_id: str, n_calibration: int) -> tuple[float, float]:
    """Print the table of one env; return the best ``(alpha, threshold)``."""
    env = gym.make(env_id).unwrapped
    spec = env.plant_spec
    zone, window = spec.benchmark_zone, env.class_window_steps
    first_alarm = SETTINGS[env_id][2]
    started = time.perf_counter()
    seeds = calibration_seeds(env_id, n_calibration)
    nominal = env.catalogue.scenario("nominal")
    calibration, _ = recorded_run(env_id, seeds, [nominal] * len(seeds))
    peaks = calibration[:, max(zone.t_on, first_alarm) : zone.t_hor + 1].max(axis=1)
    plan = plan_split(env_id, env.catalogue, "dev")
    statistic, classes = recorded_run(
        env_id, [e.seed for e in plan.episodes], [e.scenario for e in plan.episodes]
    )
    fault_class = np.array([e.scenario.fault_class for e in plan.episodes])
    onset = np.array([e.scenario.truth_onset_step for e in plan.episodes])
    print(
        f"== {env_id}: {n_calibration} calibration episodes, dev split "
        f"({time.perf_counter() - started:.0f} s)"
    )
    print("| false-alarm rate | threshold G | dev isolation score | dev fault-free alarmed |")
    print("|---|---|---|---|")
    best = (-np.inf, 0.0, 0.0)
    for alpha in ALPHAS:
        threshold = float(np.quantile(peaks, 1.0 - alpha))
        actions = replay(statistic, classes, threshold, first_alarm)
        terms = episode_terms(actions, fault_class, onset, zone, window)
        score = float(score_from_terms(terms["isolation_term"], fault_class))
        alarmed = np.nanmean(terms["any_false_alarm"])
        print(f"| {alpha:.3f} | {threshold:.1f} | {score:.3f} | {alarmed:.3f} |")
        if score > best[0]:
            best = (score, alpha, threshold)
    print(f"best: false-alarm rate {best[1]}, threshold {best[2]:.1f} (dev score {best[0]:.3f})")
    return best[1], best[2]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", action="append", default=None, choices=list(SETTINGS))
    parser.add_argument(
        "--episodes",
        type=int,
        default=128,
        help="fault-free calibration episodes per env (default 128)",
    )
    args = parser.parse_args(argv)
    for env_id in args.env or list(SETTINGS):
        study(env_id, args.episodes)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
