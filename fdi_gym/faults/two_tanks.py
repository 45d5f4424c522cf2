"""Fault catalogue of the two-tank plant: messai2005's sensor and actuator faults, plus ours.

Class ids are stable: they are the env's action values and the leaderboard's keys. Append new
classes at the end; never renumber.
"""

from __future__ import annotations

from fdi_gym.faults.catalogue import NOMINAL, FaultCatalogue, FaultClass, Scenario, scenario_table
from fdi_gym.faults.effects import (
    ActuatorStuck,
    ParameterChange,
    SensorBias,
    SensorDrift,
    SensorFreeze,
)
from fdi_gym.plants.two_tanks import TwoTanksPlant
from fdi_gym.plants.variation import REALISTIC

#: messai2005 Tables 2-3: bias sizes (noise sigmas) and onsets (s = steps).
PAPER_BIAS_SIGMAS = (0.5, 0.8, 1.5, 3.0)
PAPER_BIAS_ONSETS = (1000, 2000, 3000)
#: messai2005 Tables 4-7: blocked actuators, blocking values and onsets.
PAPER_STUCK_ACTUATORS = ("P1", "V1", "V3", "V4")
PAPER_STUCK_ONSETS = (300, 500)
#: Onsets of randomly drawn scenarios (inclusive), paper mode: covering every onset the paper
#: uses.
PAPER_RANDOM_ONSET_RANGE = (300, 3000)
#: Realistic mode: >= 600 fault-free steps (s) of the same episode before any onset, the
#: commissioning data -- several fill/drain cycles of the controller and at least one valve
#: test (every 400 s) -- and >= 1400 faulty steps after.
RANDOM_ONSET_RANGE = (600, 3600)
#: Drift horizon: a drift of magnitude m reaches m sigma this many steps after its onset.
DRIFT_HORIZON_STEPS = 1000


def _bias_name(sensor: int, sigmas: float, onset: int) -> str:
    return f"level{sensor}_bias_{sigmas:g}sigma_t{onset}"


def _stuck_name(actuator: str, value: int, onset: int) -> str:
    return f"{actuator}_stuck_at_{value}_t{onset}"


def two_tanks_catalogue(plant: TwoTanksPlant) -> FaultCatalogue:
    """The catalogue for ``plant`` (sizes in sigma follow the plant's sensor noise)."""
    sigma1, sigma2 = plant.sensor_noise_std
    pipe = plant.parameters.pipe_section_m2
    classes: list[FaultClass] = []

    def add(name: str, effect, magnitude_range=(0.0, 0.0), unit="-", description="") -> None:
        classes.append(
            FaultClass(len(classes) + 1, name, effect, magnitude_range, unit, description)
        )

    for sensor, sigma in ((1, sigma1), (2, sigma2)):
        add(
            f"level{sensor}_bias",
            SensorBias(f"level{sensor}_m", scale=sigma),
            (0.5, 3.0),
            "noise sigma",
            f"constant bias on level sensor {sensor}, added upward (messai2005 "
            "gives amplitudes, no sign; the sign is ours)",
        )
    for actuator in PAPER_STUCK_ACTUATORS:
        for value in (0, 1):
            add(
                f"{actuator}_stuck_at_{value}",
                ActuatorStuck(actuator, float(value)),
                description=f"{actuator} blocked {'off/closed' if value == 0 else 'on/open'} "
                "(messai2005)",
            )
    for sensor, sigma in ((1, sigma1), (2, sigma2)):
        add(
            f"level{sensor}_drift",
            SensorDrift(f"level{sensor}_m", scale=sigma, horizon_steps=DRIFT_HORIZON_STEPS),
            (0.5, 3.0),
            f"noise sigma reached {DRIFT_HORIZON_STEPS} s after the onset",
            f"incipient linear drift of level sensor {sensor} (beyond the paper)",
        )
    for sensor in (1, 2):
        add(
            f"level{sensor}_frozen",
            SensorFreeze(f"level{sensor}_m"),
            description=f"level sensor {sensor} repeats its last reading (beyond the paper)",
        )
    add(
        "tank1_leak",
        ParameterChange("leak_section_tank1_m2", scale=pipe, relative=False),
        (0.1, 0.5),
        "fraction of the pipe section A",
        "orifice opens at the bottom of tank 1 (beyond the paper)",
    )

    by_name = {c.name: c for c in classes}
    scenarios = [Scenario(NOMINAL, 0)]
    for sensor in (1, 2):
        for onset in PAPER_BIAS_ONSETS:
            for sigmas in PAPER_BIAS_SIGMAS:
                scenarios.append(
                    Scenario(
                        _bias_name(sensor, sigmas, onset),
                        by_name[f"level{sensor}_bias"].id,
                        onset,
                        sigmas,
                    )
                )
    for actuator in PAPER_STUCK_ACTUATORS:
        for value in (0, 1):
            for onset in PAPER_STUCK_ONSETS:
                scenarios.append(
                    Scenario(
                        _stuck_name(actuator, value, onset),
                        by_name[f"{actuator}_stuck_at_{value}"].id,
                        onset,
                    )
                )
    for sensor in (1, 2):
        for sigmas in (1.0, 3.0):
            scenarios.append(
                Scenario(
                    f"level{sensor}_drift_{sigmas:g}sigma_t1000",
                    by_name[f"level{sensor}_drift"].id,
                    1000,
                    sigmas,
                )
            )
        scenarios.append(
            Scenario(f"level{sensor}_frozen_t1000", by_name[f"level{sensor}_frozen"].id, 1000)
        )
    for fraction in (0.1, 0.3):
        scenarios.append(
            Scenario(f"tank1_leak_{fraction:g}A_t1000", by_name["tank1_leak"].id, 1000, fraction)
        )
    realistic = plant.parameters.variation == REALISTIC
    onsets = RANDOM_ONSET_RANGE if realistic else PAPER_RANDOM_ONSET_RANGE
    return FaultCatalogue(tuple(classes), scenario_table(scenarios), onsets)


#: Names of the scenarios that are cells of messai2005 Tables 2-7 (the paper suite).
PAPER_SCENARIOS: tuple[str, ...] = tuple(
    [_bias_name(s, m, t) for s in (1, 2) for t in PAPER_BIAS_ONSETS for m in PAPER_BIAS_SIGMAS]
    + [
        _stuck_name(a, v, t)
        for a in PAPER_STUCK_ACTUATORS
        for v in (0, 1)
        for t in PAPER_STUCK_ONSETS
    ]
)
