"""The contract every plant implements: batched closed-loop physics with fault hooks.

A plant here is the physical process *plus* its local control loop and its exogenous inputs
(measurement noise, uncontrolled disturbances): everything that produces the sensor and actuator
streams a detector observes. It knows nothing about fault *types*: at three fixed points of each
sample period it applies the fault program of a :class:`~fdi_gym.faults.FaultInjector`, which
may change

* what the sensors report (the injector's ``reported_value``, batched as ``injector.sensors``),
* what the actuators really do (``actuated_value`` / ``injector.actuators``),
* the physical parameters (``parameter_value`` / ``injector.parameters``),

so a new fault is a new entry in the fault catalogue, never an edit to a plant. (The plants
call the per-entry functions inside their compiled step kernels: see ``fdi_gym/_jit.py``.)

All arrays carry a leading batch dimension ``B`` (one row per episode), so the same code serves a
single env (``B = 1``) and a vectorized env. A plant object holds only constants (its parameters);
the evolving state is a ``dict`` of arrays owned by the caller, which lets the caller reset any
subset of rows in place.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from fdi_gym.faults.injector import FaultInjector

PlantState = dict[str, np.ndarray]
"""Batched plant state: every value has leading dimension ``B``."""

ExogenousBlock = dict[str, np.ndarray]
"""A block of pre-drawn exogenous inputs for one episode: every value has leading dimension
``n_steps`` (the block length)."""


class Plant(ABC):
    """A batched closed-loop plant sampled every :attr:`sample_period_s` seconds.

    Subclasses set the class attributes and implement the four abstract methods. The observation
    at step ``k`` is ``sensor_names`` (as reported, i.e. after sensor faults, clipped to the
    transducer ranges) followed by ``actuator_names`` (as *commanded* by the controller: a stuck
    actuator shows up as a disagreement between the command and the plant's response).
    """

    #: Names of the measured signals, in observation order.
    sensor_names: tuple[str, ...] = ()
    #: Names of the actuator signals, in observation order (after the sensors).
    actuator_names: tuple[str, ...] = ()
    #: Names of the physical parameters a process fault may change (each a scalar per row).
    parameter_names: tuple[str, ...] = ()
    #: Sample period of the observation stream, seconds.
    sample_period_s: float = 1.0
    #: Noise standard deviation of each sensor, in the sensor's unit (for fault sizes in sigma).
    sensor_noise_std: tuple[float, ...] = ()

    @property
    def observation_names(self) -> tuple[str, ...]:
        """Names of the observation vector's entries, in order."""
        return self.sensor_names + self.actuator_names

    @property
    @abstractmethod
    def observation_low(self) -> np.ndarray:
        """Lower bound of every observation entry (float64, shape ``(n_obs,)``)."""

    @property
    @abstractmethod
    def observation_high(self) -> np.ndarray:
        """Upper bound of every observation entry (float64, shape ``(n_obs,)``)."""

    @abstractmethod
    def nominal_parameters(self) -> dict[str, float]:
        """The fault-free value of every entry of :attr:`parameter_names`."""

    @abstractmethod
    def initial_state(self, batch: int, options: Mapping[str, Any] | None = None) -> PlantState:
        """State of ``batch`` fresh episodes. ``options`` are the env's reset options; a plant
        reads the keys it documents and ignores the rest."""

    @abstractmethod
    def draw_exogenous(
        self, rng: np.random.Generator, carry: dict[str, Any] | None, n_steps: int
    ) -> tuple[ExogenousBlock, dict[str, Any]]:
        """Draw the next ``n_steps`` of exogenous inputs of ONE episode from its own generator.

        ``carry`` is what the previous call returned (``None`` for a new episode), so that
        sequences such as a PRBS continue across block boundaries. Drawing per episode, in blocks
        of a fixed length, is what makes a batched run reproduce the single-env run bit for bit.
        """

    def tick(
        self,
        state: PlantState,
        exogenous: ExogenousBlock,
        injector: FaultInjector,
        step: np.ndarray,
    ) -> np.ndarray:
        """Produce observation ``k`` and advance the state from ``k`` to ``k + 1`` in place.

        ``exogenous`` holds the inputs of step ``k`` for every row (leading dimension ``B``),
        ``step`` the step index ``k`` of every row (int64, shape ``(B,)``). Returns the
        observation, float64 of shape ``(B, n_obs)``. Runs :meth:`tick_blocks` on one-step
        blocks, so the step's orchestration exists once per plant.
        """
        blocks = {key: np.ascontiguousarray(value)[np.newaxis] for key, value in exogenous.items()}
        position = np.zeros(step.shape[0], dtype=np.int64)
        # A copy of ``step``: tick does not advance it, tick_blocks does.
        return self.tick_blocks(state, blocks, position, injector, np.array(step, dtype=np.int64))

    @abstractmethod
    def tick_blocks(
        self,
        state: PlantState,
        blocks: ExogenousBlock,
        position: np.ndarray,
        injector: FaultInjector,
        step: np.ndarray,
    ) -> np.ndarray:
        """:meth:`tick` for every row in one call, reading pre-drawn exogenous blocks.

        ``blocks`` are the rows' exogenous blocks, step-major (leading dims ``(block_steps,
        B)``); row ``i`` uses step ``position[i]``. Same numbers as ``tick(state, {key:
        blocks[key][position, rows]}, injector, step)``; additionally advances ``position`` and
        ``step`` by one in place. This is what :class:`~fdi_gym.envs.simulation.BatchSimulation`
        calls every step.
        """
