"""The oracle's model of ``ThreeTanks-Fault-v0``: the DTS200 Torricelli model with each episode's
outflow coefficients, pump gains and tank sections
(:meth:`fdi_gym.plants.three_tanks.ThreeTanksPlant.integrate`), driven by the observed pump
commands.

State ``[h1, h2, h3, d1, d2]``: the levels (m) and the pumps' flow ripple (m^3/s), an AR(1)
process whose pole and stationary standard deviation the oracle knows from the plant's
parameters (never its values). Readings: the three levels (sigma 0.002 m).

Fault modes (ids and ranges from :func:`fdi_gym.faults.three_tanks.three_tanks_catalogue`):
each tank's leak (the model's next levels per unit leak section, in units of ``S_n``), each
pipe's clog (per unit share of its coefficient lost), each pump's degradation (per unit share of
its flow lost), each sensor's bias (a step) and drift (a ramp over ``DRIFT_HORIZON_STEPS``), and
the frozen sensors (the rule). A leak and a worn pump of the same tank differ only in how their
loss follows the level and the command: the model gives the exact directions, the data decide.
"""

# The Kalman filter's matrices keep their textbook names (A, H, K, P, Q, R, S).
# ruff: noqa: N806
from __future__ import annotations

from typing import Any

import numpy as np

from baselines.reference.oracle.core import FaultMode, PlantModel
from baselines.reference.oracle.two_tanks import FROZEN_READINGS, plant_from_parameters
from fdi_gym.faults.three_tanks import DRIFT_HORIZON_STEPS, three_tanks_catalogue
from fdi_gym.plants.three_tanks import PARAMETERS, ThreeTanksParameters, ThreeTanksPlant

#: Finite-difference step of the levels (m) and of the ripple (m^3/s) for the Jacobian.
LEVEL_EPS_M = 1e-5
RIPPLE_EPS_M3_S = 1e-7
#: Reference sizes for the fault directions: leak (units of S_n), clog and pump loss (shares).
LEAK_REFERENCE = 0.05
SHARE_REFERENCE = 0.1
#: Process noise left on the levels (m per sample): the model is exact.
LEVEL_PROCESS_STD_M = 2e-6
#: Rig order of the level readings: observation columns 0, 1, 2 are T1, T2, T3; the state's
#: levels follow the same order.
_C13, _C32 = PARAMETERS.index("outflow_coefficient_13"), PARAMETERS.index("outflow_coefficient_32")
_K1, _K2 = PARAMETERS.index("pump1_gain"), PARAMETERS.index("pump2_gain")
_LEAKS = tuple(PARAMETERS.index(f"leak_section_tank{i}_m2") for i in (1, 2, 3))
_SECTIONS = tuple(PARAMETERS.index(f"tank{i}_section_m2") for i in (1, 2, 3))


class ThreeTanksModel(PlantModel):
    """See the module docstring."""

    n_state = 5
    n_reading = 3

    def __init__(self, plant_parameters: list[dict[str, Any]]) -> None:
        plant, physical = plant_from_parameters(
            ThreeTanksPlant, ThreeTanksParameters, plant_parameters
        )
        self.plant, self.physical = plant, physical
        p = plant.parameters
        self.batch = len(physical)
        self.pole = float(np.exp(-p.sample_period_s / p.pump_disturbance_time_s))
        self.ripple_std = p.pump_disturbance_std_m3_s
        self.pump_max = p.pump_flow_max_m3_s
        self.H = np.hstack([np.eye(3), np.zeros((3, 2))])
        self.R = np.eye(3) * p.level_noise_std_m**2
        catalogue = three_tanks_catalogue(plant)
        ids = {name: i for i, name in enumerate(catalogue.class_names)}

        def mode(name: str, enters: str, ramp: int | None = None) -> FaultMode:
            lo, hi = catalogue.fault_class(ids[name]).magnitude_range
            return FaultMode(name, enters, ((ids[name], lo, hi),), ramp)

        self.modes = tuple(
            [mode(f"tank{i}_leak", "state") for i in (1, 2, 3)]
            + [mode(f"pipe{j}_clog", "state") for j in ("13", "32")]
            + [mode(f"pump{j}_degradation", "state") for j in (1, 2)]
            + [mode(f"level{i}_bias", "reading") for i in (1, 2, 3)]
            + [mode(f"level{i}_drift", "reading", DRIFT_HORIZON_STEPS) for i in (1, 2, 3)]
        )
        self.frozen_ids = np.array([ids[f"level{i}_frozen"] for i in (1, 2, 3)])
        pipe = p.pipe_section_m2
        self.variants = []
        for column in _LEAKS:
            variant = physical.copy()
            variant[:, column] += LEAK_REFERENCE * pipe
            self.variants.append((variant, LEAK_REFERENCE))
        for column in (_C13, _C32):
            variant = physical.copy()
            variant[:, column] *= 1.0 - SHARE_REFERENCE
            self.variants.append((variant, SHARE_REFERENCE))

    def reading_of(self, j: int) -> int:
        return j % 3  # bias 1, 2, 3, drift 1, 2, 3

    def readings(self, observation: np.ndarray) -> np.ndarray:
        return observation[:, :3]

    def start(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        b = len(observation)
        x = np.zeros((b, 5))
        x[:, :3] = observation[:, :3]
        P = np.zeros((b, 5, 5))
        for i in range(3):
            P[:, i, i] = self.R[i, i]
        P[:, 3, 3] = P[:, 4, 4] = self.ripple_std**2
        return x, P

    def _inflow(self, command: np.ndarray, ripple: np.ndarray, physical: np.ndarray) -> np.ndarray:
        gains = physical[:, [_K1, _K2]]
        return np.maximum(gains * command + ripple, 0.0)

    def transition(
        self, x: np.ndarray, observation: np.ndarray, step: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        b = len(x)
        level = np.clip(x[:, :3], 0.0, self.plant.parameters.tank_height_m)
        ripple = x[:, 3:5]
        command = observation[:, 3:5]
        inflow = self._inflow(command, ripple, self.physical)
        levels, inflows, physicals = [level], [inflow], [self.physical]
        for i in range(3):  # the Jacobian in the levels
            levels.append(level + LEVEL_EPS_M * np.eye(3)[i])
            inflows.append(inflow)
            physicals.append(self.physical)
        for j in range(2):  # ... and in the ripple
            levels.append(level)
            bumped = ripple.copy()
            bumped[:, j] += RIPPLE_EPS_M3_S
            inflows.append(self._inflow(command, bumped, self.physical))
            physicals.append(self.physical)
        for variant, _ in self.variants:  # leaks and clogs
            levels.append(level)
            inflows.append(inflow)
            physicals.append(variant)
        for j in range(2):  # worn pumps
            worn = inflow.copy()
            worn[:, j] = np.maximum(
                self.physical[:, _K1 + j] * (1.0 - SHARE_REFERENCE) * command[:, j] + ripple[:, j],
                0.0,
            )
            levels.append(level)
            inflows.append(worn)
            physicals.append(self.physical)
        n_var = len(levels)
        out = self.plant.integrate(
            np.concatenate(levels), np.concatenate(inflows), np.concatenate(physicals)
        ).reshape(n_var, b, 3)
        base = out[0]
        x_next = np.empty_like(x)
        x_next[:, :3] = base
        x_next[:, 3:5] = self.pole * ripple
        A = np.zeros((b, 5, 5))
        for i in range(3):
            A[:, :3, i] = (out[1 + i] - base) / LEVEL_EPS_M
        for j in range(2):
            A[:, :3, 3 + j] = (out[4 + j] - base) / RIPPLE_EPS_M3_S
        A[:, 3, 3] = A[:, 4, 4] = self.pole
        Q = np.zeros((b, 5, 5))
        for i in range(3):
            Q[:, i, i] = LEVEL_PROCESS_STD_M**2
        Q[:, 3, 3] = Q[:, 4, 4] = self.ripple_std**2 * (1.0 - self.pole**2)
        directions = np.zeros((b, 5, 7))
        first = 6
        for m, (_, reference) in enumerate(self.variants):
            directions[:, :3, m] = (out[first + m] - base) / reference
        for j in range(2):
            directions[:, :3, 5 + j] = (out[first + 5 + j] - base) / SHARE_REFERENCE
        return x_next, A, Q, directions

    def rules(
        self, observation: np.ndarray, previous: np.ndarray | None, memory: dict[str, Any]
    ) -> np.ndarray:
        """A level sensor whose reading repeats bit for bit ``FROZEN_READINGS`` times is
        frozen (the lowest-numbered sensor first)."""
        b = len(observation)
        same = memory.setdefault("same", np.zeros((b, 3), dtype=np.int64))
        if previous is not None:
            same[:] = np.where(observation[:, :3] == previous[:, :3], same + 1, 0)
        frozen = same >= FROZEN_READINGS - 1
        return np.where(frozen.any(axis=1), self.frozen_ids[np.argmax(frozen, axis=1)], 0)


#: What :mod:`baselines.reference.oracle` finds by the plant's spec name: the model, and the
#: settings (GLR threshold, first alarm step, onset spacing, slots, settling steps after the
#: alarm or None; the threshold from ``python -m baselines.reference.oracle.calibrate``).
MODEL = ThreeTanksModel
SETTINGS: tuple[float, int, int, int, int | None] = (25.0, 200, 10, 52, None)
#: The parameters the non-privileged ``ekf-glr`` row estimates in its fault-free adaptation
#: period (:data:`baselines.reference.ekf_glr.ESTIMATED`).
ESTIMATED = (
    "outflow_coefficient_13",
    "outflow_coefficient_32",
    "outflow_coefficient_20",
    "pump1_gain",
    "pump2_gain",
)


def parameter_spread(plant: ThreeTanksPlant) -> np.ndarray:
    """The relative tolerance band of every parameter, for ``ekf-glr``: the three tanks' bands
    live in its parameters (:class:`~fdi_gym.plants.three_tanks.ThreeTanksParameters`)."""
    p = plant.parameters
    names = list(plant.parameter_names)
    spread = np.zeros(len(names))
    for i, name in enumerate(names):
        if name.startswith("outflow_coefficient"):
            spread[i] = p.coefficient_spread
        elif name.startswith("pump") and name.endswith("_gain"):
            spread[i] = p.pump_gain_spread
        elif name.endswith("_section_m2") and name.startswith("tank"):
            spread[i] = p.section_spread
    return spread
