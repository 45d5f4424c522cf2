"""Fault mechanism: effects program the injector; the injector's hooks apply them."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_gym.faults import (
    ActuatorStuck,
    FaultCatalogue,
    FaultClass,
    FaultInjector,
    ParameterChange,
    Scenario,
    SensorBias,
    SensorDrift,
    SensorDropout,
    SensorFreeze,
    SensorGain,
)


def injector(batch: int = 2) -> FaultInjector:
    return FaultInjector(("s1", "s2"), ("a1", "a2"), ("p1",), batch)


def program(inj: FaultInjector, effect, magnitude=1.0, onset=10, row=0) -> None:
    FaultClass(1, "f", effect).program(inj, row, onset, magnitude)


def test_nothing_happens_before_the_onset():
    inj = injector()
    program(inj, SensorBias("s1", scale=0.5), magnitude=2.0, onset=10)
    reading = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(inj.sensors(reading, np.array([9, 9])), reading)
    np.testing.assert_array_equal(inj.sensors(reading, np.array([10, 10])),
                                  [[2.0, 2.0], [3.0, 4.0]])


def test_drift_gain_freeze_dropout():
    inj = injector(batch=4)
    program(inj, SensorDrift("s1", scale=1.0, horizon_steps=100), magnitude=2.0, row=0)
    program(inj, SensorGain("s2"), magnitude=-0.25, row=1)
    program(inj, SensorFreeze("s1"), row=2)
    program(inj, SensorDropout("s2", period=5, duration=2), row=3)
    outputs = []
    for k in range(8, 20):
        reading = np.full((4, 2), float(k))
        outputs.append(inj.sensors(reading, np.full(4, k)))
    out = np.array(outputs)  # (steps 8..19, rows, sensors)
    np.testing.assert_allclose(out[:, 0, 0], np.arange(8, 20) + 0.02 * np.maximum(
        np.arange(8, 20) - 10, 0))
    np.testing.assert_allclose(out[:, 1, 1], np.where(np.arange(8, 20) >= 10, 0.75, 1.0)
                               * np.arange(8, 20))
    np.testing.assert_array_equal(out[2:, 2, 0], 9.0)  # last value reported before the onset
    dropped = out[:, 3, 1] == 0.0
    np.testing.assert_array_equal(np.flatnonzero(dropped) + 8, [10, 11, 15, 16])


def test_stuck_actuator_and_parameter_change():
    inj = injector()
    program(inj, ActuatorStuck("a2", 1.0), onset=5, row=0)
    program(inj, ParameterChange("p1", scale=1.0, relative=True), magnitude=-0.4, onset=5, row=1)
    command = np.zeros((2, 2))
    np.testing.assert_array_equal(inj.actuators(command, np.array([4, 4])), command)
    np.testing.assert_array_equal(inj.actuators(command, np.array([5, 5])), [[0, 1], [0, 0]])
    base = np.array([2.0])
    np.testing.assert_allclose(inj.parameters(base, np.array([6, 6])), [[2.0], [1.2]])


def test_incipient_parameter_change_grows_linearly():
    inj = injector(batch=1)
    program(inj, ParameterChange("p1", scale=1.0, relative=False, horizon_steps=10),
            magnitude=3.0, onset=0)
    values = [inj.parameters(np.array([1.0]), np.array([k]))[0, 0] for k in (0, 5, 10, 20)]
    np.testing.assert_allclose(values, [1.0, 2.5, 4.0, 7.0])


def test_clear_resets_a_row():
    inj = injector()
    program(inj, SensorBias("s1"), magnitude=1.0, onset=0)
    inj.clear([0])
    reading = np.ones((2, 2))
    np.testing.assert_array_equal(inj.sensors(reading, np.array([50, 50])), reading)


def test_unknown_names_are_reported_with_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown sensor 'nope'; this plant has \['s1', 's2'\]"):
        program(injector(), SensorBias("nope"))
    with pytest.raises(ValueError, match="0 < duration <= period"):
        SensorDropout("s1", period=2, duration=3)


def test_catalogue_validation():
    fault = FaultClass(1, "f", SensorBias("s1"))
    nominal = {"nominal": Scenario("nominal", 0)}
    with pytest.raises(ValueError, match=r"ids must be 1\.\.n"):
        FaultCatalogue((FaultClass(2, "f", SensorBias("s1")),), nominal, (0, 10))
    with pytest.raises(ValueError, match="needs a 'nominal' scenario"):
        FaultCatalogue((fault,), {}, (0, 10))
    with pytest.raises(ValueError, match="unknown class 5"):
        FaultCatalogue((fault,), {**nominal, "x": Scenario("x", 5, 1)}, (0, 10))
    with pytest.raises(ValueError, match="0 means no fault"):
        FaultClass(0, "f", SensorBias("s1"))


def test_draw_consumes_the_same_randomness_whatever_it_draws():
    fault = FaultClass(1, "f", SensorBias("s1"), (1.0, 2.0))
    catalogue = FaultCatalogue((fault,), {"nominal": Scenario("nominal", 0)}, (5, 9))
    for probability in (0.0, 1.0):
        rng = np.random.default_rng(0)
        catalogue.draw(rng, probability)
        after = rng.random()
        assert after == np.random.default_rng(0).random(5)[4]
    drawn = catalogue.draw(np.random.default_rng(1), 0.0)
    assert drawn.fault_class == 1 and 5 <= drawn.onset_step <= 9 and 1 <= drawn.magnitude <= 2
