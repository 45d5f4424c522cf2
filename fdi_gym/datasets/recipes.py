"""The datasets the papers train on, as recipes: which plant, scenarios, reset options, length.

Each recipe is versioned: a change to what a recipe generates (not to how it is stored) bumps
its ``version``, which is part of the file name (``<name>-v<version>.npz``). The papers'
recipes run their plant's paper-faithful mode (``Recipe.variation``); the DC motor's are
version 2 since its current-commanded drive (v1 of the env), the two tanks' paper mode is v0's
plant unchanged.

The ``*_ranked`` recipes are the ranked envs' own training data (``variation="realistic"``,
``drawn=True``): every class, fault-free included, ``episodes_per_scenario`` times, each
episode's onset and magnitude drawn exactly as the official splits draw them
(:func:`fdi_gym.benchmark.splits.draw_scenario`), on the dataset's own seeds. Those seeds
(``numpy.random.SeedSequence(seed)``, 32 bits) are disjoint from the splits' and the
calibration episodes' (63-bit hashes; ``tests/test_datasets_ranked.py`` checks dev and
calibration).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from fdi_gym.faults.catalogue import NOMINAL
from fdi_gym.specs import SPECS, PlantSpec

#: The plants recipes may name (``Recipe.plant``): every spec of the suite, by its short name.
PLANTS: dict[str, PlantSpec] = {spec.name: spec for spec in SPECS.values()}


@dataclass(frozen=True)
class Recipe:
    """One dataset: ``n_episodes`` episodes of ``n_steps`` steps of one plant.

    ``scenarios`` lists the scenario names, each run ``episodes_per_scenario`` times (the CLI
    may change that count for the recipes marked ``per_scenario``); ``None`` means every
    scenario of the plant's catalogue, ``nominal`` first. ``options`` are the reset options
    of every episode. ``splits`` name step ranges ``[start, stop)`` of every episode.
    """

    name: str
    version: int
    #: A key of :data:`PLANTS` (a spec's ``name``).
    plant: str
    description: str
    source: str
    n_steps: int
    scenarios: tuple[str, ...] | None = (NOMINAL,)
    episodes_per_scenario: int = 1
    per_scenario: bool = False
    options: dict[str, Any] = field(default_factory=dict)
    splits: dict[str, tuple[int, int]] = field(default_factory=dict)
    #: The plant's variation mode (:mod:`fdi_gym.plants.variation`): the papers' data sets
    #: come from the papers' fixed plants.
    variation: str = "paper"
    #: Episodes drawn like the official splits' (one class per ``episodes_per_scenario``
    #: block, onset and magnitude from the episode seed) instead of the named scenarios;
    #: ``scenarios`` is then ignored.
    drawn: bool = False


RECIPES: dict[str, Recipe] = {
    recipe.name: recipe
    for recipe in (
        Recipe(
            "two_tanks_identification",
            1,
            "two_tanks",
            "fault-free identification set: one closed-loop run from h1 = h2 = 0 m, level "
            "noise sigma = 0.01 m",
            "messai2005 §IV (N = 5000 samples, sampling period 1 s)",
            5000,
            options={"initial_level_m": (0.0, 0.0)},
        ),
        Recipe(
            "two_tanks_validation",
            1,
            "two_tanks",
            "fault-free validation set: one closed-loop run from h1 = h2 = 1 m, level noise "
            "sigma = 0.01 m",
            "messai2005 §IV (N = 5000 samples, sampling period 1 s)",
            5000,
            options={"initial_level_m": (1.0, 1.0)},
        ),
        Recipe(
            "two_tanks_faults",
            1,
            "two_tanks",
            "labeled fault set: every named scenario of TwoTanks-Fault-Paper-v1 (nominal, the "
            "40 cells of messai2005 Tables 2-7, ours), from h1 = h2 = 0.5 m",
            "messai2005 Tables 2-7; fdi_gym.faults.two_tanks",
            5000,
            scenarios=None,
            per_scenario=True,
        ),
        Recipe(
            "dc_motor_open_loop",
            2,
            "dc_motor",
            "open-loop identification set: input eq. (27) from rest, 2000 samples; the first "
            "1000 are the learning set, the next 1000 the testing set",
            "patan2007 §6.1 (eq. 27, 1000 learning + 1000 testing samples)",
            2000,
            options={"mode": "open_loop"},
            splits={"learning": (0, 1000), "testing": (1000, 2000)},
        ),
        Recipe(
            "dc_motor_closed_loop",
            2,
            "dc_motor",
            "fault-free closed-loop set: 20 runs of 5000 samples (100000 samples, the length "
            "of the paper's density-shaping training), PI control at 2000 rpm",
            "patan2007 §6 and §6.2 (closed loop, 100000 training steps)",
            5000,
            episodes_per_scenario=20,
        ),
        Recipe(
            "dc_motor_faults",
            2,
            "dc_motor",
            "labeled fault set: every named scenario of DCMotor-Fault-Paper-v1 (nominal, "
            "f11-f24 with onset 2000, ours), closed loop",
            "patan2007 §6.2-6.3, Table 2; fdi_gym.faults.dc_motor",
            5000,
            scenarios=None,
            per_scenario=True,
        ),
        Recipe(
            "three_tanks_fault_free",
            1,
            "three_tanks",
            "fault-free closed-loop set: 20 runs of 5000 s, each on its own rig (the episode's "
            "parameter spread), PI level loops at h1 = 0.5 m and h2 = 0.2 m",
            "AMIRA DTS200 (no paper training set; docs/three_tanks.md)",
            5000,
            episodes_per_scenario=20,
        ),
        Recipe(
            "three_tanks_faults",
            1,
            "three_tanks",
            "labeled fault set: every named scenario of ThreeTanks-Fault-v0 (nominal and one "
            "or two sizes of each of the 16 classes, onset 2000)",
            "fdi_gym.faults.three_tanks",
            5000,
            scenarios=None,
            per_scenario=True,
        ),
    )
}


def ranked_recipe(spec: PlantSpec) -> Recipe:
    """The ranked env's own training set, ``<spec.name>_ranked``: every class (fault-free
    included) 16 times per class, drawn like the official splits on the dataset's own seeds."""
    plant = "; the realistic plant" if spec.has_variation else ""
    return Recipe(
        f"{spec.name}_ranked",
        1,
        spec.name,
        f"{spec.env_id} training set: every class (fault-free included) drawn like the "
        f"official splits ({spec.ranked_dataset_draws}) on the dataset's own seeds, "
        f"{spec.episode_steps} {spec.step_unit} each",
        f"fdi_gym.benchmark.splits.draw_scenario{plant}",
        spec.episode_steps,
        episodes_per_scenario=16,
        per_scenario=True,
        variation="realistic",
        drawn=True,
    )


#: Every plant's ranked training set (:func:`ranked_recipe`), in suite order, after the papers'.
RECIPES.update({recipe.name: recipe for recipe in map(ranked_recipe, SPECS.values())})
