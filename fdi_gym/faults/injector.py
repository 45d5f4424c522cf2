"""The batched fault program and the three hooks a plant calls every sample period."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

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

    def _steps_since_onset(self, step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        active = step >= self.onset_step
        elapsed = np.where(active, step - np.minimum(self.onset_step, step), 0)
        return active, elapsed.astype(np.float64)

    # -- the three hooks --------------------------------------------------------------------
    def sensors(self, reading: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Sensor readings ``(B, n_sensors)`` at ``step`` -> readings as the sensors report them."""
        active = step >= self.onset_step
        if active.any():
            _, elapsed = self._steps_since_onset(step)
            col_active = active[:, None]
            faulty = (
                reading * self.sensor_gain
                + self.sensor_offset
                + self.sensor_offset_rate * elapsed[:, None]
            )
            reported = np.where(col_active, faulty, reading)
            frozen = col_active & self.sensor_freeze
            reported = np.where(frozen, self.last_reported, reported)
            period = self.sensor_dropout_period
            has_dropout = col_active & (period > 0)
            if has_dropout.any():
                phase = np.mod(elapsed[:, None].astype(np.int64), np.maximum(period, 1))
                dropped = has_dropout & (phase < self.sensor_dropout_duration)
                reported = np.where(dropped, self.sensor_dropout_value, reported)
        else:
            reported = reading
        # Copy, not alias: rows are cleared in place on reset.
        self.last_reported[...] = reported
        return reported

    def actuators(self, command: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Commanded actuator signals ``(B, n_actuators)`` -> what the actuators really do."""
        active = step >= self.onset_step
        if not active.any():
            return command
        stuck = active[:, None] & self.actuator_stuck
        return np.where(stuck, self.actuator_stuck_value, command)

    def parameters(self, nominal: np.ndarray, step: np.ndarray) -> np.ndarray:
        """Physical parameters of every row at ``step``, float64 ``(B, n_parameters)``.

        ``nominal`` holds the fault-free values in the order of ``parameter_names``, shape
        ``(n_parameters,)``; the result may be a read-only broadcast view of it.
        """
        values = np.broadcast_to(nominal, (self.batch, nominal.size))
        active = step >= self.onset_step
        if not active.any():
            return values
        _, elapsed = self._steps_since_onset(step)
        elapsed = elapsed[:, None]
        factor = 1.0 + self.parameter_factor + self.parameter_factor_rate * elapsed
        offset = self.parameter_offset + self.parameter_offset_rate * elapsed
        return np.where(active[:, None], values * factor + offset, values)
