"""Fault catalogue of the DTS200 three-tank rig: leaks, clogged pipes, worn pumps, level-sensor
bias, drift and freeze.

| id | class | effect from the onset on | magnitude (range drawn) |
|---|---|---|---|
| 1-3 | ``tank<i>_leak`` | an orifice of section ``a_Li`` opens in tank i's floor | 0.02..0.12 S_n |
| 4 | ``pipe13_clog`` | the pipe T1 -> T3 passes less: ``az_13 x (1 - m)`` | m = 0.2..0.6 |
| 5 | ``pipe32_clog`` | the pipe T3 -> T2 passes less: ``az_32 x (1 - m)`` | m = 0.2..0.6 |
| 6-7 | ``pump<j>_degradation`` | pump j delivers ``(1 - m)`` of its flow | m = 0.1..0.4 |
| 8-10 | ``level<i>_bias`` | level sensor i reads ``+b`` | b = 0.005..0.03 m |
| 11-13 | ``level<i>_drift`` | level sensor i drifts up by ``m`` per 1000 s | m = 0.005..0.03 m |
| 14-16 | ``level<i>_frozen`` | level sensor i repeats its last report | - |

Tanks are numbered as on the rig (T3 in the middle); level sensors 1 and 2 are in the
control loops, level 3 is not. The reasons for each range are in ``docs/three_tanks.md``.

Onsets of drawn scenarios are uniform in :data:`RANDOM_ONSET_RANGE` = 1000..4000: the first
1000 steps (800 of them scored) are fault-free commissioning for every episode, and the latest
onset leaves its whole detection window (500 steps) and 500 more inside the benchmark zone.
Named scenarios (one or two sizes per class) start at :data:`NAMED_ONSET_STEP`. There is no
paper table for this env (no ``PAPER_SCENARIOS``).

Class ids are stable: they are the env's action values and the leaderboard's keys. Append new
classes at the end; never renumber.
"""

from __future__ import annotations

from fdi_gym.faults.catalogue import NOMINAL, FaultCatalogue, FaultClass, Scenario, scenario_table
from fdi_gym.faults.effects import (
    FaultEffect,
    ParameterChange,
    SensorBias,
    SensorDrift,
    SensorFreeze,
)
from fdi_gym.plants.three_tanks import ThreeTanksPlant

#: Onsets of randomly drawn scenarios (inclusive).
RANDOM_ONSET_RANGE = (1000, 4000)
#: Onset of the named scenarios.
NAMED_ONSET_STEP = 2000
#: A drift of magnitude m reaches m (metres) this many steps after its onset.
DRIFT_HORIZON_STEPS = 1000
#: Tanks (rig numbering) and the pipes between them.
TANKS = (1, 2, 3)
PIPES = ("13", "32")
PUMPS = (1, 2)


def three_tanks_catalogue(plant: ThreeTanksPlant) -> FaultCatalogue:
    """The catalogue for ``plant`` (leak sizes follow its pipe section S_n)."""
    pipe = plant.parameters.pipe_section_m2
    classes: list[FaultClass] = []

    def add(
        name: str,
        effect: FaultEffect,
        magnitude_range: tuple[float, float] = (0.0, 0.0),
        unit: str = "-",
        description: str = "",
    ) -> None:
        classes.append(
            FaultClass(len(classes) + 1, name, effect, magnitude_range, unit, description)
        )

    for tank in TANKS:
        add(
            f"tank{tank}_leak",
            ParameterChange(f"leak_section_tank{tank}_m2", scale=pipe, relative=False),
            (0.02, 0.12),
            "effective leak section / pipe section S_n",
            f"an orifice opens at the bottom of tank {tank}",
        )
    for pipe_name in PIPES:
        add(
            f"pipe{pipe_name}_clog",
            ParameterChange(f"outflow_coefficient_{pipe_name}", scale=-1.0),
            (0.2, 0.6),
            "share of the outflow coefficient lost",
            f"the pipe T{pipe_name[0]} -> T{pipe_name[1]} is partly clogged",
        )
    for pump in PUMPS:
        add(
            f"pump{pump}_degradation",
            ParameterChange(f"pump{pump}_gain", scale=-1.0),
            (0.1, 0.4),
            "share of the pump's flow lost",
            f"pump {pump} delivers less than commanded (gain loss)",
        )
    for tank in TANKS:
        add(
            f"level{tank}_bias",
            SensorBias(f"level{tank}_m"),
            (0.005, 0.03),
            "m",
            f"level sensor {tank} reads too high by a constant offset",
        )
    for tank in TANKS:
        add(
            f"level{tank}_drift",
            SensorDrift(f"level{tank}_m", horizon_steps=DRIFT_HORIZON_STEPS),
            (0.005, 0.03),
            f"m reached {DRIFT_HORIZON_STEPS} s after the onset",
            f"level sensor {tank} drifts upwards linearly",
        )
    for tank in TANKS:
        add(
            f"level{tank}_frozen",
            SensorFreeze(f"level{tank}_m"),
            description=f"level sensor {tank} repeats its last reading",
        )

    by_name = {c.name: c for c in classes}
    onset = NAMED_ONSET_STEP
    scenarios = [Scenario(NOMINAL, 0)]

    def named(class_name: str, magnitude: float, label: str) -> None:
        scenarios.append(
            Scenario(f"{class_name}_{label}_t{onset}", by_name[class_name].id, onset, magnitude)
        )

    for tank in TANKS:
        for fraction in (0.03, 0.1):
            named(f"tank{tank}_leak", fraction, f"{fraction:g}Sn")
    for pipe_name in PIPES:
        for share in (0.3, 0.5):
            named(f"pipe{pipe_name}_clog", share, f"{round(share * 100)}pct")
    for pump in PUMPS:
        for share in (0.15, 0.3):
            named(f"pump{pump}_degradation", share, f"{round(share * 100)}pct")
    for tank in TANKS:
        for size_cm in (1, 2):
            named(f"level{tank}_bias", size_cm / 100, f"{size_cm}cm")
            named(f"level{tank}_drift", size_cm / 100, f"{size_cm}cm")
    for tank in TANKS:
        scenarios.append(
            Scenario(f"level{tank}_frozen_t{onset}", by_name[f"level{tank}_frozen"].id, onset)
        )
    return FaultCatalogue(tuple(classes), scenario_table(scenarios), RANDOM_ONSET_RANGE)
