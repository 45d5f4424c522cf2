"""Fault mechanism: effects program the fault program; its stages apply them."""

from __future__ import annotations

import numpy as np
import pytest

from fdi_gym.faults import (
    ActuatorScale,
    ActuatorStuck,
    FaultCatalogue,
    FaultClass,
    FaultProgram,
    ParameterChange,
    Scenario,
    SensorBias,
    SensorDrift,
    SensorDropout,
    SensorFreeze,
    SensorGain,
    active_class,
)


def injector(batch: int = 2) -> FaultProgram:
    return FaultProgram(("s1", "s2"), ("a1", "a2"), ("p1",), batch)


def program(inj: FaultProgram, effect, magnitude=1.0, onset=10, row=0) -> None:
    FaultClass(1, "f", effect).program(inj, row, onset, magnitude)


def test_nothing_happens_before_the_onset():
    inj = injector()
    program(inj, SensorBias("s1", scale=0.5), magnitude=2.0, onset=10)
    reading = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_array_equal(inj.sensors(reading, np.array([9, 9])), reading)
    np.testing.assert_array_equal(
        inj.sensors(reading, np.array([10, 10])), [[2.0, 2.0], [3.0, 4.0]]
    )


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
    np.testing.assert_allclose(
        out[:, 0, 0], np.arange(8, 20) + 0.02 * np.maximum(np.arange(8, 20) - 10, 0)
    )
    np.testing.assert_allclose(
        out[:, 1, 1], np.where(np.arange(8, 20) >= 10, 0.75, 1.0) * np.arange(8, 20)
    )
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
    program(
        inj,
        ParameterChange("p1", scale=1.0, relative=False, horizon_steps=10),
        magnitude=3.0,
        onset=0,
    )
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


def test_actuator_scale_applies_a_share_of_the_command():
    inj = injector()
    program(inj, ActuatorScale("a1"), magnitude=0.3, onset=5, row=1)
    command = np.ones((2, 2))
    np.testing.assert_array_equal(inj.actuators(command, 4), command)
    np.testing.assert_allclose(inj.actuators(command, 5), [[1.0, 1.0], [0.7, 1.0]])


def test_a_new_mechanism_runs_in_a_plant_without_touching_it():
    """ActuatorScale lives in fdi_gym/faults only (no catalogue uses it yet): a partially
    blocked pump P1 in the two tanks, through the unchanged plant and simulation step."""
    from gymnasium.utils.seeding import np_random

    import fdi_gym
    from fdi_gym.simulation import BatchSimulation

    spec = fdi_gym.SPECS["TwoTanks-Fault-v1"]
    plant = spec.make_plant()
    base = spec.catalogue(plant)
    blocked = FaultClass(
        base.n_classes + 1, "P1_partially_blocked", ActuatorScale("P1"), (0.2, 0.8)
    )
    catalogue = FaultCatalogue((*base.classes, blocked), base.scenarios, base.onset_range)
    scenarios = [
        Scenario("nominal", 0),
        Scenario("scale0", blocked.id, 100, 0.0),
        Scenario("half", blocked.id, 100, 0.5),
    ]
    sim = BatchSimulation(spec, len(scenarios), plant, catalogue)
    sim.reset_rows(np.arange(3), [np_random(7)[0] for _ in scenarios], scenarios)
    levels = np.stack([sim.tick()[:, 0] for _ in range(600)], axis=1)
    # x 1.0 is exact: a zero-size blockage is the nominal run bit for bit; before the onset
    # every row is the nominal run.
    np.testing.assert_array_equal(levels[1], levels[0])
    np.testing.assert_array_equal(levels[2, :101], levels[0, :101])
    assert not np.array_equal(levels[2], levels[0])
    # Half the pump flow into tank 1: its level spends less time high.
    assert levels[2, 101:].mean() < levels[0, 101:].mean()
    assert np.all(sim.active_class() == [0, blocked.id, blocked.id])


def test_active_class_rule_is_one_expression_for_ints_and_arrays():
    fault_class = np.array([0, 3, 3, 0])
    onset = np.array([-1, 10, 10, 50])
    step = np.array([20, 9, 10, 60])
    np.testing.assert_array_equal(active_class(fault_class, onset, step), [0, 0, 3, 0])
    scalar = [
        active_class(int(c), int(o), int(k))
        for c, o, k in zip(fault_class, onset, step, strict=True)
    ]
    assert scalar == [0, 0, 3, 0] and all(type(v) is int for v in scalar)
    assert Scenario("x", 0, onset_step=500).truth_onset_step == -1
    assert Scenario("y", 2, onset_step=500).truth_onset_step == 500


def test_the_program_declares_one_view_per_fault_array_field():
    # The annotations tell the type checker the views _bind_views sets: one per field.
    from fdi_gym.faults.program import FaultArrays, FaultProgram

    assert tuple(FaultProgram.__annotations__) == FaultArrays._fields
    program = FaultProgram(("a", "b"), ("u",), ("p", "q", "r"), batch=4)
    assert all(hasattr(program, name) for name in FaultArrays._fields)
