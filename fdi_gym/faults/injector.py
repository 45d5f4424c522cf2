"""The batched fault program and the three hooks a plant calls every sample period."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from fdi_gym._jit import jit

#: Onset given to rows with no fault: later than any reachable step.
NEVER = np.iinfo(np.int64).max


class FaultInjector:
    """Per-row fault program for a batch of ``B`` episodes.

    Each row holds one scenario's effects (written by
    :meth:`fdi_gym.faults.catalogue.FaultClass.program`) and its onset step. The hooks leave a
    row untouched before its onset, so a fault-free row costs nothing but a comparison. The
    injector is the only place that knows what the effects mean numerically.
    """

    def __init__(
        self,
        sensor_names: Sequence[str],
        actuator_names: Sequence[str],
        parameter_names: Sequence[str],
        batch: int,
    ) -> None:
        self.sensor_names = tuple(sensor_names)
        self.actuator_names = tuple(actuator_names)
        self.parameter_names = tuple(parameter_names)
        self.batch = batch
        n_s, n_a, n_p = len(self.sensor_names), len(self.actuator_names), len(parameter_names)
        self.onset_step = np.full(batch, NEVER, dtype=np.int64)
        self.sensor_offset = np.zeros((batch, n_s))
        self.sensor_offset_rate = np.zeros((batch, n_s))
        self.sensor_gain = np.ones((batch, n_s))
        self.sensor_freeze = np.zeros((batch, n_s), dtype=bool)
        self.sensor_dropout_period = np.zeros((batch, n_s), dtype=np.int64)
        self.sensor_dropout_duration = np.zeros((batch, n_s), dtype=np.int64)
        self.sensor_dropout_value = np.zeros((batch, n_s))
        self.actuator_stuck = np.zeros((batch, n_a), dtype=bool)
        self.actuator_stuck_value = np.zeros((batch, n_a))
        self.parameter_factor = np.zeros((batch, n_p))
        self.parameter_factor_rate = np.zeros((batch, n_p))
        self.parameter_offset = np.zeros((batch, n_p))
        self.parameter_offset_rate = np.zeros((batch, n_p))
        # Last value each sensor reported, for frozen sensors.
        self.last_reported = np.zeros((batch, n_s))

    # -- name lookup (clear errors for catalogue typos) -------------------------------------
    @staticmethod
    def _index(names: tuple[str, ...], name: str, kind: str) -> int:
        try:
            return names.index(name)
        except ValueError:
            raise ValueError(f"unknown {kind} {name!r}; this plant has {list(names)}") from None

    def sensor_index(self, name: str) -> int:
        return self._index(self.sensor_names, name, "sensor")

    def actuator_index(self, name: str) -> int:
        return self._index(self.actuator_names, name, "actuator")

    def parameter_index(self, name: str) -> int:
        return self._index(self.parameter_names, name, "parameter")

    # -- programming ------------------------------------------------------------------------
    def clear(self, rows: np.ndarray | Sequence[int]) -> None:
        """Make ``rows`` fault-free (before programming a new scenario into them)."""
        rows = np.asarray(rows, dtype=np.int64)
        self.onset_step[rows] = NEVER
        for array, value in (
            (self.sensor_offset, 0.0),
            (self.sensor_offset_rate, 0.0),
            (self.sensor_gain, 1.0),
            (self.sensor_freeze, False),
            (self.sensor_dropout_period, 0),
            (self.sensor_dropout_duration, 0),
            (self.sensor_dropout_value, 0.0),
            (self.actuator_stuck, False),
            (self.actuator_stuck_value, 0.0),
            (self.parameter_factor, 0.0),
            (self.parameter_factor_rate, 0.0),
            (self.parameter_offset, 0.0),
            (self.parameter_offset_rate, 0.0),
            (self.last_reported, 0.0),
        ):
            array[rows] = value

    def _row_step(self, step: np.ndarray | int) -> np.ndarray:
        """``step`` as one int64 step index per row (a scalar applies to every row)."""
        step = np.asarray(step, dtype=np.int64)
        if step.shape != (self.batch,):
            step = np.broadcast_to(step, (self.batch,))
        return step

    # -- the three hooks --------------------------------------------------------------------
    # Each hook loops over rows in a compiled kernel (see fdi_gym._jit); the element functions
    # below are the single implementation, also called by compiled plant ticks.
    def sensors(self, reading: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Sensor readings ``(B, n_sensors)`` at ``step`` -> readings as the sensors report them."""
        reported = np.array(reading, dtype=np.float64, order="C")
        _sensors_kernel(
            reported, self._row_step(step), self.onset_step, *self.sensor_program()
        )
        return reported

    def actuators(self, command: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Commanded actuator signals ``(B, n_actuators)`` -> what the actuators really do."""
        applied = np.array(command, dtype=np.float64, order="C")
        _actuators_kernel(applied, self._row_step(step), self.onset_step, *self.actuator_program())
        return applied

    def parameters(self, nominal: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Physical parameters of every row at ``step``, float64 ``(B, n_parameters)``.

        ``nominal`` holds the fault-free values in the order of ``parameter_names``, shape
        ``(n_parameters,)``.
        """
        nominal = np.asarray(nominal, dtype=np.float64)
        values = np.empty((self.batch, nominal.size))
        _parameters_kernel(
            values, nominal, self._row_step(step), self.onset_step, *self.parameter_program()
        )
        return values

    # -- the program arrays in the order the per-row functions take them --------------------
    def sensor_program(self) -> tuple[np.ndarray, ...]:
        """Arguments of :func:`reported_value` after ``onset``."""
        return (
            self.sensor_gain,
            self.sensor_offset,
            self.sensor_offset_rate,
            self.sensor_freeze,
            self.sensor_dropout_period,
            self.sensor_dropout_duration,
            self.sensor_dropout_value,
            self.last_reported,
        )

    def actuator_program(self) -> tuple[np.ndarray, ...]:
        """Arguments of :func:`actuated_value` after ``onset``."""
        return (self.actuator_stuck, self.actuator_stuck_value)

    def parameter_program(self) -> tuple[np.ndarray, ...]:
        """Arguments of :func:`parameter_value` after ``onset``."""
        return (
            self.parameter_factor,
            self.parameter_factor_rate,
            self.parameter_offset,
            self.parameter_offset_rate,
        )


# -- fault effects per entry (compiled; the one implementation of what the effects mean) -------
# Scalar functions of one (row, column) entry: the callers load the program entries. Passing
# arrays (or row views) into helpers inside a compiled loop costs reference counting per call,
# which dominated the per-row cost. ``elapsed`` is the row's steps since its onset, negative
# before the onset (fault-free rows have onset NEVER).
@jit(inline=True)
def reported_value(
    value, elapsed, gain, offset, offset_rate, freeze, last_reported, dropout_period,
    dropout_duration, dropout_value,
):  # fmt: skip
    """What a sensor reading ``value`` is reported as (``last_reported``: its previous
    report, which a frozen sensor repeats)."""
    if elapsed >= 0:
        value = value * gain + offset + offset_rate * float(elapsed)
        if freeze:
            value = last_reported
        if dropout_period > 0 and elapsed % dropout_period < dropout_duration:
            value = dropout_value
    return value


@jit(inline=True)
def actuated_value(command, elapsed, stuck, stuck_value):
    """What an actuator commanded ``command`` does."""
    if elapsed >= 0 and stuck:
        return stuck_value
    return command


@jit(inline=True)
def parameter_value(nominal, elapsed, factor, factor_rate, offset, offset_rate):
    """A physical parameter whose fault-free value is ``nominal``."""
    if elapsed >= 0:
        since = float(elapsed)
        return nominal * (1.0 + factor + factor_rate * since) + (offset + offset_rate * since)
    return nominal


@jit
def _sensors_kernel(
    reading, step, onset, gain, offset, offset_rate, freeze, dropout_period, dropout_duration,
    dropout_value, last_reported,
):  # fmt: skip
    for i in range(reading.shape[0]):
        elapsed = step[i] - onset[i]
        for j in range(reading.shape[1]):
            value = reported_value(
                reading[i, j], elapsed, gain[i, j], offset[i, j], offset_rate[i, j],
                freeze[i, j], last_reported[i, j], dropout_period[i, j],
                dropout_duration[i, j], dropout_value[i, j],
            )  # fmt: skip
            reading[i, j] = value
            last_reported[i, j] = value


@jit
def _actuators_kernel(command, step, onset, stuck, stuck_value):
    for i in range(command.shape[0]):
        elapsed = step[i] - onset[i]
        for j in range(command.shape[1]):
            command[i, j] = actuated_value(command[i, j], elapsed, stuck[i, j], stuck_value[i, j])


@jit
def _parameters_kernel(out, nominal, step, onset, factor, factor_rate, offset, offset_rate):
    for i in range(out.shape[0]):
        elapsed = step[i] - onset[i]
        for j in range(out.shape[1]):
            out[i, j] = parameter_value(
                nominal[j], elapsed, factor[i, j], factor_rate[i, j], offset[i, j],
                offset_rate[i, j],
            )  # fmt: skip
