"""The leaderboard's indices on a split, computed in process (for training-time evaluation).

Runs the split's episodes (``fdi_gym.benchmark.splits.plan_split``: the same seeds and
scenarios as ``python -m leaderboard evaluate``) in one native vector env with the policy's
``history`` (sub-env ``i`` replays episode ``i`` exactly as ``env.reset(seed, options={"scenario":
...})``) and scores the decisions with ``fdi_gym.metrics`` (``summarise``, the leaderboard's
metrics). This is not the official run (no sandbox, episodes in index order, one batch); for the
committed SB3 models the two give the same numbers (``tests/test_sb3_submission.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

import fdi_gym
from fdi_gym.benchmark.splits import plan_split
from fdi_gym.metrics import Decisions, summarise

#: A batch policy: observations ``(n_episodes, obs_dim)`` -> decisions ``(n_episodes,)``.
BatchPolicy = Callable[[np.ndarray], np.ndarray]


def run_split(
    policy: BatchPolicy,
    env_id: str,
    history: int,
    split: str = "dev",
    n_episodes: int | None = None,
) -> Decisions:
    """The decisions of ``policy`` on ``split`` (its official episodes, or a plan of
    ``n_episodes``), with their ground truth, ready for any ``fdi_gym.metrics`` metric."""
    if env_id not in fdi_gym.SPECS:
        raise ValueError(f"unknown env {env_id!r}; allowed: {list(fdi_gym.SPECS)}")
    single = gym.make(env_id).unwrapped
    plan = plan_split(env_id, single.catalogue, split, n_episodes=n_episodes)
    episodes = plan.episodes
    steps = fdi_gym.SPECS[env_id].episode_steps
    env = gym.make_vec(
        env_id, len(episodes), vectorization_mode="vector_entry_point", history=history
    )
    observation, _ = env.reset(
        seed=[e.seed for e in episodes], options={"scenario": [e.scenario for e in episodes]}
    )
    actions = np.zeros((len(episodes), steps), dtype=np.int16)
    for k in range(steps):
        decision = np.asarray(policy(observation), dtype=np.int64)
        actions[:, k] = decision
        if k < steps - 1:
            observation = env.step(decision)[0]
    env.close()
    return Decisions(
        actions,
        np.array([e.scenario.fault_class for e in episodes]),
        np.array([e.scenario.truth_onset_step for e in episodes]),
        single.benchmark_zone,
        single.class_window_steps,
    )


def evaluate_split(
    policy: BatchPolicy,
    env_id: str,
    history: int,
    split: str = "dev",
    n_episodes: int | None = None,
) -> dict[str, Any]:
    """``fdi_gym.metrics.summarise`` of :func:`run_split`, with ``"actions"`` (``(n, steps)``
    int16) added."""
    decisions = run_split(policy, env_id, history, split, n_episodes)
    result = summarise(decisions)
    result["actions"] = decisions.actions
    return result


def detector_policy(detector: Any) -> BatchPolicy:
    """A detector with SB3's ``predict(observation, state, episode_start, deterministic)`` (a
    leaderboard factory's product) as a :data:`BatchPolicy` for one run from the episodes'
    start, driven as the evaluator drives it: ``episode_start`` true on the first call only,
    its ``state`` passed back."""
    calls = {"first": True, "state": None}

    def decide(observation: np.ndarray) -> np.ndarray:
        start = np.full(len(observation), calls["first"])
        calls["first"] = False
        decision, calls["state"] = detector.predict(
            observation, state=calls["state"], episode_start=start, deterministic=True
        )
        return np.asarray(decision)

    return decide
