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
    # Each hook loops over rows in a compiled kernel (see fdi_gym._jit); the per-row functions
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
        """Arguments of :func:`report_row` after ``onset``, for all rows."""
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
        """Arguments of :func:`actuate_row` after ``onset``, for all rows."""
        return (self.actuator_stuck, self.actuator_stuck_value)

    def parameter_program(self) -> tuple[np.ndarray, ...]:
        """Arguments of :func:`parameters_row` after ``onset``, for all rows."""
        return (
            self.parameter_factor,
            self.parameter_factor_rate,
            self.parameter_offset,
            self.parameter_offset_rate,
        )


# -- per-row fault effects (compiled; the one implementation of what the effects mean) ---------
@jit
def report_row(
    reading, step, onset, gain, offset, offset_rate, freeze, dropout_period, dropout_duration,
    dropout_value, last_reported,
):  # fmt: skip
    """In place: one row's sensor readings ``(n_sensors,)`` -> as reported at ``step``.

    ``onset`` is the row's onset step; the other arrays are the row's program (1-D views).
    Also records the reported values in ``last_reported`` (what a frozen sensor repeats).
    """
    if step >= onset:
        elapsed = step - onset
        for j in range(reading.shape[0]):
            value = reading[j] * gain[j] + offset[j] + offset_rate[j] * float(elapsed)
            if freeze[j]:
                value = last_reported[j]
            period = dropout_period[j]
            if period > 0 and elapsed % period < dropout_duration[j]:
                value = dropout_value[j]
            reading[j] = value
    for j in range(reading.shape[0]):
        last_reported[j] = reading[j]


@jit
def actuate_row(command, step, onset, stuck, stuck_value):
    """In place: one row's commanded actuator signals -> what the actuators do at ``step``."""
    if step >= onset:
        for j in range(command.shape[0]):
            if stuck[j]:
                command[j] = stuck_value[j]


@jit
def parameters_row(out, nominal, step, onset, factor, factor_rate, offset, offset_rate):
    """One row's physical parameters at ``step`` into ``out`` ``(n_parameters,)``."""
    if step >= onset:
        elapsed = float(step - onset)
        for j in range(nominal.shape[0]):
            scale = 1.0 + factor[j] + factor_rate[j] * elapsed
            out[j] = nominal[j] * scale + (offset[j] + offset_rate[j] * elapsed)
    else:
        for j in range(nominal.shape[0]):
            out[j] = nominal[j]


@jit
def _sensors_kernel(
    reading, step, onset, gain, offset, offset_rate, freeze, dropout_period, dropout_duration,
    dropout_value, last_reported,
):  # fmt: skip
    for i in range(reading.shape[0]):
        report_row(
            reading[i], step[i], onset[i], gain[i], offset[i], offset_rate[i], freeze[i],
            dropout_period[i], dropout_duration[i], dropout_value[i], last_reported[i],
        )  # fmt: skip


@jit
def _actuators_kernel(command, step, onset, stuck, stuck_value):
    for i in range(command.shape[0]):
        actuate_row(command[i], step[i], onset[i], stuck[i], stuck_value[i])


@jit
def _parameters_kernel(out, nominal, step, onset, factor, factor_rate, offset, offset_rate):
    for i in range(out.shape[0]):
        parameters_row(
            out[i], nominal, step[i], onset[i], factor[i], factor_rate[i], offset[i],
            offset_rate[i],
        )  # fmt: skip
