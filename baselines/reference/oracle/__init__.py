"""PRIVILEGED: the exact-model oracle, the board's ceiling estimate (see
``baselines/reference/README.md``).

It is given the true plant parameters of every episode and runs evaluator-side as trusted code
(``leaderboard/references.py`` marks it privileged: never ranked, never a submission). It sees
the observations and those parameters only (its factory's signature), never the scenario, the
onset or ``info``.
"""

from __future__ import annotations

from typing import Any

from gymnasium import spaces

from baselines.reference.oracle.core import FaultMode, GLRBankDetector, PlantModel

__all__ = ["SETTINGS", "FaultMode", "GLRBankDetector", "PlantModel", "oracle"]

#: Per env: (model module, GLR threshold, first alarm step, onset spacing, slots, settling
#: steps after the alarm or None). The thresholds come from ``python -m
#: baselines.reference.oracle.calibrate`` (see its docstring: fault-free calibration episodes for
#: the false-alarm rate, the dev split to choose it). The two tanks' settling horizon (100 steps)
#: was chosen on the dev split (``baselines/reference/README.md``).
SETTINGS: dict[str, tuple[str, float, int, int, int, int | None]] = {
    "TwoTanks-Fault-v1": ("two_tanks", 25.0, 100, 10, 52, 100),
    "DCMotor-Fault-v1": ("dc_motor", 25.0, 200, 1, 260, None),
    "ThreeTanks-Fault-v0": ("three_tanks", 25.0, 200, 10, 52, None),
}


def make_model(env_id: str, plant_parameters: list[dict[str, Any]]) -> PlantModel:
    """The plant model of ``env_id`` for the rows' true parameters."""
    if env_id not in SETTINGS:
        raise ValueError(f"the oracle supports {list(SETTINGS)} only, not {env_id!r}")
    name = SETTINGS[env_id][0]
    if name == "two_tanks":
        from baselines.reference.oracle.two_tanks import TwoTanksModel as Model
    elif name == "dc_motor":
        from baselines.reference.oracle.dc_motor import DCMotorModel as Model
    else:
        from baselines.reference.oracle.three_tanks import ThreeTanksModel as Model
    return Model(plant_parameters)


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
