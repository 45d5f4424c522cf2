"""Fault classes, scenarios and the per-plant catalogue that names them.

* A :class:`FaultClass` is what a detector must isolate: a stable integer id (``0`` is reserved
  for "no fault"), a name, one :class:`~fdi_gym.faults.effects.FaultEffect`, and the range its
  magnitude is drawn from when the env draws a scenario at random.
* A :class:`Scenario` is one concrete episode schedule: a class, an onset step and a magnitude.
  ``nominal`` is the fault-free scenario.
* A :class:`FaultCatalogue` holds a plant's classes and its named scenarios (the papers' table
  cells and ours), and draws random scenarios from an env's ``np_random``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fdi_gym.faults.effects import FaultEffect
from fdi_gym.faults.program import FaultProgram

NOMINAL = "nominal"


@dataclass(frozen=True)
class FaultClass:
    """One isolable fault class.

    Attributes:
        id: stable class id >= 1; the action that declares this class.
        name: stable, identifier-like name.
        effect: what the fault does.
        magnitude_range: ``(low, high)`` of the magnitude drawn for random scenarios
            (``low == high`` for classes without a size).
        magnitude_unit: what a magnitude of 1 means, for docs and reports.
        description: one sentence for humans.
    """

    id: int
    name: str
    effect: FaultEffect
    magnitude_range: tuple[float, float] = (0.0, 0.0)
    magnitude_unit: str = "-"
    description: str = ""

    def __post_init__(self) -> None:
        if self.id < 1:
            raise ValueError(f"fault class ids start at 1 (0 means no fault), got {self.id}")
        low, high = self.magnitude_range
        if low > high:
            raise ValueError(f"{self.name}: magnitude_range low > high: {self.magnitude_range}")

    def program(self, program: FaultProgram, row: int, onset_step: int, magnitude: float) -> None:
        """Write this fault, from ``onset_step`` on, into row ``row`` of ``program``."""
        self.effect.write(program, row, magnitude)
        program.onset_step[row] = onset_step


@dataclass(frozen=True)
class Scenario:
    """One episode's ground truth schedule. ``fault_class == 0`` is the fault-free scenario,
    whose ``onset_step`` is -1 and ``magnitude`` 0."""

    name: str
    fault_class: int
    onset_step: int = -1
    magnitude: float = 0.0

    @property
    def truth_onset_step(self) -> int:
        """The onset step as the ground truth reports it (``info``, datasets): the first faulty
        step ``t_from``, -1 for a fault-free scenario whatever its ``onset_step`` says."""
        return int(self.onset_step) if self.fault_class else -1


def active_class(fault_class: Any, onset_step: Any, step: Any) -> Any:
    """The true class at ``step``: ``fault_class`` from ``onset_step`` on, 0 before it (and
    always 0 for fault-free episodes). The one statement of the rule: works elementwise on numpy
    arrays (broadcasting; int64 out) and on Python ints (int out, no numpy call: the single env
    evaluates it every step)."""
    return fault_class * (step >= onset_step)


@dataclass(frozen=True)
class FaultCatalogue:
    """A plant's fault classes and named scenarios.

    Attributes:
        classes: the fault classes, ids ``1..n`` without gaps (so ``Discrete(1 + n)`` fits).
        scenarios: named scenarios by name, ``nominal`` included.
        onset_range: inclusive ``(first, last)`` onset step of randomly drawn scenarios.
    """

    classes: tuple[FaultClass, ...]
    scenarios: Mapping[str, Scenario]
    onset_range: tuple[int, int]
    _by_id: dict[int, FaultClass] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        ids = [c.id for c in self.classes]
        if ids != list(range(1, len(ids) + 1)):
            raise ValueError(f"fault class ids must be 1..n in order, got {ids}")
        names = [c.name for c in self.classes]
        if len(set(names)) != len(names) or NOMINAL in names:
            raise ValueError(f"fault class names must be unique and not {NOMINAL!r}: {names}")
        if NOMINAL not in self.scenarios:
            raise ValueError(f"a catalogue needs a {NOMINAL!r} scenario")
        for name, scenario in self.scenarios.items():
            if name != scenario.name:
                raise ValueError(f"scenario registered as {name!r} is named {scenario.name!r}")
            if not 0 <= scenario.fault_class <= len(self.classes):
                raise ValueError(f"scenario {name!r} has unknown class {scenario.fault_class}")
        first, last = self.onset_range
        if not 0 <= first <= last:
            raise ValueError(f"onset_range must satisfy 0 <= first <= last, got {self.onset_range}")
        object.__setattr__(self, "_by_id", {c.id: c for c in self.classes})

    @property
    def n_classes(self) -> int:
        """Number of fault classes (excluding "no fault")."""
        return len(self.classes)

    @property
    def class_names(self) -> tuple[str, ...]:
        """Class names by id: index 0 is ``nominal``."""
        return (NOMINAL, *(c.name for c in self.classes))

    def fault_class(self, class_id: int) -> FaultClass:
        return self._by_id[class_id]

    def scenario(self, name: str) -> Scenario:
        """The named scenario; an unknown name raises an error listing the valid ones."""
        try:
            return self.scenarios[name]
        except (KeyError, TypeError):
            valid = ", ".join(sorted(self.scenarios))
            raise ValueError(f"unknown scenario {name!r}; valid scenarios are: {valid}") from None

    def draw(self, rng: np.random.Generator, nominal_probability: float) -> Scenario:
        """Draw a scenario: ``nominal`` with ``nominal_probability``, otherwise a class uniformly,
        an onset uniformly in :attr:`onset_range` and a magnitude uniformly in the class's
        range. Always consumes the same number of draws from ``rng``, so that what follows in
        the episode does not depend on which branch was taken."""
        u_nominal, u_class, u_onset, u_magnitude = rng.random(4)
        if u_nominal < nominal_probability:
            return self.scenarios[NOMINAL]
        fault = self.classes[min(int(u_class * self.n_classes), self.n_classes - 1)]
        return self.fault_scenario(fault.id, u_onset, u_magnitude)

    def fault_scenario(self, class_id: int, u_onset: float, u_magnitude: float) -> Scenario:
        """The scenario of class ``class_id`` whose onset and magnitude lie at the fractions
        ``u_onset``, ``u_magnitude`` in ``[0, 1)`` of :attr:`onset_range` (integer steps,
        uniform) and of the class's magnitude range; named after its class, onset and size."""
        fault = self.fault_class(class_id)
        first, last = self.onset_range
        onset = first + min(int(u_onset * (last - first + 1)), last - first)
        low, high = fault.magnitude_range
        magnitude = float(low + (high - low) * u_magnitude)
        name = f"{fault.name}:onset={onset}"
        if high > low:
            name += f":magnitude={magnitude:.4g}"
        return Scenario(name, fault.id, onset, magnitude)

    def program(self, program: FaultProgram, row: int, scenario: Scenario) -> None:
        """Clear ``row`` and program ``scenario`` into it."""
        program.clear([row])
        if scenario.fault_class:
            self.fault_class(scenario.fault_class).program(
                program, row, scenario.onset_step, scenario.magnitude
            )

    def markdown_table(self) -> str:
        """The class table, for docstrings and reports."""
        lines = [
            "| id | name | what happens from the onset on | magnitude (range drawn) |",
            "|---|---|---|---|",
            "| 0 | nominal | no fault | - |",
        ]
        for c in self.classes:
            low, high = c.magnitude_range
            if high > low:
                size = f"{low:g}..{high:g} ({c.magnitude_unit})"
            else:
                size = f"{low:+g} ({c.magnitude_unit})" if low else "-"
            lines.append(f"| {c.id} | {c.name} | {c.description or c.effect.describe()} | {size} |")
        return "\n".join(lines)


def scenario_table(scenarios: Iterable[Scenario]) -> dict[str, Scenario]:
    """Index scenarios by name, refusing duplicates."""
    table: dict[str, Scenario] = {}
    for scenario in scenarios:
        if scenario.name in table:
            raise ValueError(f"duplicate scenario name {scenario.name!r}")
        table[scenario.name] = scenario
    return table


def seeded_scenario(catalogue: FaultCatalogue, seed: int, fault_class: int) -> Scenario:
    """The scenario of an episode of class ``fault_class`` with seed ``seed``, drawn as the
    official splits draw theirs (:func:`fdi_gym.benchmark.splits.draw_scenario`, which calls
    this; the ranked training datasets too): ``nominal`` for class 0, else the onset and the
    magnitude from the two uniforms of ``default_rng([seed, 1])``."""
    if fault_class == 0:
        return catalogue.scenario("nominal")
    u_onset, u_magnitude = np.random.default_rng([seed, 1]).random(2)
    return catalogue.fault_scenario(fault_class, u_onset, u_magnitude)
