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
pair larger); it cannot tell the sign, so "+ first" is a reading, not a fact (docs/dc_motor.md
shows that under the current drive the "-" of each pair moves C_m more, which fits a "-
first" reading better; the order here is kept until the reproduction report decides it). The
named scenarios ``f11`` ... ``f24`` start at sample 2000, as Table 2's t_dt column implies, with
the paper's sizes.

Sizes of drawn scenarios. Paper mode: each class its paper size. Realistic mode: each class a
band of sizes around its paper size, the bands of one signal and sign tiling a range without
overlap (boundaries at the geometric means of neighbouring paper sizes): tachometer gain
changes 2-7.1 % (the 5 % classes), 7.1-15.8 % (10 %), 15.8-25 % (25 %); torque changes
10-28.3 % (20 %), 28.3-40 % (40 %). A class is still "the 10 % tachometer fault" and its
neighbours are told apart by size, so a detector must estimate the size to isolate; the band
edges are where two classes meet (:data:`REALISTIC_SIZE_BANDS`).

Beyond the paper: ``torque_constant_drift`` (class 11, incipient: the torque constant Km, and
with it the back-EMF constant, falls linearly, e.g. a weakening magnet) and
``tachometer_dropout`` (class 12, intermittent: the tachometer signal drops to 0 V for 3 samples
every 200, e.g. a loose brush contact; the controller reacts to each dropout).

Class ids are stable: they are the env's action values and the leaderboard's keys. Append new
classes at the end; never renumber.
"""

from __future__ import annotations

import math

from fdi_gym.faults.catalogue import NOMINAL, FaultCatalogue, FaultClass, Scenario, scenario_table
from fdi_gym.faults.effects import FaultEffect, ParameterChange, SensorDropout, SensorGain
from fdi_gym.plants.dc_motor import DCMotorPlant
from fdi_gym.plants.variation import REALISTIC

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
#: Realistic mode: the band of relative sizes (absolute values) of each paper size, by signal.
REALISTIC_SIZE_BANDS: dict[str, dict[float, tuple[float, float]]] = {
    "tachometer": {
        0.05: (0.02, math.sqrt(0.05 * 0.10)),
        0.10: (math.sqrt(0.05 * 0.10), math.sqrt(0.10 * 0.25)),
        0.25: (math.sqrt(0.10 * 0.25), 0.25),
    },
    "torque": {0.20: (0.10, math.sqrt(0.20 * 0.40)), 0.40: (math.sqrt(0.20 * 0.40), 0.40)},
}
#: Onset of the paper scenarios (patan2007 Table 2: t_dt counted from sample 2000).
PAPER_ONSET_STEP = 2000
#: Onsets of randomly drawn scenarios (inclusive), paper mode: after the start-up transient
#: (ramp 1 s, settled by ~1.5 s = 150 steps) and the benchmark start t_on = 200, with >= 300
#: fault-free scored steps before and >= 2000 faulty steps after.
PAPER_RANDOM_ONSET_RANGE = (500, 3000)
#: Realistic mode: >= 1000 fault-free steps (10 s) of the same episode before any onset, the
#: commissioning data -- about one set-point change and 2-5 load steps (holds 4-12 s and
#: 2-10 s) -- and >= 1500 faulty steps after.
RANDOM_ONSET_RANGE = (1000, 3500)
#: Km drift: a drift of magnitude m has lowered Km by m x 100 % this many steps after the onset.
DRIFT_HORIZON_STEPS = 2000
#: Tachometer dropout pattern: reads 0 V for DROPOUT_DURATION of every DROPOUT_PERIOD steps.
DROPOUT_PERIOD_STEPS = 200
DROPOUT_DURATION_STEPS = 3


def _class_name(paper_name: str, signal: str, change: float) -> str:
    direction = "plus" if change > 0 else "minus"
    return f"{paper_name}_{signal}_{direction}{round(abs(change) * 100)}pct"


def dc_motor_catalogue(plant: DCMotorPlant) -> FaultCatalogue:
    """The catalogue for ``plant``: sizes relative (none depends on its parameters), drawn
    from the bands of :data:`REALISTIC_SIZE_BANDS` in realistic mode, the paper's in paper
    mode."""
    realistic = plant.parameters.variation == REALISTIC
    classes: list[FaultClass] = []

    def add(name: str, effect, magnitude_range=(0.0, 0.0), unit="-", description="") -> None:
        classes.append(
            FaultClass(len(classes) + 1, name, effect, magnitude_range, unit, description)
        )

    for paper_name, signal, change in PAPER_FAULTS:
        effect: FaultEffect
        if signal == "tachometer":
            effect = SensorGain("tachometer_V")
            what = f"tachometer reads {abs(change):.0%} {'high' if change > 0 else 'low'}"
        else:
            effect = ParameterChange("torque_gain")
            what = f"motor torque {abs(change):.0%} {'higher' if change > 0 else 'lower'}"
        sizes = (change, change)
        if realistic:
            low, high = REALISTIC_SIZE_BANDS[signal][abs(change)]
            sizes = (low, high) if change > 0 else (-high, -low)
            what = (
                f"tachometer reads {low:.1%}-{high:.1%} {'high' if change > 0 else 'low'}"
                if signal == "tachometer"
                else f"motor torque {low:.1%}-{high:.1%} {'higher' if change > 0 else 'lower'}"
            )
        add(
            _class_name(paper_name, signal, change),
            effect,
            sizes,
            "relative change",
            f"{what} (patan2007 {paper_name}, size {change:+.0%})",
        )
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
    add(
        "tachometer_dropout",
        SensorDropout("tachometer_V", DROPOUT_PERIOD_STEPS, DROPOUT_DURATION_STEPS, 0.0),
        description=f"tachometer reads 0 V for {DROPOUT_DURATION_STEPS} of every "
        f"{DROPOUT_PERIOD_STEPS} steps (beyond the paper)",
    )

    scenarios = [Scenario(NOMINAL, 0)]
    for class_id, (paper_name, _, change) in enumerate(PAPER_FAULTS, start=1):
        scenarios.append(Scenario(paper_name, class_id, PAPER_ONSET_STEP, change))
    drift_id, dropout_id = len(PAPER_FAULTS) + 1, len(PAPER_FAULTS) + 2
    for loss in (0.1, 0.3):
        scenarios.append(
            Scenario(
                f"torque_constant_drift_{loss:g}_t{PAPER_ONSET_STEP}",
                drift_id,
                PAPER_ONSET_STEP,
                loss,
            )
        )
    scenarios.append(
        Scenario(f"tachometer_dropout_t{PAPER_ONSET_STEP}", dropout_id, PAPER_ONSET_STEP)
    )
    onsets = RANDOM_ONSET_RANGE if realistic else PAPER_RANDOM_ONSET_RANGE
    return FaultCatalogue(tuple(classes), scenario_table(scenarios), onsets)


#: Names of the scenarios that are patan2007's faults (Table 2), onset at sample 2000.
PAPER_SCENARIOS: tuple[str, ...] = tuple(name for name, _, _ in PAPER_FAULTS)
