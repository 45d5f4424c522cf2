"""What a privileged (ceiling) reference is given besides its observations: the true plant
parameters of every episode. The evaluator (``leaderboard.evaluate.run_privileged_chunk``) and
the oracle's own threshold study (``baselines.reference.oracle.calibrate``) both build them here.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from gymnasium.utils.seeding import np_random

from fdi_gym.plants.base import Plant

__all__ = ["ENV_PARAMETERS_KEY", "episode_parameters", "seeded_parameters"]

#: Key of each row holding the env's parameter dataclass as configured (its nominal values).
ENV_PARAMETERS_KEY = "env_parameters"


def episode_parameters(plant: Plant, parameters: np.ndarray) -> list[dict[str, Any]]:
    """One dict per batch row: the plant's parameter dataclass as a dict, with the row's own
    fault-free values of ``plant.parameter_names`` (``parameters`` ``(n_parameters, B)``, as
    drawn per episode by ``Plant.episode_parameters``; ``BatchSimulation.parameters``), and
    under :data:`ENV_PARAMETERS_KEY` the dataclass as the env has it. Both, because some plants
    name a drawn parameter like its nominal field (the DC motor's
    ``torque_constant_nm_per_amp``, the three tanks' ``outflow_coefficient_13``): the row's value
    replaces the field at the top level, while the plant's constants (e.g. M2's brake constant,
    the controller's nominal tachometer gain) are the nominal field's."""
    fixed = dataclasses.asdict(plant.parameters)
    names = plant.parameter_names
    values = np.asarray(parameters, dtype=np.float64)
    if values.ndim != 2 or values.shape[0] != len(names):
        raise ValueError(f"parameters must have shape ({len(names)}, B), got {values.shape}")
    return [
        {
            **fixed,
            **{name: float(values[i, row]) for i, name in enumerate(names)},
            ENV_PARAMETERS_KEY: dict(fixed),
        }
        for row in range(values.shape[1])
    ]


def seeded_parameters(plant: Plant, seeds: Any) -> list[dict[str, Any]]:
    """:func:`episode_parameters` of the episodes seeded ``seeds`` (one per row), without
    simulating them: an episode's parameters are the first draw of its generator
    (:meth:`fdi_gym.simulation.BatchSimulation.reset_rows`), whatever its scenario, so trusted
    training code can give a privileged detector's training, calibration and dev episodes the
    parameters the evaluator gives it (``tests/test_privileged_training.py`` checks they are
    the simulation's)."""
    rows = [plant.episode_parameters(np_random(int(seed))[0]) for seed in seeds]
    values = np.stack(rows, axis=1) if rows else np.empty((len(plant.parameter_names), 0))
    return episode_parameters(plant, values)
