"""Fault-free runs for a threshold calibration: a detector's statistic over whole nominal
episodes, fed the float32 observations the evaluator sends (shared by the CUSUM references)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from gymnasium.utils.seeding import np_random

from fdi_gym.detectors import Detector
from fdi_gym.simulation import BatchSimulation

if TYPE_CHECKING:
    from fdi_gym.faults.catalogue import FaultCatalogue
    from fdi_gym.plants.base import Plant
    from fdi_gym.specs.base import PlantSpec

D = TypeVar("D", bound=Detector)


def fault_free_peaks(
    detector: D,
    plant_spec: PlantSpec,
    plant: Plant,
    seeds: Sequence[int],
    statistic: Callable[[D], np.ndarray],
    batch: int = 500,
    catalogue: FaultCatalogue | None = None,
) -> np.ndarray:
    """Per nominal episode of ``seeds`` (noise from ``np_random(seed)``, as ``env.reset(seed=
    ...)``), the peak over its steps of ``statistic(detector)`` ``(n_rows, width)``, read
    after every ``predict``; ``(len(seeds), width)``, at least 0. Episodes run ``batch`` at a
    time on ``plant`` (``catalogue``: the simulation's default for ``plant_spec`` if None)."""
    seeds = list(seeds)
    peaks = []
    for first in range(0, len(seeds), batch):
        chunk = seeds[first : first + batch]
        sim = BatchSimulation(plant_spec, len(chunk), plant, catalogue)
        sim.reset_rows(
            np.arange(len(chunk)),
            [np_random(seed)[0] for seed in chunk],
            [sim.catalogue.scenario("nominal")] * len(chunk),
        )
        peak: Any = 0.0
        for step in range(plant_spec.episode_steps):
            detector.predict(
                sim.tick().astype(np.float32), episode_start=np.full(len(chunk), step == 0)
            )
            peak = np.maximum(peak, statistic(detector))
        peaks.append(peak)
    return np.concatenate(peaks)
