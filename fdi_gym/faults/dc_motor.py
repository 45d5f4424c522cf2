"""Fault catalogue of the DC motor rig: patan2007's ten faults f11-f24, plus two of ours.

patan2007 §6.2: "f1i - tachometer faults were simulated by increasing/decreasing rotational
speed by +-25 %, +-10 % and +-5 %; f2i - mechanical faults were simulated by increasing/
decreasing motor torque by +-40 %, +-20 %." We read the numbering in the order of that sentence,
the "+" of each pair first:

| fault | class id | what changes from the onset on |
|-------|----------|--------------------------------|
| f11 | 1 | tachometer reads 25 % high (gain x 1.25) |
| f12 | 2 | tachometer reads 25 % low (x 0.75) |
| f13 | 3 | tachometer reads 10 % high (x 1.10) |
| f14 | 4 | tachometer reads 10 % low (x 0.90) |
| f15 | 5 | tachometer reads 5 % high (x 1.05) |
| f16 | 6 | tachometer reads 5 % low (x 0.95) |
| f21 | 7 | motor torque 40 % higher (torque gain 1.4) |
| f22 | 8 | motor torque 40 % lower (0.6) |
| f23 | 9 | motor torque 20 % higher (1.2) |
| f24 | 10 | motor torque 20 % lower (0.8) |

Table 2 supports the size grouping (fault sizes s: f11/f12 19.5/12.6, f13/f14 5.8/5.5,
f15/f16 4.1/1.5, f21/f22 52.7/29.2, f23/f24 27.3/14.6: the pairs share a size, the first of each
pair larger); it cannot tell the sign, so "+ first" is a reading, not a fact. Each paper fault
is its own class with its paper size (the classes differ only by sign and size, so a size range
would blur them); the named scenarios ``f11`` ... ``f24`` start at sample 2000, as Table 2's
t_dt column implies.

Beyond the paper: ``torque_constant_drift`` (class 11, incipient: the torque constant Km, and
with it the back-EMF constant, falls linearly, e.g. a weakening magnet) and
``tachometer_dropout`` (class 12, intermittent: the tachometer signal drops to 0 V for 3 samples
every 200, e.g. a loose brush contact; the controller reacts to each dropout).

Class ids are stable: they are the env's action values and the leaderboard's keys. Append new
classes at the end; never renumber.
"""

from __future__ import annotations

from fdi_gym.faults.catalogue import NOMINAL, FaultCatalogue, FaultClass, Scenario, scenario_table
from fdi_gym.faults.effects import ParameterChange, SensorDropout, SensorGain
from fdi_gym.plants.dc_motor import DCMotorPlant

#: patan2007 §6.2 faults in paper order: (name, signal, relative change).
PAPER_FAULTS: tuple[tuple[str, str, float], ...] = (
    ("f11", "tachometer", +0.25),
    ("f12", "tachometer", -0.25),
    ("f13", "tachometer", +0.10),
    ("f14", "tachometer", -0.10),
    ("f15", "tachometer", +0.05),
    ("f16", "tachometer", -0.05),
    ("f21", "torque", +0.40),
    ("f22", "torque", -0.40),
    ("f23", "torque", +0.20),
    ("f24", "torque", -0.20),
)
#: Onset of the paper scenarios (patan2007 Table 2: t_dt counted from sample 2000).
PAPER_ONSET_STEP = 2000
#: Onsets of randomly drawn scenarios (inclusive): after the start-up transient (ramp 1 s,
#: settled by ~1.5 s = 150 steps) and the benchmark start t_on = 200, with >= 300 fault-free
#: scored steps before and >= 2000 faulty steps after.
RANDOM_ONSET_RANGE = (500, 3000)
#: Km drift: a drift of magnitude m has lowered Km by m x 100 % this many steps after the onset.
DRIFT_HORIZON_STEPS = 2000
#: Tachometer dropout pattern: reads 0 V for DROPOUT_DURATION of every DROPOUT_PERIOD steps.
DROPOUT_PERIOD_STEPS = 200
DROPOUT_DURATION_STEPS = 3


def _class_name(paper_name: str, signal: str, change: float) -> str:
    direction = "plus" if change > 0 else "minus"
    return f"{paper_name}_{signal}_{direction}{round(abs(change) * 100)}pct"


def dc_motor_catalogue(plant: DCMotorPlant) -> FaultCatalogue:
    """The catalogue for ``plant`` (no size depends on the plant's parameters: all relative)."""
    del plant  # same signature as the other catalogues; every size here is relative
    classes: list[FaultClass] = []

    def add(name: str, effect, magnitude_range=(0.0, 0.0), unit="-", description="") -> None:
        classes.append(
            FaultClass(len(classes) + 1, name, effect, magnitude_range, unit, description)
        )

    for paper_name, signal, change in PAPER_FAULTS:
        if signal == "tachometer":
            effect = SensorGain("tachometer_V")
            what = f"tachometer reads {abs(change):.0%} {'high' if change > 0 else 'low'}"
        else:
            effect = ParameterChange("torque_gain")
            what = f"motor torque {abs(change):.0%} {'higher' if change > 0 else 'lower'}"
        add(_class_name(paper_name, signal, change), effect, (change, change),
            "relative change", f"{what} (patan2007 {paper_name})")  # fmt: skip
    drift = ParameterChange(
        "torque_constant_nm_per_amp", scale=-1.0, horizon_steps=DRIFT_HORIZON_STEPS
    )
    add(
        "torque_constant_drift",
        drift,
        (0.1, 0.3),
        f"fraction of Km lost {DRIFT_HORIZON_STEPS} steps after the onset",
        "incipient linear loss of the torque and back-EMF constant (beyond the paper)",
    )
    add("tachometer_dropout",
        SensorDropout("tachometer_V", DROPOUT_PERIOD_STEPS, DROPOUT_DURATION_STEPS, 0.0),
        description=f"tachometer reads 0 V for {DROPOUT_DURATION_STEPS} of every "
                    f"{DROPOUT_PERIOD_STEPS} steps (beyond the paper)")  # fmt: skip

    scenarios = [Scenario(NOMINAL, 0)]
    for class_id, (paper_name, _, change) in enumerate(PAPER_FAULTS, start=1):
        scenarios.append(Scenario(paper_name, class_id, PAPER_ONSET_STEP, change))
    drift_id, dropout_id = len(PAPER_FAULTS) + 1, len(PAPER_FAULTS) + 2
    for loss in (0.1, 0.3):
        scenarios.append(Scenario(f"torque_constant_drift_{loss:g}_t{PAPER_ONSET_STEP}",
                                  drift_id, PAPER_ONSET_STEP, loss))  # fmt: skip
    scenarios.append(Scenario(f"tachometer_dropout_t{PAPER_ONSET_STEP}", dropout_id,
                              PAPER_ONSET_STEP))  # fmt: skip
    return FaultCatalogue(tuple(classes), scenario_table(scenarios), RANDOM_ONSET_RANGE)


#: Names of the scenarios that are patan2007's faults (Table 2), onset at sample 2000.
PAPER_SCENARIOS: tuple[str, ...] = tuple(name for name, _, _ in PAPER_FAULTS)
