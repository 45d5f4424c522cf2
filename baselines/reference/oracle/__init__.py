"""PRIVILEGED: the exact-model oracle, the board's ceiling estimate (see
``baselines/reference/README.md``).

It is given the true plant parameters of every episode and runs evaluator-side as trusted code
(``leaderboard/references.py`` marks it privileged: never ranked, never a submission). It sees
the observations and those parameters only (its factory's signature), never the scenario, the
onset or ``info``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from gymnasium import spaces

from baselines.common.plant_modules import plant_modules
from baselines.reference.oracle.core import FaultMode, GLRBankDetector, PlantModel
from fdi_gym.specs import SPECS

__all__ = ["SETTINGS", "SUPPORTED_ENVS", "FaultMode", "GLRBankDetector", "PlantModel", "oracle"]


def plant_module(name: str) -> str:
    """The module of the oracle's model of the plant whose spec is named ``name``: it defines
    ``MODEL`` (a :class:`PlantModel`) and ``SETTINGS``."""
    return f"{__name__}.{name}"


#: Per env, in suite order, found by the plant's spec name (every plant with a module
#: :func:`plant_module`): (model module, GLR threshold, first alarm step, onset spacing, slots,
#: settling steps after the alarm or None), the module's ``SETTINGS``. The thresholds come from
#: ``python -m baselines.reference.oracle.calibrate`` (see its docstring: fault-free calibration
#: episodes for the false-alarm rate, the dev split to choose it).
SETTINGS: dict[str, tuple[Any, ...]] = {
    env_id: (SPECS[env_id].name, *importlib.import_module(module).SETTINGS)
    for env_id, module in plant_modules(plant_module).items()
}
#: The envs of the oracle's row (``leaderboard/references.py`` reads them).
SUPPORTED_ENVS = tuple(SETTINGS)


def make_model(env_id: str, plant_parameters: list[dict[str, Any]]) -> PlantModel:
    """The plant model of ``env_id`` for the rows' true parameters."""
    if env_id not in SETTINGS:
        raise ValueError(f"the oracle supports {list(SETTINGS)} only, not {env_id!r}")
    # Each plant's MODEL: a PlantModel subclass whose constructor takes the rows' parameters.
    model: Callable[[list[dict[str, Any]]], PlantModel] = importlib.import_module(
        plant_module(SETTINGS[env_id][0])
    ).MODEL
    return model(plant_parameters)


def oracle(
    *,
    env_id: str,
    observation_space: spaces.Box,
    action_space: spaces.Discrete,
    plant_parameters: list[dict[str, Any]],
    threshold: float | None = None,
    record: bool = False,
) -> GLRBankDetector:
    """PRIVILEGED factory (``leaderboard.evaluate.run_privileged_chunk``'s signature): the
    oracle for ``env_id`` and the batch rows' true ``plant_parameters`` (one dict per row).
    ``threshold`` overrides the calibrated one (threshold studies); ``record`` keeps the
    statistic of every step."""
    model = make_model(env_id, plant_parameters)
    _, calibrated, first_alarm, spacing, slots, settle = SETTINGS[env_id]
    if observation_space.shape is None or len(observation_space.shape) != 1:
        raise ValueError(
            f"the oracle needs one sample per observation (history=1), got "
            f"shape {observation_space.shape}"
        )
    n_classes = max(cls for mode in model.modes for cls, _, _ in mode.bands)
    if int(action_space.n) <= n_classes:
        raise ValueError(f"expected at least Discrete({n_classes + 1}) actions, got {action_space}")
    return GLRBankDetector(
        model,
        calibrated if threshold is None else threshold,
        first_alarm,
        spacing,
        slots,
        record=record,
        settle_steps=settle,
    )
