"""Batched episode simulation: a plant, its fault program and its exogenous inputs for B rows.

This is the one place where episodes advance. The single env drives it with ``B = 1``; a
vectorized env (or the leaderboard's lockstep evaluator) with ``B = n_envs``. Every row owns a
random generator; everything random about an episode (the scenario drawn at reset, the noise
and disturbance sequences) comes from that row's generator, drawn in blocks of a fixed length
:data:`EXOGENOUS_BLOCK_STEPS`, so a row of a batch reproduces the single env with the same
seed bit for bit whatever the batch size.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from fdi_gym.faults.catalogue import FaultCatalogue, Scenario
from fdi_gym.faults.injector import FaultInjector
from fdi_gym.plants.base import Plant

#: Exogenous inputs are drawn per row in blocks of this many steps.
EXOGENOUS_BLOCK_STEPS = 500


class BatchSimulation:
    """``batch`` episodes of ``plant`` under the scenarios of ``catalogue``, in lockstep."""

    def __init__(self, plant: Plant, catalogue: FaultCatalogue, batch: int) -> None:
        if batch < 1:
            raise ValueError(f"batch must be >= 1, got {batch}")
        self.plant = plant
        self.catalogue = catalogue
        self.batch = batch
        self.injector = FaultInjector(
            plant.sensor_names, plant.actuator_names, plant.parameter_names, batch
        )
        self.state = plant.initial_state(batch)
        self.step_index = np.zeros(batch, dtype=np.int64)
        self.scenarios: list[Scenario] = [catalogue.scenario("nominal")] * batch
        self.fault_class = np.zeros(batch, dtype=np.int64)
        self.onset_step = np.full(batch, -1, dtype=np.int64)
        self._rngs: list[np.random.Generator | None] = [None] * batch
        self._exo: dict[str, np.ndarray] = {}
        self._exo_carry: list[dict[str, Any] | None] = [None] * batch
        self._exo_position = np.zeros(batch, dtype=np.int64)
        self._rows = np.arange(batch)
        # Ticks left before some row's exogenous block runs out: saves scanning the positions
        # on every tick (0 = scan on the next tick).
        self._ticks_before_refill = 0

    # -- ground truth -----------------------------------------------------------------------
    @property
    def observed_step(self) -> np.ndarray:
        """Step index of the observation each row produced last (int64, ``(B,)``)."""
        return self.step_index - 1

    def active_class(self) -> np.ndarray:
        """True class of every row at :attr:`observed_step`, 0 before the onset."""
        return np.where(
            (self.fault_class > 0) & (self.observed_step >= self.onset_step), self.fault_class, 0
        )

    # -- episode control ---------------------------------------------------------------------
    def reset_rows(
        self,
        rows: Sequence[int] | np.ndarray,
        rngs: Sequence[np.random.Generator],
        scenarios: Sequence[Scenario],
        options: Mapping[str, Any] | None = None,
    ) -> None:
        """Start new episodes in ``rows``; the next :meth:`tick` produces their step 0.
        Row ``rows[i]`` draws from ``rngs[i]`` from now on."""
        rows = np.asarray(rows, dtype=np.int64)
        fresh = self.plant.initial_state(len(rows), options)
        for key, value in fresh.items():
            self.state[key][rows] = value
        for row, rng, scenario in zip(rows, rngs, scenarios, strict=True):
            self.catalogue.program(self.injector, int(row), scenario)
            self.scenarios[row] = scenario
            self._rngs[row] = rng
            self._exo_carry[row] = None
        self._refill(rows)
        self.fault_class[rows] = [s.fault_class for s in scenarios]
        self.onset_step[rows] = [s.onset_step for s in scenarios]
        self.step_index[rows] = 0

    def tick(self) -> np.ndarray:
        """Observation of every row at its current step ``(B, n_obs)``; then every row's plant
        advances to the next step."""
        if not self._exo:
            raise RuntimeError("tick() before any reset_rows(): no row has an episode yet")
        position = self._exo_position
        if self._ticks_before_refill <= 0:
            exhausted = np.flatnonzero(position >= EXOGENOUS_BLOCK_STEPS)
            if exhausted.size:
                self._refill(exhausted)
            # Rows reset later restart at position 0, so this bound stays valid until then.
            self._ticks_before_refill = EXOGENOUS_BLOCK_STEPS - int(position.max())
        self._ticks_before_refill -= 1
        # One call for every row; advances position and step_index in place.
        return self.plant.tick_blocks(self.state, self._exo, position, self.injector,
                                      self.step_index)

    # -- internals --------------------------------------------------------------------------
    def _refill(self, rows: np.ndarray) -> None:
        """Draw the next exogenous block of every row in ``rows`` (each from its own
        generator, in row order) and store them with one bulk copy per signal."""
        blocks = []
        for row in rows:
            rng = self._rngs[row]
            if rng is None:
                raise RuntimeError(f"row {row} stepped before it was reset")
            block, self._exo_carry[row] = self.plant.draw_exogenous(
                rng, self._exo_carry[row], EXOGENOUS_BLOCK_STEPS
            )
            blocks.append(block)
        if not self._exo:
            # Step-major (block_steps, B, ...): in lockstep all rows read one contiguous slice
            # per step, instead of one cache line (and page) per row.
            self._exo = {
                key: np.zeros((value.shape[0], self.batch, *value.shape[1:]), dtype=value.dtype)
                for key, value in blocks[0].items()
            }
        every_row = len(rows) == self.batch and bool(np.all(rows == self._rows))
        columns = slice(None) if every_row else rows
        for key, target in self._exo.items():
            target[:, columns] = np.stack([block[key] for block in blocks], axis=1)
        self._exo_position[rows] = 0
