"""The ``ekf-glr`` reference's thresholds: the false-alarm rate (at most 5 %) that maximises the
isolation score on dev.

    python -m baselines.reference.ekf_glr_calibrate [--env ENV_ID ...] [--episodes N]
        [--nominal] [--split dev]

As :mod:`baselines.reference.oracle.calibrate` does for the oracle (its ``replay`` is reused),
but for the non-privileged :func:`baselines.reference.ekf_glr.ekf_glr` (no plant parameters):
per env, two recorded runs without a threshold,

1. ``N`` fault-free calibration episodes (:mod:`fdi_gym.benchmark.calibration`'s seeds, no
   split's): each episode's peak of ``G`` over the benchmark zone; the threshold of a
   false-alarm rate ``alpha`` is the lowest at which at most ``floor(alpha * N)`` of these
   episodes alarm (:func:`budget_threshold`; a quantile would interpolate between two peaks
   and let one episode more alarm);
2. the dev split: for each ``alpha`` of :data:`ALPHAS` (all <= 5 %) the decisions replayed from
   the recorded statistic, scored with :mod:`fdi_gym.metrics.score`.

It prints the table and the best ``alpha`` with its threshold and merges them, with the
calibration peaks, into :data:`baselines.reference.ekf_glr.THRESHOLDS_FILE`, where the detector
reads its threshold (the replay approximates the class after an alarm:
the leaderboard's run is the figure that counts). The test split is never used. ``--nominal``
studies the variant without the adaptation (the nominal parameters throughout).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

from baselines.common.decision import calibrate_threshold
from baselines.reference.ekf_glr import SETTINGS, THRESHOLDS_FILE, ekf_glr
from baselines.reference.oracle.calibrate import replay
from fdi_gym.benchmark.calibration import calibration_seeds
from fdi_gym.benchmark.splits import plan_split
from fdi_gym.faults.catalogue import Scenario
from fdi_gym.metrics.score import episode_terms, score_from_terms
from fdi_gym.simulation import BatchSimulation

#: Candidate false-alarm rates (share of fault-free calibration episodes with an alarm), all
#: within the 5 % budget.
ALPHAS = (0.005, 0.01, 0.02, 0.03, 0.05)


def budget_threshold(peaks: np.ndarray, alpha: float) -> float:
    """The lowest threshold at which at most ``floor(alpha * n)`` of the ``n`` calibration
    episodes alarm: :func:`baselines.common.decision.calibrate_threshold` (an alarm when the
    peak is above it) moved up by one float step, since the GLR bank alarms at ``G >=
    threshold``."""
    value = calibrate_threshold(np.asarray(peaks, dtype=np.float64)[:, None], 1, alpha)
    return float(np.nextafter(value, np.inf))


def recorded_run(
    env_id: str, seeds: list[int], scenarios: list[Scenario], adapt: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """``(G (n, steps), class (n, steps))`` of ``ekf_glr`` without a threshold on the episodes
    ``seeds`` / ``scenarios``, fed the float32 observations only (as the evaluator does)."""
    env = gym.make(env_id).unwrapped
    sim = BatchSimulation(env.plant_spec, len(seeds), env.plant, env.catalogue)
    sim.reset_rows(np.arange(len(seeds)), [np_random(seed)[0] for seed in seeds], scenarios)
    detector = ekf_glr(
        env_id=env_id,
        observation_space=env.observation_space,
        action_space=env.action_space,
        threshold=np.inf,
        adapt=adapt,
        record=True,
    )
    for step in range(env.episode_steps):
        detector.predict(
            sim.tick().astype(np.float32), episode_start=np.full(len(seeds), step == 0)
        )
    return (np.array(detector.history["statistic"]).T, np.array(detector.history["class"]).T)


def calibration_peaks(env_id: str, n_calibration: int, adapt: bool = True) -> np.ndarray:
    """Each fault-free calibration episode's peak of ``G`` over the benchmark zone."""
    env = gym.make(env_id).unwrapped
    zone = env.plant_spec.benchmark_zone
    seeds = calibration_seeds(env_id, n_calibration)
    statistic, _ = recorded_run(
        env_id, seeds, [env.catalogue.scenario("nominal")] * len(seeds), adapt
    )
    return statistic[:, zone.t_on : zone.t_hor + 1].max(axis=1)


def study(
    env_id: str, n_calibration: int, adapt: bool = True, split: str = "dev"
) -> dict[str, object]:
    """Print the table of one env; return it with the calibration peaks and the best
    ``alpha`` and threshold (what :data:`THRESHOLDS_FILE` holds per env)."""
    if split == "test":
        raise ValueError("the thresholds are never chosen on the test split")
    env = gym.make(env_id).unwrapped
    zone, window = env.plant_spec.benchmark_zone, env.class_window_steps
    started = time.perf_counter()
    peaks = calibration_peaks(env_id, n_calibration, adapt)
    plan = plan_split(env_id, env.catalogue, split)
    statistic, classes = recorded_run(
        env_id, [e.seed for e in plan.episodes], [e.scenario for e in plan.episodes], adapt
    )
    fault_class = np.array([e.scenario.fault_class for e in plan.episodes])
    onset = np.array([e.scenario.truth_onset_step for e in plan.episodes])
    first_alarm = int(env.catalogue.onset_range[0])
    variant = "adapted" if adapt else "nominal"
    print(
        f"== {env_id} ({variant}): {n_calibration} calibration episodes, {split} split "
        f"({time.perf_counter() - started:.0f} s); calibration peaks of G: median "
        f"{np.median(peaks):.1f}, max {peaks.max():.1f}"
    )
    print(
        f"| false-alarm rate | threshold G | {split} isolation score | {split} fault-free alarmed |"
    )
    print("|---|---|---|---|")
    best = (-np.inf, 0.0, 0.0)
    table = []
    for alpha in ALPHAS:
        threshold = budget_threshold(peaks, alpha)
        actions = replay(statistic, classes, threshold, first_alarm)
        terms = episode_terms(actions, fault_class, onset, zone, window)
        score = float(score_from_terms(terms["isolation_term"], fault_class))
        alarmed = np.nanmean(terms["any_false_alarm"])
        print(f"| {alpha:.3f} | {threshold:.1f} | {score:.3f} | {alarmed:.3f} |")
        table.append(
            {
                "false_alarm_rate": alpha,
                "threshold": threshold,
                f"{split}_score": score,
                f"{split}_fault_free_alarmed": float(alarmed),
            }
        )
        if score > best[0]:
            best = (score, alpha, threshold)
    print(
        f"best: false-alarm rate {best[1]}, threshold {best[2]:.1f} ({split} score {best[0]:.3f})",
        flush=True,
    )
    return {
        "variant": variant,
        "calibration_episodes": n_calibration,
        "split": split,
        "wall_s": round(time.perf_counter() - started, 1),
        "calibration_peaks": [float(v) for v in peaks],
        "table": table,
        "false_alarm_rate": best[1],
        "threshold": best[2],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", action="append", default=None, choices=list(SETTINGS))
    parser.add_argument(
        "--episodes",
        type=int,
        default=128,
        help="fault-free calibration episodes per env (default 128)",
    )
    parser.add_argument(
        "--nominal",
        action="store_true",
        help="the variant without the adaptation (nominal parameters)",
    )
    parser.add_argument(
        "--split",
        default="dev",
        choices=("dev",),
        help="the split the rate is chosen on (dev only)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="JSON file the results are merged into (default: the committed "
        "thresholds file for the adapted variant, none for --nominal)",
    )
    args = parser.parse_args(argv)
    out = args.out if args.out is not None or args.nominal else THRESHOLDS_FILE
    for env_id in args.env or list(SETTINGS):
        result = study(env_id, args.episodes, adapt=not args.nominal, split=args.split)
        if out is not None:
            # Merged per env, so that the envs can be calibrated in separate runs.
            data = json.loads(out.read_text()) if out.exists() else {}
            data["command"] = "python -m baselines.reference.ekf_glr_calibrate"
            data.setdefault("envs", {})[env_id] = result
            out.write_text(json.dumps(data, indent=1) + "\n")
            print(f"wrote {env_id} into {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
