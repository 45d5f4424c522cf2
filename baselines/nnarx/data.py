"""Fault-free data for the NNARX models, simulated directly from ``TwoTanks-Fault-Paper-v1``
(messai2005's fixed plant: the paper identified its networks on the nominal rig; its
observations are ``TwoTanks-Fault-v0``'s bit for bit, so the committed weights still apply).

messai2005 §IV.B: identification and validation sets of N = 5000 samples at 1 s, from
h1 = h2 = 0 and from h1 = h2 = 1, Gaussian level noise of sigma = 0.01 m. The supervisory
controller and the PRBS disturbances P2, V2 run as in every episode of the env; the detector
never raises an alarm (action 0). A third fault-free run, from the fault runs' start
h1 = h2 = 0.5 m, is held out for the thresholds.

Observations are ``[level1_m, level2_m, P1, P2, V1, V2, V3, V4]`` (see the env docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import fdi_gym  # noqa: F401  (registers the envs)
from baselines.common.windowing import lagged_regressors

#: The paper-faithful variant the training data come from (the detector runs on any two-tank id).
ENV_ID = "TwoTanks-Fault-Paper-v1"
N_SAMPLES = 5000
LEVEL_COLUMNS = (0, 1)
ACTUATOR_COLUMNS = tuple(range(2, 8))
ACTUATOR_NAMES = ("P1", "P2", "V1", "V2", "V3", "V4")
LEVEL_NAMES = ("level1_m", "level2_m")


@dataclass(frozen=True)
class DataSpec:
    """One fault-free run: env seed and initial levels (m)."""

    name: str
    seed: int
    initial_level_m: tuple[float, float]


#: The three fault-free runs (seeds fixed, so every retraining sees the same data).
IDENTIFICATION = DataSpec("identification", 20051, (0.0, 0.0))
VALIDATION = DataSpec("validation", 20052, (1.0, 1.0))
THRESHOLD = DataSpec("threshold", 20053, (0.5, 0.5))


def simulate(spec: DataSpec, n_samples: int = N_SAMPLES, scenario: str = "nominal"):
    """Observations ``(n_samples, 8)`` (float64 copies of the env's float32) of one run."""
    env = gym.make(ENV_ID).unwrapped
    obs, _ = env.reset(
        seed=spec.seed, options={"scenario": scenario, "initial_level_m": spec.initial_level_m}
    )
    rows = [obs]
    for _ in range(n_samples - 1):
        obs, *_ = env.step(0)
        rows.append(obs)
    env.close()
    return np.asarray(rows, dtype=np.float64)


#: Columns of the controlled actuators P1, V1, V3, V4 and their bit weights in a mode code.
CONTROLLED_COLUMNS = (2, 4, 6, 7)
N_MODES = 16


def controller_mode(samples: NDArray[np.floating]) -> NDArray[np.int64]:
    """Mode code 0..15 of the controlled actuators, ``8 P1 + 4 V1 + 2 V3 + V4``, of samples
    ``(..., 8)``. P2 and V2 are PRBS and visit all their values in any run, so only these
    four commands decide whether a mode was seen in the identification data."""
    x = np.asarray(samples)[..., list(CONTROLLED_COLUMNS)] >= 0.5
    return x.astype(np.int64) @ np.array([8, 4, 2, 1], dtype=np.int64)


def seen_modes(samples: NDArray[np.floating]) -> NDArray[np.bool_]:
    """Which of the 16 controller modes occur in ``samples`` ``(T, 8)``."""
    seen = np.zeros(N_MODES, dtype=bool)
    seen[np.unique(controller_mode(samples))] = True
    return seen


def tank_regressors(
    observations: NDArray[np.floating], tank: int, n_a: int, n_b: int, n_k: int = 1
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """``(X, y, steps)`` for the model of tank ``tank`` (1 or 2): regressors of its own level
    lags and the six actuators' lags, target level ``y(k)`` and the steps ``k`` predicted."""
    if tank not in (1, 2):
        raise ValueError(f"tank must be 1 or 2, got {tank!r}")
    obs = np.asarray(observations, dtype=np.float64)
    level = obs[:, LEVEL_COLUMNS[tank - 1]]
    x, steps = lagged_regressors(level, obs[:, list(ACTUATOR_COLUMNS)], n_a, n_b, n_k)
    return x, level[steps], steps
