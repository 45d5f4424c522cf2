"""Measure how detectors fare on the paper-faithful and the realistic plants (issue 13): the
isolation score (the ranking score) with its 95 % bootstrap interval on each env's dev split,
run in this process on the same episodes the evaluator would run (seeds and scenarios from
``fdi_gym.benchmark.splits``, noise from ``np_random(seed)``, float32 observations).

    python scripts/measure_robustness.py [--episodes N] [--json out.json]

Rows: the exact-nominal-model detector (``scripts/nominal_model_detector.py``, two tanks) and
the CUSUM reference (``baselines.reference.cusum``; its DC motor detector fits each episode's
own commissioning data). Envs: ``TwoTanks-Fault-Paper-v1`` vs ``TwoTanks-Fault-v1`` and
``DCMotor-Fault-Paper-v1`` vs ``DCMotor-Fault-v1``. The paper variants' plans use the paper
catalogue's onsets and sizes with the same dev key.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "scripts"))

from nominal_model_detector import factory as nominal_model  # noqa: E402

import fdi_gym  # noqa: E402
from baselines.reference.cusum import cusum  # noqa: E402
from fdi_gym.benchmark.splits import CHUNK_EPISODES, plan_split  # noqa: E402
from fdi_gym.metrics import RANKING_METRIC, Decisions, episode_values  # noqa: E402
from fdi_gym.metrics.uncertainty import estimate, stratified_resamples  # noqa: E402
from fdi_gym.simulation import BatchSimulation  # noqa: E402

ENVS = (
    "TwoTanks-Fault-Paper-v1",
    "TwoTanks-Fault-v1",
    "DCMotor-Fault-Paper-v1",
    "DCMotor-Fault-v1",
)


def cusum_for(env_id: str, observation_space, action_space):
    """The CUSUM reference, built for the ranked id of ``env_id`` (it refuses other ids)."""
    ranked = fdi_gym.spec_of(env_id).env_id
    return cusum(env_id=ranked, observation_space=observation_space, action_space=action_space)


DETECTORS = {"nominal-model": nominal_model, "cusum-residual": cusum_for}


def run(env_id: str, make, n_episodes: int | None) -> dict:
    env = gym.make(env_id).unwrapped
    plan = plan_split(env_id, env.catalogue, "dev", n_episodes=n_episodes)
    episodes = plan.episodes
    steps = env.episode_steps
    actions = np.zeros((len(episodes), steps), dtype=np.int64)
    for first in range(0, len(episodes), CHUNK_EPISODES):
        chunk = episodes[first : first + CHUNK_EPISODES]
        detector = make(
            env_id=env_id, observation_space=env.observation_space, action_space=env.action_space
        )
        sim = BatchSimulation(env.plant_spec, len(chunk), env.plant, env.catalogue)
        sim.reset_rows(
            np.arange(len(chunk)),
            [np_random(e.seed)[0] for e in chunk],
            [e.scenario for e in chunk],
        )
        for k in range(steps):
            observation = sim.tick().astype(np.float32)
            decision, _ = detector.predict(observation, episode_start=np.full(len(chunk), k == 0))
            actions[first : first + len(chunk), k] = decision
    fault_class = np.array([e.scenario.fault_class for e in episodes])
    onset = np.array([e.scenario.truth_onset_step for e in episodes])
    decisions = Decisions(actions, fault_class, onset, env.benchmark_zone, env.class_window_steps)
    values = episode_values(decisions)[RANKING_METRIC.record_key]
    result = estimate(RANKING_METRIC, values, fault_class, stratified_resamples(fault_class))
    return {
        "value": result.value,
        "low": result.low,
        "high": result.high,
        "episodes": len(episodes),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=None)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    rows = {}
    print("| detector | env | isolation score [95 % interval] |\n|---|---|---|")
    for name, make in DETECTORS.items():
        for env_id in ENVS:
            if name == "nominal-model" and not env_id.startswith("TwoTanks"):
                continue
            result = run(env_id, make, args.episodes)
            rows[f"{name} {env_id}"] = result
            print(
                f"| {name} | {env_id} | {result['value']:.3f} "
                f"[{result['low']:.3f}, {result['high']:.3f}] |",
                flush=True,
            )
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
