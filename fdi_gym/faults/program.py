"""The batched fault program and the three compiled fault stages of the simulation step.

The fault program is the one structure that says what every row's fault does numerically. Only
:mod:`fdi_gym.faults` reads and writes it: the effects (:mod:`fdi_gym.faults.effects`) write a
row when a scenario is programmed, and the stages below -- called by the compiled step of
:mod:`fdi_gym.simulation` at fixed points of every sample period -- read it. The simulation
passes :attr:`FaultProgram.arrays` through without looking inside, so a new fault mechanism
(a new field, an effect that writes it, a line in a stage) is an edit to this package only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from fdi_gym._jit import jit

#: Onset given to rows with no fault: later than any reachable step.
NEVER = np.iinfo(np.int64).max


class FaultArrays(NamedTuple):
    """The program's arrays, as the compiled stages receive them: batch last, entry ``[j, i]``
    of a ``sensor_*`` array is sensor ``j`` (the plant's ``sensor_names`` order) of row ``i``,
    likewise ``actuator_*`` and ``parameter_*`` (``(n, B)``, C order: one entry of every row
    is contiguous, so the stages' loops over rows vectorise). Before a row's ``onset_step``
    nothing applies.
    """

    #: First faulty step of each row ``(B,)`` int64; :data:`NEVER` for fault-free rows.
    onset_step: np.ndarray
    #: Reported = (reading x gain + offset + offset_rate x steps since the onset), unless frozen
    #: (the last report repeats) or in a dropout (``dropout_value`` for ``dropout_duration`` of
    #: every ``dropout_period`` steps).
    sensor_gain: np.ndarray
    sensor_offset: np.ndarray
    sensor_offset_rate: np.ndarray
    sensor_freeze: np.ndarray
    sensor_dropout_period: np.ndarray
    sensor_dropout_duration: np.ndarray
    sensor_dropout_value: np.ndarray
    #: The value each sensor reported last (what a frozen sensor repeats).
    last_reported: np.ndarray
    #: Applied = ``stuck_value`` if stuck, else command x ``scale``.
    actuator_stuck: np.ndarray
    actuator_stuck_value: np.ndarray
    actuator_scale: np.ndarray
    #: Value = own value x (1 + factor + factor_rate x n) + (offset + offset_rate x n), n steps
    #: since the onset.
    parameter_factor: np.ndarray
    parameter_factor_rate: np.ndarray
    parameter_offset: np.ndarray
    parameter_offset_rate: np.ndarray


#: Fault-free value of every field of :class:`FaultArrays` (after ``onset_step``).
_CLEAR_VALUES: dict[str, float | bool | int] = {
    "sensor_gain": 1.0,
    "sensor_offset": 0.0,
    "sensor_offset_rate": 0.0,
    "sensor_freeze": False,
    "sensor_dropout_period": 0,
    "sensor_dropout_duration": 0,
    "sensor_dropout_value": 0.0,
    "last_reported": 0.0,
    "actuator_stuck": False,
    "actuator_stuck_value": 0.0,
    "actuator_scale": 1.0,
    "parameter_factor": 0.0,
    "parameter_factor_rate": 0.0,
    "parameter_offset": 0.0,
    "parameter_offset_rate": 0.0,
}
_DTYPES = {
    "sensor_freeze": bool,
    "actuator_stuck": bool,
    "sensor_dropout_period": np.int64,
    "sensor_dropout_duration": np.int64,
}


class FaultProgram:
    """Per-row fault program for a batch of ``B`` episodes.

    Each row holds one scenario's effects (written by
    :meth:`fdi_gym.faults.catalogue.FaultClass.program`) and its onset step; the arrays are
    the attributes of the same names as :class:`FaultArrays`' fields (``program.sensor_offset``,
    ..., ``(B, n)``: row first) and :attr:`arrays` bundles the same memory batch last for the
    compiled step.
    """

    # The ``(B, n)`` views of :attr:`arrays` (:meth:`_bind_views`), one per FaultArrays field.
    onset_step: np.ndarray
    sensor_gain: np.ndarray
    sensor_offset: np.ndarray
    sensor_offset_rate: np.ndarray
    sensor_freeze: np.ndarray
    sensor_dropout_period: np.ndarray
    sensor_dropout_duration: np.ndarray
    sensor_dropout_value: np.ndarray
    last_reported: np.ndarray
    actuator_stuck: np.ndarray
    actuator_stuck_value: np.ndarray
    actuator_scale: np.ndarray
    parameter_factor: np.ndarray
    parameter_factor_rate: np.ndarray
    parameter_offset: np.ndarray
    parameter_offset_rate: np.ndarray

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
        width = {
            "sensor": len(self.sensor_names),
            "actuator": len(self.actuator_names),
            "parameter": len(self.parameter_names),
            "last": len(self.sensor_names),
        }
        arrays = {"onset_step": np.full(batch, NEVER, dtype=np.int64)}
        for name, value in _CLEAR_VALUES.items():
            shape = (width[name.split("_", 1)[0]], batch)
            arrays[name] = np.full(shape, value, dtype=_DTYPES.get(name, np.float64))
        #: The arrays as the compiled step takes them: a plain tuple in :class:`FaultArrays`
        #: order, batch last. Plain, because numba types a plain tuple argument in C but a
        #: NamedTuple in Python (~1 us more per call); :func:`fault_arrays` names the fields
        #: inside compiled code.
        self.arrays = tuple(FaultArrays(**arrays))
        self._bind_views()

    def _bind_views(self) -> None:
        # The attributes are ``(B, n)`` views of the same memory (``program.sensor_offset[row,
        # j]`` is row ``row``'s sensor ``j``): the effects write through them.
        for name, array in zip(FaultArrays._fields, self.arrays, strict=True):
            setattr(self, name, array.T if array.ndim == 2 else array)

    # A pickle or a copy would store each view apart from :attr:`arrays` (and the effects of
    # the next reset would miss the compiled step): only the arrays are stored, the views are
    # rebuilt on them.
    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k not in FaultArrays._fields}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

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
        for name, value in _CLEAR_VALUES.items():
            getattr(self, name)[rows] = value

    def _row_step(self, step: np.ndarray | int) -> np.ndarray:
        """``step`` as one int64 step index per row (a scalar applies to every row)."""
        step = np.asarray(step, dtype=np.int64)
        if step.shape != (self.batch,):
            step = np.broadcast_to(step, (self.batch,))
        return np.ascontiguousarray(step)

    # -- the stages on whole arrays (for tests and offline use; the step calls the stages) ---
    def sensors(self, reading: np.ndarray, step: np.ndarray | int) -> np.ndarray:
        """Sensor readings ``(B, n_sensors)`` at ``step`` -> readings as the sensors report them
        (updates what frozen sensors repeat)."""
        reported = np.array(reading, dtype=np.float64, order="C")
        _sensors_kernel(reported, self._row_step(step), self.arrays)
        return reported

    def actuators(self, command: np.ndarray, step: np.ndarray | int) -> np.ndarray:
        """Commanded actuator signals ``(B, n_actuators)`` -> what the actuators really do."""
        command = np.array(command, dtype=np.float64, order="C")
        applied = np.empty((command.shape[1], self.batch))
        _actuators_kernel(command, applied, self._row_step(step), self.arrays)
        return np.ascontiguousarray(applied.T)

    def parameters(self, values: np.ndarray, step: np.ndarray | int) -> np.ndarray:
        """Physical parameters of every row at ``step``, float64 ``(B, n_parameters)``, from
        the rows' own fault-free values ``values`` (``(B, n_parameters)``, or one row
        ``(n_parameters,)`` for all)."""
        own = np.broadcast_to(
            np.asarray(values, dtype=np.float64), (self.batch, len(self.parameter_names))
        )
        own = np.ascontiguousarray(own.T)
        physical = np.empty_like(own)
        _parameters_kernel(own, physical, self._row_step(step), self.arrays)
        return np.ascontiguousarray(physical.T)


# -- the stages of the compiled step (the one implementation of what the effects mean) --------
# ``elapsed`` is a row's steps since its onset, negative before it (fault-free rows have onset
# NEVER). The per-entry functions take scalars: the stages load the program entries, since
# passing arrays into helpers called in a compiled loop costs reference counting per call.
# Each stage runs over every row (column i of its ``(n, B)`` arrays is row i): a row's numbers
# do not depend on the others, so this order gives the same doubles as row after row.
@jit(inline=True)
def fault_arrays(arrays):
    """:attr:`FaultProgram.arrays` (a plain tuple) as :class:`FaultArrays`, in compiled code
    (free: the same values under field names)."""
    return FaultArrays(*arrays)


@jit(inline=True)
def reported_value(
    value,
    elapsed,
    gain,
    offset,
    offset_rate,
    freeze,
    last_reported,
    dropout_period,
    dropout_duration,
    dropout_value,
):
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
def actuated_value(command, elapsed, stuck, stuck_value, scale):
    """What an actuator commanded ``command`` does (x 1.0 is exact: a healthy actuator applies
    its command bit for bit). Both outcomes are computed and one is selected, so that the loop
    over rows has no branch (and vectorises); the selected double is the same."""
    faulty = stuck_value if stuck else command * scale
    return faulty if elapsed >= 0 else command


@jit(inline=True)
def parameter_value(own, elapsed, factor, factor_rate, offset, offset_rate):
    """A physical parameter whose fault-free value (the row's own) is ``own`` (branch-free like
    :func:`actuated_value`)."""
    since = float(elapsed)
    faulty = own * (1.0 + factor + factor_rate * since) + (offset + offset_rate * since)
    return faulty if elapsed >= 0 else own


@jit(inline=True)
def sensor_faults(arrays, step, observation):
    """Stage 2 of the step, in place: every row's readings, the sensor entries of
    ``observation`` ``(B, n_obs)``, at its ``step`` ``(B,)`` -> as reported (before the
    transducer span; the report is what a frozen sensor repeats). ``arrays`` is
    :attr:`FaultProgram.arrays`."""
    faults = fault_arrays(arrays)
    # The fields once, outside the loops: a field read inside a compiled loop costs a
    # reference count per read.
    onset, gain, offset, rate = (
        faults.onset_step,
        faults.sensor_gain,
        faults.sensor_offset,
        faults.sensor_offset_rate,
    )
    freeze, last, period, duration, dropout = (
        faults.sensor_freeze,
        faults.last_reported,
        faults.sensor_dropout_period,
        faults.sensor_dropout_duration,
        faults.sensor_dropout_value,
    )
    for j in range(gain.shape[0]):
        for i in range(observation.shape[0]):
            value = reported_value(
                observation[i, j],
                step[i] - onset[i],
                gain[j, i],
                offset[j, i],
                rate[j, i],
                freeze[j, i],
                last[j, i],
                period[j, i],
                duration[j, i],
                dropout[j, i],
            )
            last[j, i] = value
            observation[i, j] = value


@jit(inline=True)
def actuator_faults(arrays, step, observation, applied):
    """Stage 4: every row's commands, the actuator entries of ``observation`` ``(B, n_obs)``
    (after the sensor entries) -> what the actuators apply, into ``applied``
    ``(n_actuators, B)``."""
    faults = fault_arrays(arrays)
    onset, stuck, stuck_value, scale = (
        faults.onset_step,
        faults.actuator_stuck,
        faults.actuator_stuck_value,
        faults.actuator_scale,
    )
    first = observation.shape[1] - stuck.shape[0]
    for j in range(stuck.shape[0]):
        for i in range(observation.shape[0]):
            applied[j, i] = actuated_value(
                observation[i, first + j],
                step[i] - onset[i],
                stuck[j, i],
                stuck_value[j, i],
                scale[j, i],
            )


@jit(inline=True)
def parameter_faults(arrays, step, own, physical):
    """Stage 5: the rows' own fault-free parameters ``own`` ``(n_parameters, B)`` -> as the
    faults leave them, into ``physical`` ``(n_parameters, B)``."""
    faults = fault_arrays(arrays)
    onset, factor, factor_rate, offset, offset_rate = (
        faults.onset_step,
        faults.parameter_factor,
        faults.parameter_factor_rate,
        faults.parameter_offset,
        faults.parameter_offset_rate,
    )
    for j in range(own.shape[0]):
        for i in range(own.shape[1]):
            physical[j, i] = parameter_value(
                own[j, i],
                step[i] - onset[i],
                factor[j, i],
                factor_rate[j, i],
                offset[j, i],
                offset_rate[j, i],
            )


@jit
def _sensors_kernel(readings, step, arrays):
    sensor_faults(arrays, step, readings)


@jit
def _actuators_kernel(commands, applied, step, arrays):
    actuator_faults(arrays, step, commands, applied)


@jit
def _parameters_kernel(own, physical, step, arrays):
    parameter_faults(arrays, step, own, physical)
