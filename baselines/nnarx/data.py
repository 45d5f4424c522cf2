"""Fault-free data for the NNARX models, in two modes (``training_runs``).

* ``paper``: simulated from ``TwoTanks-Fault-Paper-v1`` (messai2005's fixed plant: the paper
  identified its networks on the nominal rig; its observations are ``TwoTanks-Fault-v0``'s bit
  for bit). messai2005 §IV.B: identification and validation sets of N = 5000 samples at 1 s,
  from h1 = h2 = 0 and from h1 = h2 = 1, Gaussian level noise of sigma = 0.01 m. A third
  fault-free run, from the fault runs' start h1 = h2 = 0.5 m, is held out for the thresholds.
* ``realistic``: the paper's method applied to the ranked ``TwoTanks-Fault-v1`` as a user would:
  the fault-free episodes of the ranked env's own training set (``fdi_gym.datasets`` recipe
  ``two_tanks_ranked``, dataset seed :data:`REALISTIC_DATASET_SEED`): drawn like the official
  splits' fault-free episodes (every episode its own plant inside the parameter spread, its
  pump-flow wander and inflow noise, its start in steady operation) on the dataset's seeds,
  disjoint from dev, test *and* the calibration episodes, which stay free for calibrating the
  ranked row's decision threshold (:mod:`baselines.nnarx.ranked`).
  :data:`REALISTIC_EPISODES` of them per role, in the dataset's episode order.

The supervisory controller and the PRBS disturbances P2, V2 run as in every episode of the env;
the detector never raises an alarm (action 0). Observations are
``[level1_m, level2_m, P1, P2, V1, V2, V3, V4]`` (see the env docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

import fdi_gym  # noqa: F401  (registers the envs)
from baselines.common.windowing import lagged_regressors

#: The env each training mode takes its data from (the detector runs on any two-tank id).
ENV_IDS = {"paper": "TwoTanks-Fault-Paper-v1", "realistic": "TwoTanks-Fault-v1"}
#: Realistic mode: fault-free episodes per role (identification, validation, threshold), in
#: this order of the dataset's fault-free episodes. Four identification episodes (20 000
#: samples) so that the nets see several plants of the spread; the paper's single run
#: identifies one plant.
REALISTIC_EPISODES = {"identification": 4, "validation": 2, "threshold": 4}
#: Realistic mode: the dataset (recipe and seed) the NNARX nets are identified on. Its own seed,
#: not the ranked row's classifier's (:mod:`baselines.nnarx.ranked` trains that on another
#: seed of the same recipe), so the classifier sees residuals of episodes the nets never saw.
REALISTIC_DATASET = "two_tanks_ranked"
REALISTIC_DATASET_SEED = 2005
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
    """Observations ``(n_samples, 8)`` (float64 copies of the env's float32) of one run of
    ``TwoTanks-Fault-Paper-v1``."""
    env = gym.make(ENV_IDS["paper"]).unwrapped
    obs, _ = env.reset(
        seed=spec.seed, options={"scenario": scenario, "initial_level_m": spec.initial_level_m}
    )
    rows = [obs]
    for _ in range(n_samples - 1):
        obs, *_ = env.step(0)
        rows.append(obs)
    env.close()
    return np.asarray(rows, dtype=np.float64)


@dataclass(frozen=True)
class TrainingRuns:
    """The fault-free runs of one training: per role a list of episodes ``(T, 8)`` (float64),
    and what they are (for the training log)."""

    variation: str
    identification: list[NDArray[np.float64]]
    validation: list[NDArray[np.float64]]
    threshold: list[NDArray[np.float64]]
    description: dict


def training_runs(variation: str, n_samples: int = N_SAMPLES) -> TrainingRuns:
    """The identification, validation and threshold runs of ``variation`` (``"paper"`` or
    ``"realistic"``, see the module docstring), ``n_samples`` steps each."""
    if variation == "paper":
        specs = (IDENTIFICATION, VALIDATION, THRESHOLD)
        runs = [[simulate(spec, n_samples)] for spec in specs]
        description = {
            "env_id": ENV_IDS["paper"],
            **{s.name: {"seed": s.seed, "initial_level_m": s.initial_level_m} for s in specs},
        }
        return TrainingRuns(variation, *runs, description)
    if variation != "realistic":
        raise ValueError(f"variation must be 'paper' or 'realistic', got {variation!r}")
    from fdi_gym.datasets import generate

    data = generate(
        REALISTIC_DATASET,
        REALISTIC_DATASET_SEED,
        episodes_per_scenario=sum(REALISTIC_EPISODES.values()),
        n_steps=n_samples,
        progress=False,
    )
    fault_free = np.flatnonzero(data.arrays["fault_class"] == 0)
    # float32 first: the observations as a detector receives them from the env.
    obs = data.arrays["observations"][fault_free].astype(np.float32).astype(np.float64)
    seeds = data.arrays["episode_seed"][fault_free]
    runs, first = [], 0
    description = {
        "env_id": ENV_IDS["realistic"],
        "dataset": REALISTIC_DATASET,
        "dataset_version": data.metadata["version"],
        "dataset_seed": REALISTIC_DATASET_SEED,
        "dataset_command": data.metadata["generator"]["command"],
    }
    for role, count in REALISTIC_EPISODES.items():
        runs.append(list(obs[first : first + count]))
        description[role] = {
            "fault_free_episodes": [first, first + count - 1],
            "seeds": [int(s) for s in seeds[first : first + count]],
        }
        first += count
    return TrainingRuns(variation, *runs, description)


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


#: The two readings of the nets' inputs: messai2005's "21 input neurons that receive the last
#: three outputs of the sensors as well as last three state of the valves" is read as that
#: tank's own level (3 + 18 = 21, the paper's count) or as both levels (6 + 18 = 24): NN1 cannot
#: see h2, which drives the V3 and V4 flows.
LEVEL_INPUTS = ("own", "both")


def level_columns(tank: int, level_inputs: str) -> tuple[int, ...]:
    """Observation columns of the levels in the regressor of tank ``tank``'s net."""
    if tank not in (1, 2):
        raise ValueError(f"tank must be 1 or 2, got {tank!r}")
    if level_inputs not in LEVEL_INPUTS:
        raise ValueError(f"level_inputs must be one of {LEVEL_INPUTS}, got {level_inputs!r}")
    return (LEVEL_COLUMNS[tank - 1],) if level_inputs == "own" else LEVEL_COLUMNS


def tank_regressors(
    observations: NDArray[np.floating],
    tank: int,
    n_a: int,
    n_b: int,
    n_k: int = 1,
    level_inputs: str = "own",
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """``(X, y, steps)`` for the model of tank ``tank`` (1 or 2): regressors of the level lags
    (its own, or both levels lag-major, ``level_inputs``) and the six actuators' lags, target
    level ``y(k)`` and the steps ``k`` predicted."""
    columns = level_columns(tank, level_inputs)
    obs = np.asarray(observations, dtype=np.float64)
    levels = obs[:, list(columns)]
    x, steps = lagged_regressors(levels, obs[:, list(ACTUATOR_COLUMNS)], n_a, n_b, n_k)
    return x, obs[steps, LEVEL_COLUMNS[tank - 1]], steps
