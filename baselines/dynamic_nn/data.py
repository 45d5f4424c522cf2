"""Episodes for the dynamic-network baseline (simulated directly), in two modes:

* ``paper``: ``DCMotor-Fault-Paper-v1`` (patan2007's setting: nominal plant, 2000 rpm, zero
  load, the paper's fault sizes): the reproduction report's data and weights;
* ``realistic``: the ranked ``DCMotor-Fault-v1``. The board row's training
  (:mod:`baselines.dynamic_nn.ranked`) takes its data from the ranked dataset
  (``fdi_gym.datasets`` recipe ``dc_motor_ranked``) and the calibration episodes, not from
  here; :func:`simulate` runs either mode.

Observations are ``[motor_current_A, generator_current_A, tachometer_V, speed_reference_rpm,
control_signal_V]`` at 10 ms. The detector never raises an alarm while data is collected
(action 0), so the env's reward plays no part. Every use has its own fixed seeds, so
retraining sees the same data and the evaluation seeds are never trained on.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from fdi_gym.envs import DCMotorFaultVectorEnv
from fdi_gym.faults import Scenario
from fdi_gym.faults.dc_motor import PAPER_SCENARIOS

#: The env each training mode takes its data from.
ENV_IDS = {"paper": "DCMotor-Fault-Paper-v1", "realistic": "DCMotor-Fault-v1"}
VARIATIONS = tuple(ENV_IDS)
N_STEPS = 5000
TACHOMETER, CONTROL = 2, 4
#: Classes of the paper faults f11..f24 (env action values 1..10).
PAPER_CLASSES = tuple(range(1, len(PAPER_SCENARIOS) + 1))

#: Seeds (each a single episode unless a count is given).
OPEN_LOOP_SEED = 2007_01  # identification: eq. (27), steps 0..999 train, 1000..1999 test
CLOSED_LOOP_TRAIN_SEED = 2007_02  # fault-free closed loop, steps 0..1999 (our variant only)
CLOSED_LOOP_CHECK_SEED = 2007_03  # fault-free closed loop: model choice and Fig. 6
DENSITY_SEEDS = tuple(range(2007_10, 2007_10 + 21))  # fault-free residuals, density shaping
CLASSIFIER_SEED = 2007_40  # one episode per class: the 1100-sample isolation set
EVALUATION_SEEDS = tuple(range(2007_100, 2007_100 + 10))  # the report's Table 2 runs


def check_variation(variation: str) -> str:
    if variation not in VARIATIONS:
        raise ValueError(f"variation must be one of {VARIATIONS}, got {variation!r}")
    return variation


def simulate(
    scenarios: Sequence[str | Scenario],
    seeds: Sequence[int],
    mode: str = "closed_loop",
    n_steps: int = N_STEPS,
    variation: str = "paper",
) -> NDArray[np.float64]:
    """Observations ``(n, n_steps, 5)`` (float64 copies of the env's float32), episode ``i``
    running ``scenarios[i]`` (a name or a :class:`~fdi_gym.faults.Scenario`) from ``seeds[i]``
    in ``mode`` (``closed_loop``/``open_loop``) on the env of ``variation``."""
    check_variation(variation)
    if len(scenarios) != len(seeds) or not scenarios:
        raise ValueError(
            f"need as many scenarios as seeds (>= 1), got {len(scenarios)} and {len(seeds)}"
        )
    rows = []
    for scenario, seed in zip(scenarios, seeds, strict=True):
        env = DCMotorFaultVectorEnv(num_envs=1, variation=variation)
        obs, _ = env.reset(seed=int(seed), options={"scenario": scenario, "mode": mode})
        episode = [obs[0]]
        for _ in range(n_steps - 1):
            obs, *_ = env.step(np.zeros(1, dtype=np.int64))
            episode.append(obs[0])
        env.close()
        rows.append(np.asarray(episode, dtype=np.float64))
    return np.stack(rows)


#: Names of the paper scenarios f11..f24, in class order, and their onset step.
PAPER_SCENARIO_NAMES: tuple[str, ...] = tuple(PAPER_SCENARIOS)
ONSET_STEP = 2000


def simulate_seeds(
    scenario: str,
    first_seed: int,
    n_episodes: int,
    mode: str = "closed_loop",
    n_steps: int = N_STEPS,
    variation: str = "paper",
) -> NDArray[np.float64]:
    """Observations ``(n_episodes, n_steps, 5)`` of ``scenario`` with env seeds
    ``first_seed .. first_seed + n_episodes - 1`` (the native vector env: sub-env ``i`` is
    the single env seeded ``first_seed + i``, bit for bit)."""
    env = DCMotorFaultVectorEnv(num_envs=n_episodes, variation=check_variation(variation))
    obs, _ = env.reset(seed=int(first_seed), options={"scenario": scenario, "mode": mode})
    rows = [obs]
    for _ in range(n_steps - 1):
        obs, *_ = env.step(np.zeros(n_episodes, dtype=np.int64))
        rows.append(obs)
    env.close()
    return np.stack(rows, axis=1).astype(np.float64)


def fault_free_seeds(variation: str, role: str, n_episodes: int) -> list[int]:
    """Seeds of paper mode's fault-free closed-loop runs of a training ``role`` (``"train"``,
    ``"check"``, ``"density"``)."""
    if check_variation(variation) != "paper":
        raise ValueError(
            "fault_free_seeds is paper mode's; realistic mode trains on the "
            "dc_motor_ranked dataset (baselines.dynamic_nn.ranked)"
        )
    fixed = {
        "train": (CLOSED_LOOP_TRAIN_SEED,),
        "check": (CLOSED_LOOP_CHECK_SEED,),
        "density": DENSITY_SEEDS,
    }[role]
    return list(fixed[:n_episodes])
