"""Fault-free calibration episodes: drawn exactly like the fault-free episodes of the official
splits, on seeds no split uses, so that a detector can be tuned on the realistic plants'
spread (parameters, disturbances, starts) without touching a scored episode.

    python -m fdi_gym.benchmark.calibration --env TwoTanks-Fault-v1 --episodes 64 --out cal.npz

Episode ``i`` has the seed ``SHA-256("fdi-gym/calibration/<env_id>/<i>")`` (first 8 bytes, as
:mod:`fdi_gym.benchmark.splits` derives seeds; the split name in the message keeps the seeds
apart from dev's, and test's are keyed by a secret), the ``nominal`` scenario, and everything
else from ``gymnasium.utils.seeding.np_random(seed)`` as ``env.reset(seed=seed,
options={"scenario": "nominal"})`` -- so each replays in the plain env. The file holds the
float32 observations ``(n, steps, n_obs)`` as a detector receives them, the seeds and the
observation names. It is public by design: it carries no fault and no scored episode.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import cast

import gymnasium as gym
import numpy as np
from gymnasium.utils.seeding import np_random

from fdi_gym.benchmark.splits import DEV_KEY, _seed
from fdi_gym.envs.base import FaultDetectionEnv
from fdi_gym.simulation import BatchSimulation
from fdi_gym.specs import SPECS

#: The message prefix of calibration seeds (the split name ``calibration``).
CALIBRATION = "calibration"


def calibration_seeds(env_id: str, n_episodes: int, first: int = 0) -> list[int]:
    """Seeds of calibration episodes ``first .. first + n_episodes - 1`` of ``env_id``."""
    if (
        isinstance(n_episodes, bool)
        or not isinstance(n_episodes, (int, np.integer))
        or n_episodes < 1
    ):
        raise ValueError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    if isinstance(first, bool) or not isinstance(first, (int, np.integer)) or first < 0:
        raise ValueError(f"first must be an int >= 0, got {first!r}")
    prefix = f"fdi-gym/{CALIBRATION}/{env_id}"
    return [_seed(DEV_KEY, f"{prefix}/{index}") for index in range(first, first + n_episodes)]


def calibration_observations(
    env_id: str, n_episodes: int, first: int = 0, steps: int | None = None
) -> tuple[np.ndarray, list[int]]:
    """(float32 observations ``(n_episodes, steps, n_obs)``, seeds) of fault-free calibration
    episodes of ``env_id`` (any registered fdi-gym id, e.g. a paper variant too)."""
    env = cast(FaultDetectionEnv, gym.make(env_id).unwrapped)
    steps = env.episode_steps if steps is None else int(steps)
    seeds = calibration_seeds(env_id, n_episodes, first)
    sim = BatchSimulation(env.plant_spec, len(seeds), env.plant, env.catalogue)
    nominal = env.catalogue.scenario("nominal")
    sim.reset_rows(
        np.arange(len(seeds)), [np_random(seed)[0] for seed in seeds], [nominal] * len(seeds)
    )
    out = np.empty((len(seeds), steps, len(env.plant.observation_names)), dtype=np.float32)
    for k in range(steps):
        out[:, k] = sim.tick()
    return out, seeds


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", required=True, help=f"env id, e.g. {next(iter(SPECS))}")
    parser.add_argument(
        "--episodes",
        type=int,
        default=64,
        help="fault-free calibration episodes (default: %(default)s)",
    )
    parser.add_argument("--first", type=int, default=0, help="index of the first episode")
    parser.add_argument("--out", type=Path, required=True, help="output .npz file")
    args = parser.parse_args(argv)
    observations, seeds = calibration_observations(args.env, args.episodes, args.first)
    names = cast(FaultDetectionEnv, gym.make(args.env).unwrapped).observation_names
    np.savez_compressed(
        args.out,
        observations=observations,
        seeds=np.array(seeds, np.uint64),
        observation_names=np.array(names),
    )
    print(
        f"wrote {args.out}: {observations.shape[0]} fault-free episodes x "
        f"{observations.shape[1]} steps of {args.env}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
