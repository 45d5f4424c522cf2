"""Shared test helpers (imported by the test modules; pytest puts tests/ on sys.path)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np


def rollout(env: gym.Env, seed: int | None, n_steps: int, options=None, policy=None):
    """Observations (n + 1), infos (n + 1) and rewards (n) of up to ``n_steps`` steps of
    ``policy(k, obs, info)`` (default: never alarm)."""
    obs, info = env.reset(seed=seed, options=options)
    observations, infos, rewards = [obs], [info], []
    for k in range(n_steps):
        action = 0 if policy is None else policy(k, obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        infos.append(info)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), infos, np.array(rewards)


def oracle_chunk_task(
    env_id: str, episode_steps: int, episodes: list, spec: str = "baselines.reference.oracle:oracle"
):
    """The ``leaderboard.records.ChunkTask`` of one chunk of a privileged reference (``spec``,
    a module factory; default the oracle) on ``episodes`` (``(index, seed, scenario)`` each),
    as the evaluator builds it, for ``leaderboard.evaluate.run_privileged_chunk``."""
    from leaderboard.records import PRIVILEGED_TIER, ChunkTask

    module, factory = spec.split(":")
    return ChunkTask(
        env_id=env_id,
        episode_steps=episode_steps,
        kind="module",
        spec_text=spec,
        module=module,
        factory=factory,
        source="",
        blob=b"",
        submission_sha256="",
        tier=PRIVILEGED_TIER,
        hide_files=[],
        hide_dirs=[],
        limits={},
        episodes=episodes,
    )


def reduced_train_config(seed: int, front_end: str, privileged: bool = False):
    """The reduced ``baselines.learned.train.TrainConfig`` of the bit-for-bit retraining tests:
    the three tanks, 1 episode per class of 1200 steps, 1 epoch, 4 calibration episodes, no dev
    tuning."""
    from baselines.learned.train import TrainConfig

    return TrainConfig(
        "ThreeTanks-Fault-v0",
        seed=seed,
        episodes_per_class=1,
        epochs=1,
        calibration_episodes=4,
        dev=False,
        n_steps=1200,
        front_end=front_end,
        privileged=privileged,
    )
