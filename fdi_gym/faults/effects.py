"""Fault effects: what a fault does to a plant, independent of which plant it is.

A fault *class* (see :mod:`fdi_gym.faults.catalogue`) pairs a stable id and name with one
effect below. An effect turns a scalar ``magnitude`` into entries of the batched fault program
held by :class:`~fdi_gym.faults.injector.FaultInjector`: sensor offsets, gains, freezes and
dropouts, stuck actuators, changed parameters. The plant never sees the effect objects; it only
calls the injector's three hooks.

Every effect becomes active at the scenario's onset step ``t_from`` and stays active to the end
of the episode (faults are permanent; an intermittent fault is permanent in its pattern).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fdi_gym.faults.injector import FaultInjector


@dataclass(frozen=True)
class FaultEffect:
    """Base class: ``write(injector, row, magnitude)`` programs one episode's row."""

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        """A one-line human description, used in docs and error messages."""
        raise NotImplementedError


@dataclass(frozen=True)
class SensorBias(FaultEffect):
    """Constant additive bias on a sensor: reading + ``magnitude * scale``.

    With ``scale`` the sensor's noise sigma, ``magnitude`` is the bias in sigma units.
    """

    sensor: str
    scale: float = 1.0

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        injector.sensor_offset[row, injector.sensor_index(self.sensor)] = magnitude * self.scale

    def describe(self) -> str:
        return f"additive bias on sensor {self.sensor!r} (magnitude x {self.scale:g})"


@dataclass(frozen=True)
class SensorDrift(FaultEffect):
    """Incipient fault: an additive offset growing linearly from zero at the onset.

    Offset after ``n`` steps = ``magnitude * scale * n / horizon_steps``, i.e. ``magnitude`` is
    the offset (times ``scale``) reached ``horizon_steps`` after the onset.
    """

    sensor: str
    scale: float = 1.0
    horizon_steps: int = 1000

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        rate = magnitude * self.scale / self.horizon_steps
        injector.sensor_offset_rate[row, injector.sensor_index(self.sensor)] = rate

    def describe(self) -> str:
        return (
            f"linear drift on sensor {self.sensor!r}: magnitude x {self.scale:g} reached "
            f"{self.horizon_steps} steps after the onset"
        )


@dataclass(frozen=True)
class SensorGain(FaultEffect):
    """Multiplicative sensor fault: reading x (1 + magnitude), e.g. 0.25 = reads 25 % high."""

    sensor: str

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        injector.sensor_gain[row, injector.sensor_index(self.sensor)] = 1.0 + magnitude

    def describe(self) -> str:
        return f"sensor {self.sensor!r} reads (1 + magnitude) times the true value"


@dataclass(frozen=True)
class SensorFreeze(FaultEffect):
    """Frozen sensor: from the onset it repeats the last value it reported before the onset
    (noise included), so the stream goes flat. ``magnitude`` is unused."""

    sensor: str

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        injector.sensor_freeze[row, injector.sensor_index(self.sensor)] = True

    def describe(self) -> str:
        return f"sensor {self.sensor!r} stuck at its last reading before the onset"


@dataclass(frozen=True)
class SensorDropout(FaultEffect):
    """Intermittent dropout: from the onset, the sensor reads ``dropout_value`` for ``duration``
    steps out of every ``period`` steps (the first dropout starts at the onset)."""

    sensor: str
    period: int
    duration: int
    dropout_value: float = 0.0

    def __post_init__(self) -> None:
        if not 0 < self.duration <= self.period:
            raise ValueError(
                f"SensorDropout needs 0 < duration <= period, got duration={self.duration}, "
                f"period={self.period}"
            )

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        column = injector.sensor_index(self.sensor)
        injector.sensor_dropout_period[row, column] = self.period
        injector.sensor_dropout_duration[row, column] = self.duration
        injector.sensor_dropout_value[row, column] = self.dropout_value

    def describe(self) -> str:
        return (
            f"sensor {self.sensor!r} drops to {self.dropout_value:g} for {self.duration} of "
            f"every {self.period} steps"
        )


@dataclass(frozen=True)
class ActuatorStuck(FaultEffect):
    """Actuator blocked at ``value`` whatever it is commanded. ``magnitude`` is unused."""

    actuator: str
    value: float

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        column = injector.actuator_index(self.actuator)
        injector.actuator_stuck[row, column] = True
        injector.actuator_stuck_value[row, column] = self.value

    def describe(self) -> str:
        return f"actuator {self.actuator!r} blocked at {self.value:g}"


@dataclass(frozen=True)
class ParameterChange(FaultEffect):
    """Process fault: a physical parameter changes at the onset.

    ``relative=True``: parameter x (1 + magnitude * scale), e.g. magnitude 0.2 = +20 %.
    ``relative=False``: parameter + magnitude * scale (for a parameter whose healthy value is 0,
    such as a leak section). With ``horizon_steps > 0`` the change is incipient: it grows
    linearly from zero and reaches its full size ``horizon_steps`` after the onset (and keeps
    growing at the same rate afterwards).
    """

    parameter: str
    scale: float = 1.0
    relative: bool = True
    horizon_steps: int = 0

    def write(self, injector: FaultInjector, row: int, magnitude: float) -> None:
        column = injector.parameter_index(self.parameter)
        size = magnitude * self.scale
        if self.relative:
            target_step, target_rate = injector.parameter_factor, injector.parameter_factor_rate
        else:
            target_step, target_rate = injector.parameter_offset, injector.parameter_offset_rate
        if self.horizon_steps > 0:
            target_rate[row, column] = size / self.horizon_steps
        else:
            target_step[row, column] = size

    def describe(self) -> str:
        kind = "relative" if self.relative else "additive"
        speed = f", reached over {self.horizon_steps} steps" if self.horizon_steps else ""
        return f"{kind} change of parameter {self.parameter!r} (magnitude x {self.scale:g}{speed})"
