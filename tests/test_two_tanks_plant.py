"""Physics of the two-tank plant: mass balance, integration convergence, long closed-loop runs."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fdi_gym.faults.two_tanks import two_tanks_catalogue
from fdi_gym.plants.prbs import prbs_block
from fdi_gym.plants.two_tanks import (
    ACTUATORS,
    CONTROL_TABLE,
    HOLD,
    TwoTanksParameters,
    TwoTanksPlant,
)
from fdi_gym.simulation import BatchSimulation
from fdi_gym.specs.two_tanks import SPEC

PLANT = TwoTanksPlant()
P = PLANT.parameters
NOMINAL = PLANT.nominal_parameter_values[None, :]
LEAK1 = PLANT.parameter_names.index("leak_section_tank1_m2")


def actuators(**on: int) -> np.ndarray:
    """One row of actuator signals with the named ones set (others 0)."""
    row = np.zeros((1, 6))
    for name, value in on.items():
        row[0, ACTUATORS.index(name)] = value
    return row


def run_open_loop(level, signals, duration_s, physical=NOMINAL, n_substeps=None):
    level = np.array([level], dtype=float)
    return PLANT.integrate(level, signals, physical, duration_s=duration_s, n_substeps=n_substeps)


# -- mass balance -------------------------------------------------------------------------------
def test_everything_closed_keeps_levels_constant():
    for start in ([0.0, 0.0], [0.3, 0.7], [0.9, 0.1], [1.0, 1.0]):
        end = run_open_loop(start, actuators(), duration_s=500.0)
        np.testing.assert_array_equal(end[0], start)


def test_only_p1_fills_tank1_at_d_over_s():
    end = run_open_loop([0.2, 0.3], actuators(P1=1), duration_s=100.0)
    expected = 0.2 + 100.0 * P.pump_flow_m3_s / P.tank_section_m2
    assert end[0, 0] == pytest.approx(expected, rel=1e-12)
    assert end[0, 1] == 0.3
    rate = PLANT.level_rate(np.array([[0.2, 0.3]]), actuators(P1=1), NOMINAL)
    np.testing.assert_allclose(rate, [[P.pump_flow_m3_s / P.tank_section_m2, 0.0]])


def test_only_p2_fills_tank2_at_d_over_s():
    rate = PLANT.level_rate(np.array([[0.2, 0.3]]), actuators(P2=1), NOMINAL)
    np.testing.assert_allclose(rate, [[0.0, P.pump_flow_m3_s / P.tank_section_m2]])


def test_torricelli_outflow_matches_closed_form():
    # Only V1 open: S dh/dt = -A sqrt(2 g h)  =>  sqrt(h(t)) = sqrt(h0) - A sqrt(2g) t / (2 S).
    h0, t = 0.8, 150.0
    end = run_open_loop([h0, 0.0], actuators(V1=1), duration_s=t, n_substeps=20)
    drop_rate = P.pipe_section_m2 * np.sqrt(2 * P.gravity_m_s2) / (2 * P.tank_section_m2)
    root = np.sqrt(h0) - drop_rate * t
    assert end[0, 0] == pytest.approx(root**2, rel=1e-6)


def test_connecting_pipes_conserve_volume_and_equalise():
    for open_valve in ("V3", "V4"):
        start = [0.9, 0.6]
        end = run_open_loop(start, actuators(**{open_valve: 1}), duration_s=2000.0)
        assert end.sum() == pytest.approx(sum(start), abs=1e-12)
        assert abs(end[0, 0] - end[0, 1]) < 1e-3


def test_upper_pipe_carries_nothing_below_its_height():
    rate = PLANT.level_rate(np.array([[0.45, 0.2]]), actuators(V4=1), NOMINAL)
    np.testing.assert_array_equal(rate, [[0.0, 0.0]])
    # Above it, only the head above 0.5 m counts: a = 0.7, b = max(0.2, 0.5) = 0.5.
    rate = PLANT.level_rate(np.array([[0.7, 0.2]]), actuators(V4=1), NOMINAL)
    flow = P.pipe_section_m2 * np.sqrt(2 * P.gravity_m_s2 * 0.2)
    np.testing.assert_allclose(rate, [[-flow / P.tank_section_m2, flow / P.tank_section_m2]])


def test_leak_parameter_drains_tank1():
    physical = NOMINAL.copy()
    physical[0, LEAK1] = 0.5 * P.pipe_section_m2
    rate = PLANT.level_rate(np.array([[0.5, 0.5]]), actuators(), physical)
    assert rate[0, 0] == pytest.approx(
        -physical[0, LEAK1] * np.sqrt(2 * P.gravity_m_s2 * 0.5) / P.tank_section_m2
    )
    assert rate[0, 1] == 0.0


# -- bounds: no negative level, no NaN, overflow at the rim -------------------------------------
def test_levels_never_negative_nor_nan_when_draining_dry():
    end = run_open_loop([0.05, 0.0], actuators(V1=1, V2=1, V3=1, V4=1), duration_s=5000.0)
    assert np.all(end >= 0.0) and np.all(np.isfinite(end))
    assert end[0, 0] == 0.0


def test_full_tank_overflows_at_the_rim():
    end = run_open_loop([0.95, 0.2], actuators(P1=1), duration_s=500.0)
    assert end[0, 0] == P.tank_height_m
    assert end[0, 1] == 0.2


# -- integration convergence ---------------------------------------------------------------------
def random_actuator_sequence(n_steps: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    sequence = np.zeros((n_steps, 6))
    current = rng.integers(0, 2, 6)
    for k in range(n_steps):
        if rng.random() < 0.05:
            current = rng.integers(0, 2, 6)
        sequence[k] = current
    return sequence


def simulate_sequence(sequence: np.ndarray, n_substeps: int) -> np.ndarray:
    level = np.array([[0.5, 0.3]])
    out = np.empty((len(sequence), 2))
    for k, row in enumerate(sequence):
        level = PLANT.integrate(level, row[None, :], NOMINAL, n_substeps=n_substeps)
        out[k] = level[0]
    return out


def test_integration_converges_as_the_substep_shrinks():
    sequence = random_actuator_sequence(1000, seed=0)
    reference = simulate_sequence(sequence, n_substeps=128)
    errors = [np.abs(simulate_sequence(sequence, n) - reference).max() for n in (1, 4, 16)]
    # Each 4x finer sub-step cuts the error well below half (first order at the sqrt kinks,
    # higher order elsewhere).
    for coarse, fine in itertools.pairwise(errors):
        assert fine < 0.6 * coarse, errors
    # The default is far below the sensor noise (0.01 m).
    default = np.abs(simulate_sequence(sequence, P.n_substeps) - reference).max()
    assert default < 1e-3, default


# -- controller and disturbances -----------------------------------------------------------------
def test_control_table_has_the_documented_swap():
    # Middle row (M2 > h2 > m2): h1 >= M1 drains tank 1, m1 >= h1 fills it with the pipes shut.
    np.testing.assert_array_equal(CONTROL_TABLE[1, 0], [HOLD, 1, 1, 1])
    np.testing.assert_array_equal(CONTROL_TABLE[1, 2], [1, HOLD, 0, 0])
    previous = np.array([[0.0, 0.0, 1.0, 0.0]])
    high = PLANT.control(np.array([0.65]), np.array([0.5]), previous)
    np.testing.assert_array_equal(high, [[0, 1, 1, 1]])
    low = PLANT.control(np.array([0.35]), np.array([0.5]), previous)
    np.testing.assert_array_equal(low, [[1, 0, 0, 0]])
    middle = PLANT.control(np.array([0.5]), np.array([0.5]), previous)
    np.testing.assert_array_equal(middle, previous)


@pytest.mark.parametrize("run_length", [(10, 30), (30, 50)])
def test_prbs_run_lengths_stay_in_bounds_across_blocks(run_length):
    rng = np.random.default_rng(3)
    carry, blocks = None, []
    for _ in range(20):
        block, carry = prbs_block(rng, carry, 500, run_length)
        blocks.append(block)
    signal = np.concatenate(blocks)
    edges = np.flatnonzero(np.diff(signal)) + 1
    runs = np.diff(edges)  # interior runs only: the first and last are cut by the window
    assert runs.min() >= run_length[0] and runs.max() <= run_length[1]
    assert 0.4 < signal.mean() < 0.6


def test_bad_parameters_are_rejected_with_the_field_name():
    with pytest.raises(ValueError, match="pipe_section_m2"):
        TwoTanksParameters(pipe_section_m2=-1.0)
    with pytest.raises(ValueError, match="n_substeps"):
        TwoTanksParameters(n_substeps=0)
    with pytest.raises(ValueError, match="band_tank1_m"):
        TwoTanksParameters(band_tank1_m=(0.6, 0.4))


# -- long fault-free closed-loop run -------------------------------------------------------------
def _largest_rates(level1_m: float | None, level2_m: float | None) -> tuple[float, float]:
    """(largest falling rate, largest rising rate) in m/s of the tank whose level is given, over
    every actuator combination, the other tank anywhere in [0, 1] m, and parameters at the ends
    of their realistic bands (pumps with their flow wander at 4 sigma, the inflow disturbance
    at 4 sigma)."""
    tank = 0 if level2_m is None else 1
    wander = 1.0 + 4.0 * P.pump_flow_wander_std
    disturbance = 4.0 * P.inflow_disturbance_std_m3_s
    combos = np.array(list(itertools.product((0.0, 1.0), repeat=6)))
    others = np.linspace(0.0, P.tank_height_m, 21)
    falling = rising = 0.0
    for pumps, sections in itertools.product(
        (1 - P.pump_flow_spread, 1 + P.pump_flow_spread),
        (1 - P.section_spread, 1 + P.section_spread),
    ):
        physical = NOMINAL.copy()
        physical[0, :2] *= pumps * wander
        physical[0, 2:6] *= sections
        for other in others:
            levels = np.array([[level1_m, other] if tank == 0 else [other, level2_m]] * len(combos))
            rate = PLANT.level_rate(levels, combos, physical)[:, tank]
            falling = max(falling, -rate.min() + disturbance / P.tank_section_m2)
            rising = max(rising, rate.max() + disturbance / P.tank_section_m2)
    return falling, rising


# -- long fault-free closed-loop run -------------------------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize("variation", ["paper", "realistic"])
def test_long_fault_free_run_stays_in_bands_and_visits_many_modes(variation):
    plant = TwoTanksPlant(TwoTanksParameters(variation=variation))
    seeds, n_steps = (0, 1, 2, 3), 20_000
    sim = BatchSimulation(SPEC, len(seeds), plant, two_tanks_catalogue(plant))
    nominal = sim.catalogue.scenario("nominal")
    sim.reset_rows(
        range(len(seeds)), [np.random.default_rng(s) for s in seeds], [nominal] * len(seeds)
    )
    levels = np.empty((n_steps, len(seeds), 2))
    signals = np.empty((n_steps, len(seeds), 6), dtype=np.int8)
    for k in range(n_steps):
        levels[k] = sim.state[:2].T
        signals[k] = sim.tick()[:, 2:]
    (m1, _), (m2, big_m2) = P.band_tank1_m, P.band_tank2_m
    # Tolerances from the physics, not from the measured output (Table 1 does NOT keep the
    # levels inside the bands; docs/two_tanks.md gives the measured shares):
    # * The controller acts on readings with sigma = 0.01 m noise: it sees a crossing at the
    #   latest when the true level is 4 sigma past the edge (a reading 4 sigma off the truth
    #   has probability 3e-5), and its command acts one sample later, during which the level
    #   moves at most the largest rate of any mode at that edge: edge - (4 sigma + rate T).
    # * Tank 1 above M1: Table 1's middle row HOLDS P1 when h1 >= M1, so tank 1 may keep filling
    #   until h2 reaches M2 (the row changes); the same lateness applies at M2, and the valve
    #   test (V1 forced closed) adds at most its duration at P1's largest inflow (both tanks
    #   are then near M2, so the pipes between them carry next to nothing).
    # * Tank 2 has no controlled inflow to stop (P2 is a disturbance): only "never overflows".
    late = 4 * P.level_noise_std_m
    fall1, _ = _largest_rates(m1, None)
    _, rise1 = _largest_rates(big_m2, None)
    fall2, _ = _largest_rates(None, m2)
    pump_rise = (
        P.pump_flow_m3_s
        * (1 + P.pump_flow_spread)
        * (1 + 4 * P.pump_flow_wander_std)
        / P.tank_section_m2
    )
    test_s = P.valve_test_duration_s if variation == "realistic" else 0
    h1, h2 = levels[..., 0], levels[..., 1]
    assert h1.min() >= m1 - (late + fall1 * P.sample_period_s), h1.min()
    assert h2.min() >= m2 - (late + fall2 * P.sample_period_s), h2.min()
    assert h1.max() <= big_m2 + late + rise1 * P.sample_period_s + pump_rise * test_s, h1.max()
    assert np.all(np.isfinite(levels))
    assert levels.min() > 0.0 and levels.max() < P.tank_height_m  # never drains nor overflows
    # Modes: actuator configuration x which levels are above pipe C2 (it changes the dynamics).
    above = levels > P.upper_pipe_height_m
    for row in range(len(seeds)):
        pairs = zip(signals[:, row].tolist(), above[:, row].tolist(), strict=True)
        modes = {(*s, *a) for s, a in pairs}
        assert len(modes) >= 35, len(modes)
